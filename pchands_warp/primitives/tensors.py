"""numpy or torch in, the same kind out: the conversions every primitives module shares."""

from __future__ import annotations

import numpy as np
import torch

from pchands_warp.core.arrays import check_finite, kind_of


def as_tensor(name: str, x, like: torch.Tensor | None = None) -> torch.Tensor:
    """``x`` as a floating torch tensor: numpy becomes float64 (or ``like``'s dtype and device), torch keeps its own
    dtype and device unless ``like`` is given. NaN or inf raise InputError naming ``name``."""
    check_finite(name, x)
    if kind_of(x) == "torch":
        t = x if x.is_floating_point() else x.double()
    else:
        a = np.asarray(x, dtype=np.float64)
        t = torch.as_tensor(a if a.flags.writeable else a.copy())
    return t.to(dtype=like.dtype, device=like.device) if like is not None else t


def output(x: torch.Tensor, numpy: bool):
    """``x`` as numpy (a host copy) when the caller works in numpy, else the tensor itself."""
    return x.detach().cpu().numpy() if numpy else x
