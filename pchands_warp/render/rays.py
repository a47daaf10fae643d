"""Ray layouts: which samples belong to which ray, on a device (a caller may build one and reuse it across calls).

Dense ``[R, S]`` (every ray has S samples) or packed ``[N]`` with ``offsets [R + 1]`` (ray r owns samples
``offsets[r]:offsets[r + 1]``, in depth order). Per-sample channels add a last axis: ``[R, S, C]`` or ``[N, C]``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_indices, kind_of, shape_of
from pchands_warp.core.device import launch_ranges, run_ranges
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import transmittance as kernels


class RayLayout:
    """The packed offsets of a set of rays on one device: ``offsets [R + 1]`` (int32), ``count`` rays, ``n``
    samples, and the dense shape ``(R, S)`` when every ray has S samples (None for packed input)."""

    def __init__(self, offsets: wp.array, count: int, n: int, dense_shape: tuple[int, int] | None):
        self.offsets, self.count, self.n, self.dense_shape = offsets, count, n, dense_shape
        self.device = str(offsets.device)
        self._sample_ray = None

    @property
    def sample_ray(self) -> wp.array:
        """The ray of every sample ``[N]`` (built on the device once, for the per-sample kernels)."""
        if self._sample_ray is None:
            self._sample_ray = wp.empty(self.n, dtype=wp.int32, device=self.device)
            if self.count:
                wp.launch(kernels.sample_rays, dim=self.count, inputs=[self.offsets], outputs=[self._sample_ray],
                          device=self.device, record_tape=False)
        return self._sample_ray

    @classmethod
    def packed(cls, offsets, n: int, device: str) -> RayLayout:
        """From offsets ``[R + 1]`` (numpy, torch or Warp), non-decreasing from 0 to ``n``. numpy and torch
        offsets are checked (torch on its own device); Warp offsets are trusted."""
        kind = kind_of(offsets)
        if kind == "warp":
            if offsets.ndim != 1 or offsets.dtype != wp.int32:
                raise InputError(f"expected a 1-D int32 Warp array, "
                                 f"got {offsets.ndim}-D {offsets.dtype.__name__}", parameter="offsets")
            return cls(offsets, offsets.shape[0] - 1, n, None)
        if kind == "torch":
            import torch

            if offsets.ndim != 1:
                raise InputError(f"expected a 1-D tensor [R + 1], got shape {list(offsets.shape)}",
                                 parameter="offsets")
            t = offsets
            bad = t.numel() == 0 or t.is_floating_point() or bool(t[0] != 0) or bool(t[-1] != n) or \
                bool((t[1:] < t[:-1]).any())
            if bad:
                raise InputError(f"expected [R + 1] integers non-decreasing from 0 to {n} (the sample count)",
                                 parameter="offsets")
            return cls(wp.from_torch(t.to(torch.int32).contiguous()), t.numel() - 1, n, None)
        bounds = np.asarray(offsets)
        if bounds.ndim != 1:
            raise InputError(f"expected a 1-D array [R + 1], got shape {list(bounds.shape)}",
                             parameter="offsets")
        check_indices("offsets", bounds, n + 1)
        bounds = bounds.astype(np.int64)
        if bounds.size == 0 or bounds[0] != 0 or bounds[-1] != n or np.any(np.diff(bounds) < 0):
            shown = f"{bounds[:4].tolist()}…{bounds[-2:].tolist()}" if bounds.size > 6 else bounds.tolist()
            raise InputError(f"expected [R + 1] non-decreasing from 0 to {n} (the sample count), got "
                             f"{shown} ({bounds.size} entries)", parameter="offsets")
        return cls(wp.array(bounds.astype(np.int32), dtype=wp.int32, device=device), bounds.size - 1, n, None)

    @classmethod
    def dense(cls, rays: int, samples: int, device: str) -> RayLayout:
        """``rays`` rays of ``samples`` samples each: offsets ``r * samples``, written on ``device`` by one launch
        (no host array, no upload; cheap enough per call that nothing caches them)."""
        if rays * samples >= np.iinfo(np.int32).max:
            raise InputError(f"sigma: {rays} x {samples} samples exceed the 2^31 a layout can index")
        offsets = wp.empty(rays + 1, dtype=wp.int32, device=device)
        wp.launch(kernels.dense_offsets, dim=rays + 1, inputs=[samples], outputs=[offsets], device=device,
                  record_tape=False)
        return cls(offsets, rays, rays * samples, (rays, samples))

    @property
    def shape(self) -> tuple[int, ...]:
        return self.dense_shape if self.dense_shape is not None else (self.n,)

    def samples(self, name: str, x, channels: bool = False):
        """``x`` as [N] (or [N, C] with ``channels``) after checking it matches the layout (a view, no copy)."""
        shape = shape_of(x)
        per_sample = shape[:-1] if channels else shape
        if per_sample != self.shape or (channels and len(shape) != len(self.shape) + 1):
            want = list(self.shape) + (["C"] if channels else [])
            raise InputError(f"expected shape {want}, got {list(shape)}", parameter=name)
        kind = kind_of(x)
        if kind == "numpy":
            x = np.asarray(x)
        if channels:
            return x.reshape((self.n, shape[-1]))
        return x.flatten() if kind == "warp" else x.reshape(-1)

    def per_sample(self, x):
        """A per-sample output [N] in the caller's layout ([R, S] for dense input)."""
        return x.reshape(self.dense_shape) if self.dense_shape is not None else x

    def launch(self, rec, kernel, inputs: list, outputs: list) -> None:
        """One thread per ray; without a tape, ranges of rays run on every CPU core."""
        if rec.differentiable:
            rec.launch(kernel, self.count, [self.offsets, *inputs], outputs)
            return

        # a range's threads number its rays from 0: per-ray outputs (leading axis R) are sliced with it, per-sample
        # ones (leading axis N, indexed through the offsets) are not; where R == N the two can't be told apart
        per_ray = [a.shape[0] == self.count for a in outputs]
        split = self.count != self.n or not any(per_ray)

        def launch(lo: int, hi: int) -> None:
            sliced = [a[lo:hi] if ray else a for a, ray in zip(outputs, per_ray)]
            wp.launch(kernel, dim=hi - lo, inputs=[self.offsets[lo:hi + 1], *inputs], outputs=sliced,
                      device=self.device, record_tape=False)

        run_ranges(launch_ranges(self.device, self.count, split), launch)


def layout_of(name: str, x, offsets, device: str) -> RayLayout:
    """The layout of a call: ``offsets`` (a ``RayLayout``, or offsets of packed samples ``x [N]``), or dense
    ``x [R, S]`` when ``offsets`` is None."""
    if isinstance(offsets, RayLayout):
        if offsets.device != device:
            raise InputError(f"the layout is on {offsets.device}, the call runs on {device}",
                             parameter="offsets")
        return offsets
    shape = shape_of(x)
    if offsets is None:
        if len(shape) != 2:
            raise InputError(f"a dense layout is [R, S], got {list(shape)}; pass offsets for packed samples",
                             parameter=name)
        return RayLayout.dense(shape[0], shape[1], device)
    if len(shape) != 1:
        raise InputError(f"a packed layout is [N] with offsets [R + 1], got {list(shape)}", parameter=name)
    return RayLayout.packed(offsets, shape[0], device)
