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
    if kind == "torch":
        return wp.from_torch(x.detach().float().contiguous(), requires_grad=requires_grad)
    values = np.asarray(x, dtype=np.float32)
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{name}: contains NaN or infinite values")
    return wp.array(values, dtype=wp.float32, device=device, requires_grad=requires_grad)


def torch_device_to_warp(t) -> str:
    return "cpu" if t.device.type == "cpu" else f"cuda:{t.device.index or 0}"


def export(x: wp.array, kind: str, like=None):
    """Return Warp output ``x`` as ``kind``: numpy (a copy), torch (zero-copy view) or the Warp array itself."""
    if kind == "warp":
        return x
    if kind == "torch":
        return wp.to_torch(x)
    return x.numpy().copy()
