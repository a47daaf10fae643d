"""Rays of a rig's views and their samples inside the capture box, packed per ray, with empty-space skipping.

Samples are evenly ``step`` apart along each ray between its entry into and exit from the box (stratified:
one random offset per ray while training); samples in cells the occupancy grid marks empty are dropped, so the
transmittance kernels only see the rest, ray ``r`` owning ``offsets[r]:offsets[r + 1]`` (``render.RayLayout``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from pchands_warp.core.device import init_warp
from pchands_warp.render import RayLayout

MAX_CANDIDATES = 1 << 23  # ray x step candidates examined at once (bounds the temporary memory)


def view_rays(cameras, device: str):
    """Origins and unit directions ``[sum H W, 3]`` (torch, float32) of every pixel of ``cameras``."""
    import torch

    origins, directions = zip(*(c.rays() for c in cameras))
    return (torch.tensor(np.concatenate(origins), dtype=torch.float32, device=device),
            torch.tensor(np.concatenate(directions), dtype=torch.float32, device=device))


def box_intervals(origins, directions, lower, upper):
    """Entry and exit distances ``(t_in [R], t_out [R])`` of rays through the box (slab method); rays that
    miss it get t_out <= t_in. Starts no earlier than the origin."""
    import torch

    lo = torch.as_tensor(lower, dtype=torch.float32, device=origins.device)
    hi = torch.as_tensor(upper, dtype=torch.float32, device=origins.device)
    inverse = 1.0 / torch.where(directions.abs() < 1e-12, torch.full_like(directions, 1e-12), directions)
    a, b = (lo - origins) * inverse, (hi - origins) * inverse
    t_in = torch.minimum(a, b).amax(dim=1).clamp(min=0.0)
    t_out = torch.maximum(a, b).amin(dim=1)
    return t_in, t_out


@dataclass
class PackedSamples:
    """Samples of a batch of rays: ``ray [N]`` (which ray), ``t [N]`` (distance along it), ``points [N, 3]``,
    ``delta [N]`` (the step), and their ``layout`` (``render.RayLayout`` over ``R`` rays)."""

    ray: object
    t: object
    points: object
    delta: object
    layout: RayLayout


class RaySampler:
    """Packs samples of ray batches, reusing one offsets buffer (viewed once by Warp) for every batch."""

    def __init__(self, lower, upper, device: str):
        import torch

        init_warp()
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.device = device
        self._offsets = torch.zeros(1, dtype=torch.int32, device=device)
        self._offsets_wp = wp.from_torch(self._offsets)

    def _offsets_for(self, rays: int):
        import torch

        if self._offsets.numel() < rays + 1:
            self._offsets = torch.zeros(rays + 1, dtype=torch.int32, device=self.device)
            self._offsets_wp = wp.from_torch(self._offsets)
        return self._offsets[:rays + 1], self._offsets_wp[:rays + 1]

    def sample(self, origins, directions, step: float, occupancy=None, occupancy_lower=None,
               occupancy_cell=None, jitter=None) -> PackedSamples:
        """Samples of rays ``origins, directions [R, 3]`` inside the box every ``step`` metres, dropping those in
        cells where ``occupancy [cx, cy, cz]`` (bool, cells of ``occupancy_cell`` metres from
        ``occupancy_lower``) is False; with ``jitter`` (a ``torch.Generator``) each ray's samples shift by a random
        fraction of a step drawn from it, else they sit mid-step."""
        import torch

        t_in, t_out = box_intervals(origins, directions, self.lower, self.upper)
        rays = origins.shape[0]
        longest = float(np.linalg.norm(self.upper - self.lower))
        steps = max(1, int(np.ceil(longest / step)))
        shift = (torch.rand(rays, device=origins.device, generator=jitter) if jitter is not None
                 else torch.full((rays,), 0.5, device=origins.device))
        keep_ray, keep_t = [], []
        chunk = max(1, MAX_CANDIDATES // steps)
        k = torch.arange(steps, device=origins.device, dtype=torch.float32)
        for lo in range(0, rays, chunk):
            hi = min(rays, lo + chunk)
            t = t_in[lo:hi, None] + (k[None, :] + shift[lo:hi, None]) * step
            inside = t < t_out[lo:hi, None]
            if occupancy is not None:
                p = origins[lo:hi, None, :] + t[..., None] * directions[lo:hi, None, :]
                cell = torch.as_tensor(occupancy_cell, dtype=torch.float32, device=origins.device)
                base = torch.as_tensor(occupancy_lower, dtype=torch.float32, device=origins.device)
                index = ((p - base) / cell).long()
                for axis in range(3):
                    index[..., axis].clamp_(0, occupancy.shape[axis] - 1)
                inside &= occupancy[index[..., 0], index[..., 1], index[..., 2]]
            ray, column = torch.nonzero(inside, as_tuple=True)
            keep_ray.append(ray + lo)
            keep_t.append(t[ray, column])
        ray, t = torch.cat(keep_ray), torch.cat(keep_t)
        return self._pack(ray, t, origins[ray] + t[:, None] * directions[ray], torch.full_like(t, step), rays)

    def subset(self, samples: PackedSamples, keep) -> PackedSamples:
        """The samples where ``keep [N]`` (bool) holds, on the same rays (the offsets buffer is reused: the
        layout of ``samples`` is stale afterwards)."""
        return self._pack(samples.ray[keep], samples.t[keep], samples.points[keep], samples.delta[keep],
                          samples.layout.count)

    def _pack(self, ray, t, points, delta, rays: int) -> PackedSamples:
        import torch

        offsets, offsets_wp = self._offsets_for(rays)
        offsets[1:] = torch.cumsum(torch.bincount(ray, minlength=rays), dim=0)
        return PackedSamples(ray, t, points, delta, RayLayout.packed(offsets_wp, int(ray.numel()), self.device))
