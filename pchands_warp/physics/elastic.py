"""Tetrahedral elasticity energies, gradients and Hessian blocks (kernels in ``kernels/elasticity.py``, Hessians in
``kernels/elasticity_hessian.py``, built only when a Hessian is asked for).

Shapes: ``rest, x [V, 3]``, ``tets [T, 4]`` (int), energies ``[T]`` already multiplied by the rest volume,
gradients ``[V, 3]``, Hessians ``[T, 12, 12]`` (rows and columns ordered x0, y0, z0, x1, …). numpy, torch or
Warp arrays in, the same kind out (torch and Warp without host copies). The energy is differentiable w.r.t.
``x``: a torch ``x`` that requires grad joins the autograd graph, a Warp ``x`` with ``requires_grad`` records
onto ``tape=``. The returned gradient is the closed form of the summed energy (not itself differentiable).

Build a ``TetModel`` once for a rest shape and call it every iteration; the module-level functions build one
per call.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_finite, check_indices, check_shape, common_kind, export, kind_of, to_warp
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import elasticity as kernels
from pchands_warp.kernels import elasticity_hessian

MATERIALS = ("neo_hookean", "arap")


def lame_parameters(young: float, poisson: float) -> tuple[float, float]:
    """(mu, lambda) from Young's modulus E and Poisson ratio nu: mu = E / (2 (1 + nu)),
    lambda = E nu / ((1 + nu)(1 - 2 nu)). These are the parameters ``neo_hookean`` takes as given."""
    if not -1.0 < poisson < 0.5:
        raise InputError(f"must lie in (-1, 0.5), got {poisson}", parameter="poisson")
    if not np.isfinite(young) or young <= 0:
        raise InputError(f"must be a positive finite modulus (Pa), got {young}", parameter="young")
    return young / (2.0 * (1.0 + poisson)), young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))


class TetModel:
    """A rest shape and its tets on a device: ``dm_inv [T]`` (D_m^{-1}) and rest ``volume [T]`` computed once.

    ``rest [V, 3]`` and ``tets [T, 4]`` may be numpy, torch or Warp (device arrays are viewed, not copied; their
    indices are trusted). A rest tet of zero volume is an error.
    """

    device: str
    n_vertices: int
    n_tets: int
    tets: wp.array  # [T] vec4i
    dm_inv: wp.array  # [T] mat33
    volume: wp.array  # [T] float

    def __init__(self, rest, tets, device: str | None = None):
        self.device = device_of(rest, device)
        n_vertices = check_shape("rest", rest, ("V", 3))[0]
        n_tets = check_shape("tets", tets, ("T", 4))[0]
        check_finite("rest", rest)
        check_indices("tets", tets, n_vertices)
        self.n_vertices, self.n_tets = n_vertices, n_tets
        self.tets = to_warp("tets", tets, wp.vec4i, self.device)
        self.dm_inv = wp.empty(n_tets, dtype=wp.mat33, device=self.device)
        self.volume = wp.empty(n_tets, dtype=wp.float32, device=self.device)
        self._unit = wp.ones(n_tets, dtype=wp.float32, device=self.device)
        if n_tets:
            wp.launch(kernels.rest_shapes, dim=n_tets, inputs=[to_warp("rest", rest, wp.vec3, self.device), self.tets],
                      outputs=[self.dm_inv, self.volume], device=self.device)
            kind = "torch" if kind_of(rest) == "torch" else "numpy"  # a Warp rest shape is checked on the host
            flat = export(self.volume, kind) < 1e-18
            if bool(flat.any()):
                first = (flat.nonzero()[:5].reshape(-1) if kind == "torch" else np.flatnonzero(flat)[:5]).tolist()
                raise InputError(f"rest tets {first} have zero volume", parameter="tets")

    def per_tet(self, name: str, value) -> wp.array:
        """A scalar or a ``[T]`` array of a per-tet parameter as a Warp array on the model's device."""
        if np.ndim(value) == 0 and kind_of(value) == "numpy":
            if not np.isfinite(float(value)):
                raise InputError(f"must be finite, got {value}", parameter=name)
            return wp.full(self.n_tets, float(value), dtype=wp.float32, device=self.device)
        check_shape(name, value, (self.n_tets,))
        check_finite(name, value)
        if getattr(value, "requires_grad", False):
            raise InputError("gradients w.r.t. material parameters are not provided; pass a constant",
                             parameter=name)
        return to_warp(name, value, wp.float32, self.device)

    def _materials(self, material: str, mu, lam) -> list[wp.array]:
        if material not in MATERIALS:
            raise InputError(f"expected one of {MATERIALS}, got '{material}'", parameter="material")
        return [self.per_tet("mu", mu), self.per_tet("lam", lam)] if material == "neo_hookean" else []

    def _energy_kernel(self, material: str):
        return kernels.neo_hookean_energy if material == "neo_hookean" else kernels.arap_energy

    def energy(self, x, material: str = "neo_hookean", mu=None, lam=None, tape: wp.Tape | None = None):
        """``(energy [T], grad [V, 3])`` at deformed positions ``x [V, 3]``; same kind as ``x``."""
        check_shape("x", x, (self.n_vertices, 3))
        params = self._materials(material, mu, lam)
        kernel = self._energy_kernel(material)

        def op(rec: Recorder, x_wp: wp.array):
            energy = rec.alloc(self.n_tets, wp.float32)
            grad = wp.zeros(self.n_vertices, dtype=wp.vec3, device=self.device)
            if self.n_tets:
                wp.launch(kernel, dim=self.n_tets, inputs=[x_wp, self.tets, self.dm_inv, self.volume, *params,
                                                           self._unit],
                          outputs=[energy, grad], device=self.device)

            def backward():  # d(sum_t g_t E_t)/dx: the same kernel with the upstream gradient as tet weights
                if x_wp.grad is not None and self.n_tets:
                    scratch = wp.empty(self.n_tets, dtype=wp.float32, device=self.device)
                    wp.launch(kernel, dim=self.n_tets, inputs=[x_wp, self.tets, self.dm_inv, self.volume, *params,
                              energy.grad], outputs=[scratch, x_wp.grad], device=self.device)

            rec.backward(backward, [x_wp, energy])
            return energy, grad

        return apply(op, {"x": x}, {"x": wp.vec3}, self.device, tape=tape, nondiff=(1,))

    def hessian(self, x, material: str = "neo_hookean", mu=None, lam=None, project_spd: bool = False):
        """Per-tet ``[T, 12, 12]`` Hessian blocks of the energies at ``x``; same kind as ``x``. One thread per tet;
        ``project_spd`` projects d^2 psi / dF^2 onto the PSD cone on the device (analytically for ARAP, by a 9 x 9
        Jacobi eigen-decomposition for Neo-Hookean), which makes each block PSD."""
        check_shape("x", x, (self.n_vertices, 3))
        check_finite("x", x)
        params = self._materials(material, mu, lam)
        kind = common_kind(x=x)
        out = wp.zeros((self.n_tets, 12, 12), dtype=wp.float32, device=self.device)
        if self.n_tets:
            x_wp = to_warp("x", x, wp.vec3, self.device)
            neo_hookean = material == "neo_hookean"
            kernel, extra = (elasticity_hessian.neo_hookean_hessian, params) if neo_hookean else \
                (elasticity_hessian.arap_hessian, [])
            wp.launch(kernel, dim=self.n_tets, inputs=[x_wp, self.tets, self.dm_inv, self.volume, *extra,
                      int(project_spd)], outputs=[out], device=self.device)
        return export(out, kind)


def neo_hookean(rest, tets, x, mu, lam, *, tape: wp.Tape | None = None):
    """Stable Neo-Hookean (Smith et al. 2018): ``(energy [T], grad [V, 3])`` with energy = V psi(F),
    psi = mu/2 (I_C - 3) + lam/2 (J - alpha)^2 - mu/2 log(I_C + 1), alpha = 1 + mu/lam - mu/(4 lam).

    ``mu`` and ``lam`` enter as given, scalars or per tet ``[T]`` (see ``lame_parameters``). Defined for
    inverted (J < 0) and degenerate tets."""
    return TetModel(rest, tets, device_of(x)).energy(x, "neo_hookean", mu, lam, tape=tape)


def arap_volume(rest, tets, x, *, tape: wp.Tape | None = None):
    """Volumetric ARAP: ``(energy [T], grad [V, 3])`` with energy = V ||F - R||_F^2, R the rotation of F's polar
    decomposition (det R = +1, from a rotation-variant SVD, so inverted tets are handled)."""
    return TetModel(rest, tets, device_of(x)).energy(x, "arap", tape=tape)


def neo_hookean_hessian(rest, tets, x, mu, lam, project_spd: bool = False):
    """Per-tet ``[T, 12, 12]`` Hessian of ``neo_hookean`` energies; ``project_spd`` makes each block PSD."""
    return TetModel(rest, tets, device_of(x)).hessian(x, "neo_hookean", mu, lam, project_spd)


def arap_volume_hessian(rest, tets, x, project_spd: bool = False):
    """Per-tet ``[T, 12, 12]`` Hessian of ``arap_volume`` energies from its analytic eigensystem (Smith et al.
    2019: three twist modes with eigenvalue 2 - 4/(s_i + s_j), the rest 2); ``project_spd`` clamps the twists at 0."""
    return TetModel(rest, tets, device_of(x)).hessian(x, "arap", project_spd=project_spd)
