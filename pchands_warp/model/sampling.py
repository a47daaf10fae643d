"""Farthest-point sampling of configurations (PCHands data generation draws evenly spread poses)."""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError


def farthest_point_indices(points: np.ndarray, n: int, start: int = 0) -> np.ndarray:
    """Indices of ``n`` rows of ``points [N, D]`` chosen greedily, each farthest (Euclidean) from those before.

    O(N·n·D) in float32 with one vectorised distance update per pick.
    """
    points = np.asarray(points, dtype=np.float32)
    if not 0 <= n <= len(points):
        raise InputError(f"farthest_point_indices: n must be in [0, {len(points)}], got {n}")
    chosen = np.empty(n, dtype=np.int64)
    if n == 0:
        return chosen
    nearest = np.full(len(points), np.inf, dtype=np.float32)
    current = start
    for k in range(n):
        chosen[k] = current
        diff = points - points[current]
        np.minimum(nearest, np.einsum("ij,ij->i", diff, diff), out=nearest)
        current = int(np.argmax(nearest))
    return chosen
