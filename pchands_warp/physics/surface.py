"""Surface regularisers on triangle meshes: surface ARAP and Laplacian smoothing (kernels in
``kernels/elasticity.py``).

Shapes: ``rest, x [V, 3]``, ``faces [F, 3]``; per-vertex energies ``[V]`` and the gradient of their sum
``[V, 3]``. numpy, torch or Warp in, the same kind out; the energies are differentiable w.r.t. ``x`` (torch
autograd, or ``tape=`` for Warp arrays). Build a ``SurfaceModel`` once per rest mesh for repeated calls.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_finite, check_indices, check_shape, to_host
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import elasticity as kernels

WEIGHTINGS = ("uniform", "cotangent")
REGULARISERS = ("arap", "laplacian")


def edge_weights(rest: np.ndarray, faces: np.ndarray, weighting: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Symmetric one-ring adjacency in CSR form: (start [V + 1], neighbour [E], weight [E]).

    Cotangent weights w_ij = (cot a_ij + cot b_ij) / 2 of the rest mesh, clamped at 0 (obtuse angles make them
    negative, which would break the fitted rotations and the Laplacian's normalisation); uniform weights are 1.
    """
    if weighting not in WEIGHTINGS:
        raise InputError(f"expected one of {WEIGHTINGS}, got '{weighting}'", parameter="weighting")
    rest = np.asarray(rest, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    pairs, values = [], []
    for corner in range(3):
        i, j, k = faces[:, corner], faces[:, (corner + 1) % 3], faces[:, (corner + 2) % 3]
        a, b = rest[i] - rest[k], rest[j] - rest[k]
        cot = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(np.cross(a, b), axis=1), 1e-20)
        w = 0.5 * cot if weighting == "cotangent" else np.full(len(faces), 0.5)
        pairs += [np.stack([i, j], 1), np.stack([j, i], 1)]
        values += [w, w]
    pairs, values = np.concatenate(pairs), np.concatenate(values)
    key = pairs[:, 0] * len(rest) + pairs[:, 1]
    unique, inverse = np.unique(key, return_inverse=True)
    summed = np.bincount(inverse, weights=values)
    if weighting == "uniform":
        summed = np.ones_like(summed)
    src, dst = unique // len(rest), unique % len(rest)
    start = np.searchsorted(src, np.arange(len(rest) + 1))
    return start.astype(np.int32), dst.astype(np.int32), np.maximum(summed, 0.0).astype(np.float32)


class SurfaceModel:
    """A rest triangle mesh on a device with its one-ring weights, for ARAP and Laplacian energies."""

    def __init__(self, rest, faces, weighting: str = "cotangent", device: str | None = None):
        self.device = device_of(rest, device)
        n = check_shape("rest", rest, ("V", 3))[0]
        check_shape("faces", faces, ("F", 3))
        check_finite("rest", rest)
        check_indices("faces", faces, n)
        rest_host = to_host(rest, np.float64)
        start, neighbour, weight = edge_weights(rest_host, to_host(faces, np.int64), weighting)
        self.n_vertices, self.weighting = n, weighting
        self.rest = wp.array(rest_host.astype(np.float32), dtype=wp.vec3, device=self.device)
        self.adjacency_start = wp.array(start, dtype=wp.int32, device=self.device)
        self.adjacency = wp.array(neighbour, dtype=wp.int32, device=self.device)
        self.weight = wp.array(weight, dtype=wp.float32, device=self.device)
        self._unit = wp.ones(n, dtype=wp.float32, device=self.device)

    def energy(self, x, regulariser: str = "arap", tape: wp.Tape | None = None):
        """``(energy [V], grad [V, 3])`` of ``"arap"`` (cells with fitted rotations) or ``"laplacian"``."""
        if regulariser not in REGULARISERS:
            raise InputError(f"expected one of {REGULARISERS}, got '{regulariser}'",
                             parameter="regulariser")
        check_shape("x", x, (self.n_vertices, 3))
        mesh = [self.rest]
        csr = [self.adjacency_start, self.adjacency, self.weight]
        n = self.n_vertices

        def op(rec: Recorder, x_wp: wp.array):
            energy = rec.alloc(n, wp.float32)
            grad = wp.zeros(n, dtype=wp.vec3, device=self.device)
            extra = []
            if regulariser == "arap" and n:
                rotation = wp.empty(n, dtype=wp.mat33, device=self.device)
                wp.launch(kernels.cell_rotations, dim=n, inputs=[*mesh, x_wp, *csr], outputs=[rotation],
                          device=self.device)
                extra = [rotation]
            kernel = kernels.surface_arap_energy if regulariser == "arap" else kernels.laplacian_residual
            if n:
                wp.launch(kernel, dim=n, inputs=[*mesh, x_wp, *csr, *extra, self._unit], outputs=[energy, grad],
                          device=self.device)

            def backward():  # the same kernel with the upstream gradient as cell weights (R_i stationary)
                if x_wp.grad is not None and n:
                    scratch = wp.empty(n, dtype=wp.float32, device=self.device)
                    wp.launch(kernel, dim=n, inputs=[*mesh, x_wp, *csr, *extra, energy.grad],
                              outputs=[scratch, x_wp.grad], device=self.device)

            rec.backward(backward, [x_wp, energy])
            return energy, grad

        return apply(op, {"x": x}, {"x": wp.vec3}, self.device, tape=tape, nondiff=(1,))


def surface_arap(rest, faces, x, weighting: str = "cotangent", *, device=None, tape: wp.Tape | None = None):
    """Surface ARAP (Sorkine and Alexa 2007): per-vertex cell energies sum_j w_ij ||e_ij - R_i e'_ij||^2 with
    rotations R_i fitted per cell, and the gradient of their sum ``[V, 3]``."""
    return SurfaceModel(rest, faces, weighting, device or device_of(x)).energy(x, "arap", tape=tape)


def laplacian_smoothing(rest, faces, x, weighting: str = "uniform", *, device=None, tape: wp.Tape | None = None):
    """Laplacian smoothing: per-vertex ||d_i(x) - d_i(rest)||^2 of the Laplacian coordinates
    d_i = p_i - sum_j w_ij p_j / sum_j w_ij, and the gradient of their sum ``[V, 3]``; zero at rest."""
    return SurfaceModel(rest, faces, weighting, device or device_of(x)).energy(x, "laplacian", tape=tape)
