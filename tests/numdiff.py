"""Central finite differences for the gradient tests (float64)."""

import numpy as np


def central_difference(fn, x: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    """d fn() / d x, perturbing ``x`` in place (``fn`` reads it) and restoring it."""
    g = np.zeros_like(x, dtype=np.float64)
    for idx in np.ndindex(x.shape):
        old = x[idx]
        x[idx] = old + eps
        hi = fn()
        x[idx] = old - eps
        lo = fn()
        x[idx] = old
        g[idx] = (hi - lo) / (2 * eps)
    return g
