"""Surface regularisers on triangle meshes: surface ARAP and Laplacian smoothing (kernels in
``kernels/elasticity.py``). Shapes: ``rest, x [V, 3]``, ``faces [F, 3]``; per-vertex energies ``[V]`` and
gradients ``[V, 3]``, numpy in and out."""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.device import resolve_device
from pchands_warp.kernels import elasticity as kernels

WEIGHTINGS = ("uniform", "cotangent")


def edge_weights(rest: np.ndarray, faces: np.ndarray, weighting: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Symmetric one-ring adjacency in CSR form: (start [V + 1], neighbour [E], weight [E]).

    Cotangent weights w_ij = (cot a_ij + cot b_ij) / 2 of the rest mesh, clamped at 0 (obtuse angles make them
    negative, which would break the fitted rotations and the Laplacian's normalisation); uniform weights are 1.
    """
    if weighting not in WEIGHTINGS:
        raise ValueError(f"weighting: expected one of {WEIGHTINGS}, got '{weighting}'")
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


def _run(kernel, rest, faces, x, weighting: str, device, with_rotations: bool):
    rest = np.asarray(rest, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    if rest.shape != x.shape or rest.ndim != 2 or rest.shape[1] != 3:
        raise ValueError(f"x: expected shape {list(rest.shape)} like rest [V, 3], got {list(x.shape)}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x: contains NaN or infinite values")
    faces = np.asarray(faces)
    if faces.ndim != 2 or faces.shape[1] != 3 or (faces.size and (faces.min() < 0 or faces.max() >= len(rest))):
        raise ValueError(f"faces: expected [F, 3] indices into {len(rest)} vertices")
    device = resolve_device(device)
    start, neighbour, weight = edge_weights(rest, faces, weighting)
    n = len(rest)
    arrays = [wp.array(rest.astype(np.float32), dtype=wp.vec3, device=device), wp.array(x.astype(np.float32), dtype=wp.vec3, device=device),
              wp.array(start, dtype=wp.int32, device=device), wp.array(neighbour, dtype=wp.int32, device=device),
              wp.array(weight, dtype=wp.float32, device=device)]
    energy = wp.zeros(n, dtype=wp.float32, device=device)
    grad = wp.zeros(n, dtype=wp.vec3, device=device)
    if n:
        if with_rotations:
            rotation = wp.empty(n, dtype=wp.mat33, device=device)
            wp.launch(kernels.cell_rotations, dim=n, inputs=arrays, outputs=[rotation], device=device)
            arrays.append(rotation)
        wp.launch(kernel, dim=n, inputs=arrays, outputs=[energy, grad], device=device)
    return energy.numpy(), grad.numpy()


def surface_arap(rest, faces, x, weighting: str = "cotangent", *, device=None):
    """Surface ARAP (Sorkine and Alexa 2007): per-vertex cell energies sum_j w_ij ||e_ij - R_i e'_ij||^2 with
    rotations R_i fitted per cell, and the gradient of their sum ``[V, 3]``."""
    return _run(kernels.surface_arap_energy, rest, faces, x, weighting, device, with_rotations=True)


def laplacian_smoothing(rest, faces, x, weighting: str = "uniform", *, device=None):
    """Laplacian smoothing: per-vertex ||d_i(x) - d_i(rest)||^2 of the Laplacian coordinates
    d_i = p_i - sum_j w_ij p_j / sum_j w_ij, and the gradient of their sum ``[V, 3]``; zero at rest."""
    return _run(kernels.laplacian_residual, rest, faces, x, weighting, device, with_rotations=False)
