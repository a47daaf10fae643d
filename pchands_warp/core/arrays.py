"""Array kinds at the API boundary: numpy, torch or Warp in, the same kind out.

numpy input is copied to the device and results are copied back; torch tensors and Warp arrays are viewed
where they live (``wp.from_torch`` / ``wp.to_torch``), never copied through the host. Host arrays (numpy and
torch CPU tensors) are checked for NaN and infinity; device arrays are trusted, since checking them would
synchronise the device.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.errors import InputError

FLOAT_DTYPES = {wp.float32: 1, wp.vec2: 2, wp.vec3: 3, wp.vec4: 4, wp.quat: 4, wp.transform: 7, wp.mat33: 9}


def kind_of(x) -> str:
    """"warp", "torch" or "numpy" (anything else array-like counts as numpy)."""
    if isinstance(x, wp.array):
        return "warp"
    if type(x).__module__.startswith("torch"):
        return "torch"
    return "numpy"


def common_kind(**arrays) -> str:
    """The one kind of several named inputs (None entries ignored); mixing kinds is an error."""
    kinds = {name: kind_of(x) for name, x in arrays.items() if x is not None}
    if len(set(kinds.values())) > 1:
        listed = ", ".join(f"{n} ({k})" for n, k in kinds.items())
        raise InputError(f"inputs mix array kinds: {listed}; pass all numpy, all torch or all Warp")
    return next(iter(kinds.values()), "numpy")


def shape_of(x) -> tuple[int, ...]:
    """Shape of any kind, Warp vector dtypes counting as a last axis (a ``vec3`` array [N] is [N, 3])."""
    if kind_of(x) == "warp":
        width = FLOAT_DTYPES.get(x.dtype, 1)
        return tuple(x.shape) + ((width,) if width > 1 else ())
    return tuple(np.shape(x))


def check_shape(name: str, x, expected: tuple) -> tuple[int, ...]:
    """Check ``x`` against ``expected`` (ints, or strings naming free axes); returns the shape.

    Raises InputError naming the array, the expected and the actual shape.
    """
    shape = shape_of(x)
    if len(shape) != len(expected) or any(isinstance(e, int) and e != s for e, s in zip(expected, shape)):
        want = ", ".join(str(e) for e in expected)
        raise InputError(f"expected shape [{want}], got {list(shape)}", parameter=name)
    return shape


def check_finite(name: str, x) -> None:
    """Raise InputError naming ``name`` if a host array holds NaN or inf (device arrays are trusted)."""
    kind = kind_of(x)
    if kind == "torch" and x.device.type == "cpu":
        import torch

        if x.is_floating_point() and not bool(torch.isfinite(x).all()):
            raise InputError("contains NaN or infinite values", parameter=name)
    elif kind == "numpy":
        values = np.asarray(x)
        if not np.issubdtype(values.dtype, np.number) and values.dtype != np.bool_:
            raise InputError(f"expected numbers, got an array of {values.dtype}", parameter=name)
        if np.issubdtype(values.dtype, np.floating) and not np.all(np.isfinite(values)):
            raise InputError("contains NaN or infinite values", parameter=name)


def as_numbers(name: str, x, dtype=np.float64) -> np.ndarray:
    """``x`` (an array or nested lists) as a numpy array of ``dtype``; anything else is an error naming it."""
    try:
        return np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as err:
        raise InputError(f"expected an array of numbers ({err})", parameter=name) from None


def check_non_negative(name: str, x) -> None:
    """Raise InputError naming ``name`` if a host array holds a negative value (device arrays are trusted)."""
    kind = kind_of(x)
    if kind == "numpy" and np.size(x) and np.min(np.asarray(x)) < 0:
        raise InputError(f"must be >= 0, got {np.min(np.asarray(x))}", parameter=name)
    if kind == "torch" and x.device.type == "cpu" and x.numel() and bool((x < 0).any()):
        raise InputError(f"must be >= 0, got {float(x.min())}", parameter=name)


def check_indices(name: str, x, upper: int) -> None:
    """Integer indices in [0, upper): values are checked before any cast (a float or a huge value is refused,
    not truncated or wrapped). Device arrays are trusted."""
    kind = kind_of(x)
    if kind == "numpy":
        values = np.asarray(x)
        if values.size and not np.issubdtype(values.dtype, np.integer):
            raise InputError(f"expected integer indices, got {values.dtype} values", parameter=name)
        if values.size and (values.min() < 0 or values.max() >= upper):
            raise InputError(f"indices must lie in [0, {upper}), got [{values.min()}, {values.max()}]",
                             parameter=name)
    elif kind == "torch" and x.device.type == "cpu" and x.numel():
        if x.is_floating_point():
            raise InputError(f"expected integer indices, got {x.dtype}", parameter=name)
        low, high = int(x.min()), int(x.max())
        if low < 0 or high >= upper:
            raise InputError(f"indices must lie in [0, {upper}), got [{low}, {high}]", parameter=name)


def to_warp(name: str, x, dtype, device: str, requires_grad: bool = False) -> wp.array:
    """A Warp array of ``dtype`` on ``device`` viewing ``x`` (numpy input is copied).

    ``dtype`` is a float or int scalar type or a float vector type; a vector dtype takes the input's last axis
    (``[N, 3]`` for ``wp.vec3``). torch input must already be on ``device`` and is viewed without a copy
    (float64 tensors are cast on the device); Warp input must match the dtype (a float32 ``[N, 3]`` array is
    viewed as ``vec3``).
    """
    kind = kind_of(x)
    width = FLOAT_DTYPES.get(dtype, 1)
    integer = dtype in (wp.int32, wp.vec4i)
    if kind == "warp":
        if str(x.device) != device:
            raise InputError(f"array is on {x.device}, the call runs on {device}", parameter=name)
        if x.dtype == dtype:
            return x
        if width > 1 and x.dtype == wp.float32 and x.ndim >= 2 and x.shape[-1] == width and x.is_contiguous:
            return x.view(dtype).reshape(x.shape[:-1])
        raise InputError(f"expected a Warp array of {dtype.__name__}, got {x.dtype.__name__}", parameter=name)
    if kind == "torch":
        import torch

        t = x.detach()
        if integer:
            t = t.to(torch.int32)
        elif t.dtype != torch.float32:
            t = t.to(torch.float32)
        if str(wp.device_from_torch(t.device)) != device:
            raise InputError(f"tensor is on {t.device}, the call runs on {device}", parameter=name)
        t = t.contiguous()
        if dtype == wp.vec4i:
            return wp.from_torch(t, dtype=wp.vec4i, requires_grad=False)
        return wp.from_torch(t, dtype=dtype if width > 1 else None, requires_grad=requires_grad)
    host = np.ascontiguousarray(np.asarray(x, dtype=np.int32 if integer else np.float32))
    return wp.array(host, dtype=dtype, device=device, requires_grad=requires_grad)


def export(x: wp.array, kind: str):
    """Return Warp output ``x`` as ``kind``: numpy (a copy), torch (a view) or the Warp array itself.

    Vector dtypes become a last axis in numpy and torch (``vec3 [N]`` -> ``[N, 3]``).
    """
    if kind == "warp":
        return x
    if kind == "torch":
        return wp.to_torch(x, requires_grad=False)
    return x.numpy().copy()


def to_host(x, dtype=None) -> np.ndarray:
    """A host numpy copy of any kind (for building models once, never on a per-call path)."""
    kind = kind_of(x)
    values = x.detach().cpu().numpy() if kind == "torch" else x.numpy() if kind == "warp" else np.asarray(x)
    return values if dtype is None else values.astype(dtype)
