"""Volume rendering along rays: transmittance, weights, compositing (one or two fields) and splats (kernels in
``kernels/transmittance.py``).

Layouts (``render.rays``): dense ``[R, S]`` or packed ``[N]`` with ``offsets [R + 1]`` or a prebuilt
``RayLayout`` (reuse one across calls: no offsets upload or check per call). numpy, torch or Warp arrays in,
the same kind out, torch and Warp without host copies; differentiable w.r.t. every float input through torch
autograd or, for Warp arrays with ``requires_grad``, the ``tape=`` they record onto. Negative densities are
clamped to 0 and alphas into [0, 1] inside the kernels (the clamp passes gradients at its bounds, as torch's
does, so a density of exactly 0 still learns); NaN or inf in host input raises InputError.
"""

from __future__ import annotations

import warp as wp

from pchands_warp.core.arrays import check_non_negative, common_kind
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import transmittance as kernels
from pchands_warp.render.rays import RayLayout, layout_of

FIELD_MODES = {"additive": kernels.FIELD_ADDITIVE, "mixture": kernels.FIELD_MIXTURE}


WEIGHT_METHODS = ("ray", "tile")
COMPOSITE_METHODS = ("ray", "scan")
RAY_BLOCK = kernels.RAY_BLOCK  # threads per ray of the "tile" method


def _weights_by_ray(rays: RayLayout, s_wp, d_wp, alpha: bool, min_t: float, w, t):
    """One thread per ray (ranges of rays on every CPU core); returns the backward pass."""
    plain = Recorder(None, rays.device)
    rays.launch(plain, kernels.ray_weights, [s_wp, d_wp, int(alpha), min_t], [w, t])

    def backward(grads):
        rays.launch(plain, kernels.volume_weights_backward, [s_wp, d_wp, int(alpha), min_t, t, w.grad, t.grad], grads)

    return backward


def _weights_by_tile(rays: RayLayout, s_wp, d_wp, alpha: bool, min_t: float, w, t):
    """One block of ``RAY_BLOCK`` threads per ray, a block-wide scan per chunk of samples; returns the
    backward."""
    def launch(kernel, inputs, outputs):
        if rays.count:
            wp.launch_tiled(kernel, dim=[rays.count], inputs=[rays.offsets, *inputs], outputs=outputs,
                            block_dim=RAY_BLOCK, device=rays.device, record_tape=False)

    launch(kernels.ray_weights_tiled, [s_wp, d_wp, int(alpha), min_t], [w, t])
    return lambda grads: launch(kernels.volume_weights_backward_tiled,
                                [s_wp, d_wp, int(alpha), min_t, t, w.grad, t.grad], grads)


WEIGHT_RUNS = {"ray": _weights_by_ray, "tile": _weights_by_tile}


def volume_weights(sigma, delta, offsets=None, *, alpha: bool = False, min_transmittance: float = 0.0, device=None,
                   tape: wp.Tape | None = None, method: str | None = None):
    """Weights and transmittance of every sample: ``(weights, transmittance)``, each shaped like ``sigma``.

    alpha_i = 1 - exp(-sigma_i delta_i), T_i = exp(-sum_{j<i} sigma_j delta_j), w_i = T_i alpha_i
    (Pokhariya, thesis, eqs. 2.2-2.3, 3.1). With ``alpha=True`` the first argument is alpha_i itself and
    T_i = prod_{j<i} (1 - alpha_j); ``delta`` is then unused (pass None). ``min_transmittance > 0`` terminates
    rays early: samples with T_i below it get zero weight. ``method``: "ray" (one thread per ray, the CPU
    default) or "tile" (one block per ray, block-wide scans; the CUDA default); they agree to float32 rounding
    ("tile" treats T below e^-50 as 0).
    """
    device = device_of(sigma, device)
    if delta is None and not alpha:
        raise InputError("required unless alpha=True", parameter="delta")
    if not 0.0 <= min_transmittance <= 1.0:
        raise InputError(f"must lie in [0, 1], got {min_transmittance}",
                         parameter="min_transmittance")
    method = method or ("tile" if device.startswith("cuda") else "ray")
    if method not in WEIGHT_METHODS:
        raise InputError(f"expected one of {WEIGHT_METHODS}, got '{method}'", parameter="method")
    rays = layout_of("sigma", sigma, offsets, device)
    inputs = {"sigma": rays.samples("sigma", sigma)}
    if delta is not None and not alpha:
        inputs["delta"] = rays.samples("delta", delta)
        check_non_negative("delta", inputs["delta"])
    common_kind(**inputs)
    run = WEIGHT_RUNS[method]

    def op(rec: Recorder, s_wp: wp.array, d_wp: wp.array | None = None):
        d_wp = s_wp if d_wp is None else d_wp
        t = rec.alloc(rays.n, wp.float32)
        w = rec.alloc(rays.n, wp.float32)
        backward = run(rays, s_wp, d_wp, alpha, float(min_transmittance), w, t)

        def record():
            # an input without gradient still needs a buffer for the kernel to write into
            grads = [s_wp.grad if s_wp.grad is not None else wp.zeros_like(s_wp),
                     d_wp.grad if d_wp.grad is not None and d_wp is not s_wp else wp.zeros_like(d_wp)]
            if rays.n:
                backward(grads)

        rec.backward(record, [s_wp, d_wp, w, t])
        return w, t

    w, t = apply(op, inputs, dict.fromkeys(inputs, wp.float32), device, tape=tape)
    return rays.per_sample(w), rays.per_sample(t)


def composite(weights, values, offsets=None, *, device=None, tape: wp.Tape | None = None, method: str | None = None):
    """``out[r] = sum_i w_i values_i`` over each ray's samples: ``[R, C]`` (colour, depth, any channel).

    ``weights`` is ``[R, S]`` with ``values [R, S, C]``, or ``[N]`` with ``values [N, C]`` and ``offsets``.
    ``method``: "ray" (one thread per ray, the CPU default) or "scan" (one thread per sample, the CUDA default).
    """
    device = device_of(weights, device)
    method = method or ("scan" if device.startswith("cuda") else "ray")
    if method not in COMPOSITE_METHODS:
        raise InputError(f"expected one of {COMPOSITE_METHODS}, got '{method}'", parameter="method")
    rays = layout_of("weights", weights, offsets, device)
    inputs = {"weights": rays.samples("weights", weights), "values": rays.samples("values", values, channels=True)}
    channels = inputs["values"].shape[-1]

    def op(rec: Recorder, w_wp, v_wp):
        out = rec.alloc((rays.count, channels), wp.float32, zero=True)
        if method == "ray":
            rays.launch(rec, kernels.composite, [w_wp, v_wp], [out])
        elif rays.n:
            rec.launch(kernels.composite_samples, rays.n, [rays.sample_ray, w_wp, v_wp], [out])
        return (out,)

    return apply(op, inputs, {"weights": wp.float32, "values": wp.float32}, device, tape=tape)[0]


def composite_two_fields(sigma_a, color_a, sigma_b, color_b, delta, offsets=None, *, mode: str = "additive",
                         device=None, tape: wp.Tape | None = None):
    """Colour ``[R, C]`` of two density fields (e.g. object and hand) sharing one transmittance.

    ``mode="additive"`` is Pokhariya, thesis, eq. 3.2: C = sum_i T_i ((1 - e^{-sa_i d_i}) ca_i + (1 - e^{-sb_i d_i})
    cb_i) with T_i = exp(-sum_{j<i} (sa_j + sb_j) d_j); ``mode="mixture"`` composites the summed density with the
    density-weighted colour (sa ca + sb cb) / (sa + sb), which conserves opacity where fields overlap.
    """
    if mode not in FIELD_MODES:
        raise InputError(f"expected one of {sorted(FIELD_MODES)}, got '{mode}'", parameter="mode")
    device = device_of(sigma_a, device)
    rays = layout_of("sigma_a", sigma_a, offsets, device)
    inputs = {"sigma_a": rays.samples("sigma_a", sigma_a), "color_a": rays.samples("color_a", color_a, channels=True),
              "sigma_b": rays.samples("sigma_b", sigma_b), "color_b": rays.samples("color_b", color_b, channels=True),
              "delta": rays.samples("delta", delta)}
    if inputs["color_a"].shape[-1] != inputs["color_b"].shape[-1]:
        raise InputError(f"expected {inputs['color_a'].shape[-1]} channels like color_a, "
                         f"got {inputs['color_b'].shape[-1]}", parameter="color_b")

    def op(rec: Recorder, sa, ca, sb, cb, d):
        t = rec.alloc(rays.n, wp.float32)
        out = rec.alloc((rays.count, ca.shape[1]), wp.float32, zero=True)
        rays.launch(rec, kernels.composite_two_fields, [sa, ca, sb, cb, d, FIELD_MODES[mode]], [t, out])
        return (out,)

    return apply(op, inputs, dict.fromkeys(inputs, wp.float32), device, tape=tape)[0]


def splat_composite(alpha, colors, offsets, *, device=None, tape: wp.Tape | None = None):
    """Gaussian-splat compositing per pixel: C = sum_i c_i alpha_i prod_{j<i} (1 - alpha_j)
    (Pokhariya, thesis, eq. 2.11).

    ``alpha [N]`` and ``colors [N, C]`` list each pixel's splats front to back, pixel p owning
    ``offsets[p]:offsets[p + 1]``; returns ``[P, C]``.
    """
    device = device_of(alpha, device)
    layout = offsets if isinstance(offsets, RayLayout) else layout_of("alpha", alpha, offsets, device)
    weights, _ = volume_weights(alpha, None, layout, alpha=True, device=device, tape=tape)
    return composite(weights, colors, layout, device=device, tape=tape)
