"""Density regularisers of seed 000 §6 on rendering weights (kernel ``weight_penalty`` in
``kernels/transmittance.py``); per ray ``[R]``, same kinds and layouts as ``render.volume``."""

from __future__ import annotations

import warp as wp

from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of
from pchands_warp.kernels import transmittance as kernels
from pchands_warp.render.rays import layout_of


def _penalty(weights, t, offsets, mode: int, distance: float, scale: float, device, tape):
    if not (distance > 0 and scale > 0):
        raise ValueError(f"penalty distance and scale must be positive, got {distance} and {scale}")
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
    transport distance out of the near field (the OMT-style regulariser of seed 000 §6). Returns ``[R]``."""
    return _penalty(weights, t, offsets, kernels.PENALTY_NEAR, near, 1.0, device, tape)


def far_background_penalty(weights, t, far: float, scale: float = 0.1, offsets=None, *, device=None,
                           tape: wp.Tape | None = None):
    """Per-ray ``sum_i w_i (exp((t_i - far) / scale) - 1)`` over samples beyond ``far``: weight behind the
    capture volume grows exponentially in cost (seed 000 §6, containment variant). Returns ``[R]``."""
    return _penalty(weights, t, offsets, kernels.PENALTY_FAR, far, scale, device, tape)
