"""Array kinds at the API boundary: numpy, torch or Warp in, the same kind out."""

from __future__ import annotations

import numpy as np
import warp as wp


def kind_of(x) -> str:
    if isinstance(x, wp.array):
        return "warp"
    if type(x).__module__.startswith("torch"):
        return "torch"
    return "numpy"


def check_matrix(name: str, x, columns: int) -> tuple[int, int]:
    """Validate a ``[B, columns]`` batch; returns its shape. Raises ValueError naming the array."""
    shape = tuple(x.shape)
    if len(shape) != 2 or shape[1] != columns:
        raise ValueError(f"{name}: expected shape [B, {columns}], got {list(shape)}")
    return shape


def to_warp_float(name: str, x, device: str, requires_grad: bool = False) -> wp.array:
    """A float32 2-D Warp array on ``device`` viewing (or holding a copy of) ``x``."""
    kind = kind_of(x)
    if kind == "warp":
        if x.dtype != wp.float32:
            raise ValueError(f"{name}: expected a float32 Warp array, got {x.dtype.__name__}")
        if str(x.device) != device:
            raise ValueError(f"{name}: array is on {x.device}, the call runs on {device}")
        return x
    check_finite(name, x)
    if kind == "torch":
        return wp.from_torch(x.detach().float().contiguous(), requires_grad=requires_grad)
    return wp.array(np.asarray(x, dtype=np.float32), dtype=wp.float32, device=device, requires_grad=requires_grad)


def check_finite(name: str, x) -> None:
    """Raise ValueError naming ``name`` if a numpy or torch array holds NaN or inf (Warp arrays are trusted)."""
    kind = kind_of(x)
    if kind == "torch":
        import torch

        if not bool(torch.isfinite(x).all()):
            raise ValueError(f"{name}: contains NaN or infinite values")
    elif kind == "numpy" and not np.all(np.isfinite(np.asarray(x, dtype=np.float64))):
        raise ValueError(f"{name}: contains NaN or infinite values")


def host_rows(name: str, x, columns: int, dtype) -> np.ndarray:
    """Host copy of an ``[N, columns]`` array of any kind as ``dtype``; raises ValueError naming ``name`` for a
    wrong shape or, for floats, NaN or inf."""
    kind = kind_of(x)
    values = x.detach().cpu().numpy() if kind == "torch" else x.numpy() if kind == "warp" else np.asarray(x)
    if values.ndim != 2 or values.shape[1] != columns:
        raise ValueError(f"{name}: expected shape [N, {columns}], got {list(values.shape)}")
    if np.issubdtype(values.dtype, np.floating) and not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return values.astype(dtype)


def flatten(x):
    """A 1-D view (a copy only where the layout needs one) of any array kind."""
    kind = kind_of(x)
    if kind == "warp":
        return x.flatten()
    return x.reshape(-1) if kind == "torch" else np.asarray(x).reshape(-1)


def reshape(x, shape):
    return x.reshape(tuple(shape))


def run_warp(fn, inputs: dict, device: str, kind: str):
    """``fn(*warp_arrays, requires_grad=bool) -> tuple of Warp arrays`` on named inputs, all of ``kind``.

    torch inputs that require grad run through the tape bridge (differentiable); Warp inputs with
    ``requires_grad`` record onto the caller's ``wp.Tape``. NaN or inf in numpy/torch input is an error.
    """
    if kind == "torch" and any(t.requires_grad for t in inputs.values()):
        from pchands_warp.core.autodiff import tape_apply

        for name, t in inputs.items():
            check_finite(name, t)
        return tape_apply(lambda *arrays: fn(*arrays, requires_grad=True), *inputs.values())
    arrays = [to_warp_float(name, t, device) for name, t in inputs.items()]
    requires_grad = kind == "warp" and any(a.requires_grad for a in arrays)
    return tuple(export(o, kind) for o in fn(*arrays, requires_grad=requires_grad))


def export(x: wp.array, kind: str, like=None):
    """Return Warp output ``x`` as ``kind``: numpy (a copy), torch (zero-copy view) or the Warp array itself."""
    if kind == "warp":
        return x
    if kind == "torch":
        return wp.to_torch(x)
    return x.numpy().copy()
