"""Tetrahedral elasticity energies, gradients and Hessian blocks (kernels in ``kernels/elasticity.py``).

Shapes: ``rest, x [V, 3]``, ``tets [T, 4]`` (int), energies ``[T]`` already multiplied by the rest volume,
gradients ``[V, 3]``, Hessians ``[T, 12, 12]`` (rows and columns ordered x0, y0, z0, x1, …). numpy or Warp
arrays in, the same kind out; torch tensors come back as torch, with the energy differentiable w.r.t. ``x``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import host_rows, kind_of
from pchands_warp.core.device import device_of
from pchands_warp.kernels import elasticity as kernels


def lame_parameters(young: float, poisson: float) -> tuple[float, float]:
    """(mu, lambda) from Young's modulus E and Poisson ratio nu: mu = E / (2 (1 + nu)),
    lambda = E nu / ((1 + nu)(1 - 2 nu)). These are the parameters ``neo_hookean`` takes as given."""
    if not -1.0 < poisson < 0.5:
        raise ValueError(f"poisson: must lie in (-1, 0.5), got {poisson}")
    return young / (2.0 * (1.0 + poisson)), young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))


class TetModel:
    """A rest shape and its tets on a device: D_m^{-1} and rest volumes computed once."""

    def __init__(self, rest, tets, device: str | None = None):
        self.device = device_of(rest, device)
        r = host_rows("rest", rest, 3, np.float32)
        t = host_rows("tets", tets, 4, np.int32)
        if len(t) and (t.min() < 0 or t.max() >= len(r)):
            raise ValueError(f"tets: indices must lie in [0, {len(r)}), got [{t.min()}, {t.max()}]")
        self.n_vertices, self.n_tets = len(r), len(t)
        self.tets = wp.array(t, dtype=wp.vec4i, device=self.device)
        self.dm_inv = wp.empty(len(t), dtype=wp.mat33, device=self.device)
        self.volume = wp.empty(len(t), dtype=wp.float32, device=self.device)
        if len(t):
            wp.launch(kernels.rest_shapes, dim=len(t), inputs=[wp.array(r, dtype=wp.vec3, device=self.device), self.tets],
                      outputs=[self.dm_inv, self.volume], device=self.device)
        flat = self.volume.numpy() < 1e-18
        if flat.any():
            raise ValueError(f"tets: rest tets {np.flatnonzero(flat)[:5].tolist()} have zero volume")

    def per_tet(self, name: str, value) -> wp.array:
        values = np.broadcast_to(np.asarray(value, dtype=np.float32), (self.n_tets,))
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name}: contains NaN or infinite values")
        return wp.array(np.ascontiguousarray(values), dtype=wp.float32, device=self.device)

    def energy_grad(self, x, material: str, mu=None, lam=None, tet_weight=None):
        """(energy [T], grad [V, 3]) as Warp arrays; ``grad = sum_t tet_weight[t] d energy[t] / d x``."""
        xs = wp.array(host_rows("x", x, 3, np.float32), dtype=wp.vec3, device=self.device)
        if xs.shape[0] != self.n_vertices:
            raise ValueError(f"x: expected [{self.n_vertices}, 3] like rest, got [{xs.shape[0]}, 3]")
        energy = wp.empty(self.n_tets, dtype=wp.float32, device=self.device)
        grad = wp.zeros(self.n_vertices, dtype=wp.vec3, device=self.device)
        weight = self.per_tet("tet_weight", 1.0 if tet_weight is None else tet_weight)
        if self.n_tets:
            if material == "neo_hookean":
                wp.launch(kernels.neo_hookean_energy, dim=self.n_tets, inputs=[xs, self.tets, self.dm_inv, self.volume,
                          self.per_tet("mu", mu), self.per_tet("lam", lam), weight], outputs=[energy, grad], device=self.device)
            else:
                wp.launch(kernels.arap_energy, dim=self.n_tets, inputs=[xs, self.tets, self.dm_inv, self.volume, weight],
                          outputs=[energy, grad], device=self.device)
        return energy, grad

    def hessian(self, x, material: str, mu=None, lam=None, project_spd: bool = False) -> np.ndarray:
        xs = wp.array(host_rows("x", x, 3, np.float32), dtype=wp.vec3, device=self.device)
        out = wp.zeros((self.n_tets, 12, 12), dtype=wp.float32, device=self.device)
        if self.n_tets:
            if material == "neo_hookean":
                wp.launch(kernels.neo_hookean_hessian, dim=(self.n_tets, 12, 12), inputs=[xs, self.tets, self.dm_inv, self.volume,
                          self.per_tet("mu", mu), self.per_tet("lam", lam)], outputs=[out], device=self.device)
            else:
                wp.launch(kernels.arap_hessian, dim=(self.n_tets, 12, 12),
                          inputs=[xs, self.tets, self.dm_inv, self.volume, int(project_spd)], outputs=[out], device=self.device)
        h = out.numpy().astype(np.float64)
        if project_spd and material == "neo_hookean":
            h = project_to_spd(h)
        return h


def project_to_spd(h: np.ndarray) -> np.ndarray:
    """Clamp the eigenvalues of symmetric ``[T, 12, 12]`` blocks at zero (on the host: Warp has no 12x12 eig)."""
    h = 0.5 * (h + np.swapaxes(h, -1, -2))
    values, vectors = np.linalg.eigh(h)
    return (vectors * np.maximum(values, 0.0)[..., None, :]) @ np.swapaxes(vectors, -1, -2)


def _energy(material: str, rest, tets, x, mu=None, lam=None):
    model = TetModel(rest, tets, device_of(x))
    if kind_of(x) == "torch":
        from pchands_warp.physics.torch_elastic import energy_autograd

        return energy_autograd(model, x, material, mu, lam)
    energy, grad = model.energy_grad(x, material, mu, lam)
    return (energy, grad) if kind_of(x) == "warp" else (energy.numpy(), grad.numpy())


def neo_hookean(rest, tets, x, mu, lam):
    """Stable Neo-Hookean (Smith et al. 2018): ``(energy [T], grad [V, 3])`` with energy = V psi(F),
    psi = mu/2 (I_C - 3) + lam/2 (J - alpha)^2 - mu/2 log(I_C + 1), alpha = 1 + mu/lam - mu/(4 lam).

    ``mu`` and ``lam`` enter as given, scalars or per tet ``[T]`` (see ``lame_parameters``). Defined for
    inverted (J < 0) and degenerate tets."""
    return _energy("neo_hookean", rest, tets, x, mu, lam)


def arap_volume(rest, tets, x):
    """Volumetric ARAP: ``(energy [T], grad [V, 3])`` with energy = V ||F - R||_F^2, R the rotation of F's polar
    decomposition (det R = +1, from a rotation-variant SVD, so inverted tets are handled)."""
    return _energy("arap", rest, tets, x)


def neo_hookean_hessian(rest, tets, x, mu, lam, project_spd: bool = False) -> np.ndarray:
    """Per-tet ``[T, 12, 12]`` Hessian of ``neo_hookean`` energies; ``project_spd`` clamps negative eigenvalues."""
    return TetModel(rest, tets, device_of(x)).hessian(x, "neo_hookean", mu, lam, project_spd)


def arap_volume_hessian(rest, tets, x, project_spd: bool = False) -> np.ndarray:
    """Per-tet ``[T, 12, 12]`` Hessian of ``arap_volume`` energies from its analytic eigensystem (Smith et al.
    2019: three twist modes with eigenvalue 2 - 4/(s_i + s_j), the rest 2); ``project_spd`` clamps the twists at 0."""
    return TetModel(rest, tets, device_of(x)).hessian(x, "arap", project_spd=project_spd)
