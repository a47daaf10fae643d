"""Density regularisers of Shen et al. 2026 (PCHands capture) on rendering weights (kernel ``weight_penalty`` in
``kernels/transmittance.py``); per ray ``[R]``, same kinds and layouts as ``render.volume``."""

from __future__ import annotations

import warp as wp

from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import transmittance as kernels
from pchands_warp.render.rays import layout_of


def _penalty(weights, t, offsets, mode: int, distance: float, scale: float, device, tape):
    if not (distance > 0 and scale > 0):
        raise InputError(f"penalty distance and scale must be positive, got {distance} and {scale}")
    device = device_of(weights, device)
    rays = layout_of("weights", weights, offsets, device)
    inputs = {"weights": rays.samples("weights", weights), "t": rays.samples("t", t)}

    def op(rec: Recorder, w_wp, t_wp):
        loss = rec.alloc(rays.count, wp.float32, zero=True)
        rays.launch(rec, kernels.weight_penalty, [w_wp, t_wp, mode, float(distance), float(scale)], [loss])
        return (loss,)

    return apply(op, inputs, {"weights": wp.float32, "t": wp.float32}, device, tape=tape)[0]


def near_field_penalty(weights, t, near: float, offsets=None, *, device=None, tape: wp.Tape | None = None):
    """Per-ray ``sum_i w_i max(0, 1 - t_i / near)``: weight within ``near`` of the camera (floaters) costs its
    transport distance out of the near field (the OMT-style regulariser of Shen et al. 2026). Returns ``[R]``."""
    return _penalty(weights, t, offsets, kernels.PENALTY_NEAR, near, 1.0, device, tape)


def far_background_penalty(weights, t, far: float, scale: float = 0.1, offsets=None, *, device=None,
                           tape: wp.Tape | None = None):
    """Per-ray ``sum_i w_i (exp((t_i - far) / scale) - 1)`` over samples beyond ``far``: weight behind the
    capture volume grows exponentially in cost (Shen et al. 2026, containment variant). Returns ``[R]``."""
    return _penalty(weights, t, offsets, kernels.PENALTY_FAR, far, scale, device, tape)


def distortion_penalty(weights, t, delta, layout):
    """Per-ray distortion ``sum_ij w_i w_j |t_i - t_j| + 1/3 sum_i w_i^2 delta_i`` of packed torch samples in
    depth order (``layout``: their ``render.RayLayout``): small where a ray's weight sits in one short interval
    (a surface), large where it is spread along the ray (fog). Mip-NeRF 360 (Barron et al. 2022) eq. 15, the
    double sum in O(N) as 2 sum_i w_i (t_i W_i - S_i), W_i and S_i the sums of w and w t before sample i on its
    ray. Torch (prefix sums, not a Warp kernel), differentiable w.r.t. ``weights`` and ``t``. Returns ``[R]``."""
    import torch

    ray = wp.to_torch(layout.sample_ray).long()
    first = wp.to_torch(layout.offsets)[:-1].long()[ray]  # each sample's ray's first sample
    w, wt = weights.double(), (weights * t).double()
    before_w, before_wt = torch.cumsum(w, 0) - w, torch.cumsum(wt, 0) - wt
    before_w, before_wt = before_w - before_w[first], before_wt - before_wt[first]  # restart at every ray
    per_sample = 2.0 * w * (t.double() * before_w - before_wt) + w * w * delta.double() / 3.0
    out = torch.zeros(layout.count, dtype=torch.float64, device=per_sample.device).index_add_(0, ray, per_sample)
    return out.to(weights.dtype)


def opacity_entropy(opacity, eps: float = 1e-4):
    """Per-ray binary entropy ``-(o log o + (1 - o) log(1 - o))`` of the ray opacity ``o`` (torch ``[R]``, clamped
    to [eps, 1 - eps]): zero for a ray that is clear or opaque, largest for a half-transparent one (fog)."""
    o = opacity.clamp(eps, 1.0 - eps)
    return -(o * o.log() + (1.0 - o) * (1.0 - o).log())
