"""Volume rendering: transmittance, weights, compositing (one or two fields), splats, density regularisers
and mesh extraction (kernels in ``kernels/transmittance.py``).

Layouts: dense ``[R, S]`` (every ray has S samples) or packed ``[N]`` with ``offsets [R + 1]`` (ray r owns
samples ``offsets[r]:offsets[r + 1]``, in depth order). Per-sample channels add a last axis: ``[R, S, C]`` or
``[N, C]``. numpy, torch or Warp arrays in, the same kind out; differentiable w.r.t. every float input through
``wp.Tape`` and torch autograd. Negative densities are clamped to 0 and alphas into [0, 1] inside the kernels
(zero gradient beyond the clamp); NaN or inf in numpy or torch input raises ValueError.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import flatten, kind_of, reshape, run_warp
from pchands_warp.core.device import device_of, launch_ranges, run_ranges
from pchands_warp.kernels import transmittance as kernels

FIELD_MODES = {"additive": 0, "mixture": 1}


class _Rays:
    """Layout of one call: the packed offsets on the device, the ray count and the dense shape, if any."""

    def __init__(self, name: str, x, offsets, device: str):
        shape = tuple(x.shape)
        self.dense = offsets is None
        if self.dense:
            if len(shape) != 2:
                raise ValueError(f"{name}: a dense layout is [R, S], got {list(shape)}; pass offsets for packed samples")
            rays, samples = shape
            bounds = np.arange(rays + 1, dtype=np.int64) * samples
            self.shape = shape
        else:
            if len(shape) != 1:
                raise ValueError(f"{name}: a packed layout is [N] with offsets [R + 1], got {list(shape)}")
            bounds = np.asarray(offsets.cpu() if kind_of(offsets) == "torch" else
                                offsets.numpy() if kind_of(offsets) == "warp" else offsets, dtype=np.int64).reshape(-1)
            if bounds.size == 0 or bounds[0] != 0 or bounds[-1] != shape[0] or np.any(np.diff(bounds) < 0):
                raise ValueError(f"offsets: expected [R + 1] non-decreasing from 0 to len({name}) = {shape[0]}, "
                                 f"got {bounds[:4].tolist()}…{bounds[-2:].tolist()} ({bounds.size} entries)")
            self.shape = (shape[0],)
        self.count = len(bounds) - 1
        self.n = int(bounds[-1])
        self.offsets = wp.array(bounds.astype(np.int32), dtype=wp.int32, device=device)
        self.device = device

    def samples(self, name: str, x, channels: bool = False):
        """``x`` flattened to [N] (or [N, C]) after checking it matches the layout."""
        shape = tuple(x.shape)
        expected = self.shape + ((shape[-1],) if channels and len(shape) == len(self.shape) + 1 else ())
        if shape != expected or (channels and len(shape) != len(self.shape) + 1):
            want = list(self.shape) + (["C"] if channels else [])
            raise ValueError(f"{name}: expected shape {want}, got {list(shape)}")
        if not channels:
            return flatten(x)
        return x.reshape(self.n, shape[-1])

    def per_sample(self, x):
        return reshape(x, self.shape) if self.dense else x

    def zeros(self, shape, requires_grad: bool):
        return wp.zeros(shape, dtype=wp.float32, device=self.device, requires_grad=requires_grad)

    def per_sample_output(self, requires_grad: bool):
        """An [N] output the kernel writes whole (zeroed only for a tape, whose adjoints accumulate)."""
        alloc = wp.zeros if requires_grad else wp.empty
        return alloc(self.n, dtype=wp.float32, device=self.device, requires_grad=requires_grad)


def _launch(kernel, rays: _Rays, inputs: list, outputs: list, requires_grad: bool, record_tape: bool = True) -> None:
    """One thread per ray (ranges of rays on several CPU cores when no tape is recording)."""

    def launch(lo: int, hi: int) -> None:
        wp.launch(kernel, dim=hi - lo, inputs=[rays.offsets[lo:hi + 1], *inputs], outputs=outputs, device=rays.device,
                  record_tape=record_tape)

    run_ranges(launch_ranges(rays.device, rays.count, split=not requires_grad), launch)


def _kind(*arrays) -> str:
    kinds = {kind_of(a) for a in arrays}
    if len(kinds) != 1:
        raise ValueError(f"inputs mix array kinds {sorted(kinds)}; pass all numpy, all torch or all Warp")
    return kinds.pop()


def volume_weights(sigma, delta, offsets=None, *, alpha: bool = False, min_transmittance: float = 0.0, device=None):
    """Weights and transmittance of every sample: ``(weights, transmittance)``, each shaped like ``sigma``.

    alpha_i = 1 - exp(-sigma_i delta_i), T_i = exp(-sum_{j<i} sigma_j delta_j), w_i = T_i alpha_i
    (seed 004 eq. 2.2-2.3, 3.1). With ``alpha=True`` the first argument is alpha_i itself and
    T_i = prod_{j<i} (1 - alpha_j); ``delta`` is then unused (pass None). ``min_transmittance > 0`` terminates
    rays early: samples with T_i below it get zero weight.
    """
    device = device_of(sigma, device)
    rays = _Rays("sigma", sigma, offsets, device)
    if delta is None and not alpha:
        raise ValueError("delta: required unless alpha=True")
    s = rays.samples("sigma", sigma)
    d = s if delta is None else rays.samples("delta", delta)

    def run(s_wp, d_wp, *, requires_grad):
        t = rays.per_sample_output(requires_grad)
        w = rays.per_sample_output(requires_grad)

        def alphas(lo: int, hi: int) -> None:
            wp.launch(kernels.sample_alpha, dim=hi - lo, inputs=[s_wp[lo:hi], d_wp[lo:hi], int(alpha)], outputs=[w[lo:hi]],
                      device=device, record_tape=False)

        run_ranges(launch_ranges(device, rays.n), alphas)
        _launch(kernels.transmittance_scan, rays, [float(min_transmittance), w], [t], False, record_tape=False)
        tape = wp._src.context.runtime.tape  # the caller's active wp.Tape (Warp has no public accessor)
        if requires_grad and tape is not None:
            def backward():
                # An input without gradient still needs a buffer for the kernel to write into.
                grads = [a.grad if a.requires_grad else wp.zeros_like(a) for a in (s_wp, d_wp)]
                _launch(kernels.volume_weights_backward, rays,
                        [s_wp, d_wp, int(alpha), float(min_transmittance), t, w.grad, t.grad], grads,
                        False, record_tape=False)

            tape.record_func(backward, [a for a in (s_wp, d_wp) if a.requires_grad] + [w, t])
        return w, t

    inputs = {"sigma": s} if d is s else {"sigma": s, "delta": d}
    call = run if d is not s else (lambda s_wp, *, requires_grad: run(s_wp, s_wp, requires_grad=requires_grad))
    w, t = run_warp(call, inputs, device, _kind(*inputs.values()))
    return rays.per_sample(w), rays.per_sample(t)


def composite(weights, values, offsets=None, *, device=None):
    """``out[r] = sum_i w_i values_i`` over each ray's samples: ``[R, C]`` (colour, depth, any channel).

    ``weights`` is ``[R, S]`` with ``values [R, S, C]``, or ``[N]`` with ``values [N, C]`` and ``offsets``.
    """
    device = device_of(weights, device)
    rays = _Rays("weights", weights, offsets, device)
    inputs = {"weights": rays.samples("weights", weights), "values": rays.samples("values", values, channels=True)}
    channels = values.shape[-1]

    def run(w_wp, v_wp, *, requires_grad):
        out = rays.zeros((rays.count, channels), requires_grad)
        _launch(kernels.composite, rays, [w_wp, v_wp], [out], requires_grad)
        return (out,)

    return run_warp(run, inputs, device, _kind(*inputs.values()))[0]


def composite_two_fields(sigma_a, color_a, sigma_b, color_b, delta, offsets=None, *, mode: str = "additive", device=None):
    """Colour ``[R, C]`` of two density fields (e.g. object and hand) sharing one transmittance.

    ``mode="additive"`` is seed 004 eq. 3.2: C = sum_i T_i ((1 - e^{-sa_i d_i}) ca_i + (1 - e^{-sb_i d_i}) cb_i)
    with T_i = exp(-sum_{j<i} (sa_j + sb_j) d_j); ``mode="mixture"`` composites the summed density with the
    density-weighted colour (sa ca + sb cb) / (sa + sb), which conserves opacity where fields overlap.
    """
    if mode not in FIELD_MODES:
        raise ValueError(f"mode: expected one of {sorted(FIELD_MODES)}, got '{mode}'")
    device = device_of(sigma_a, device)
    rays = _Rays("sigma_a", sigma_a, offsets, device)
    inputs = {"sigma_a": rays.samples("sigma_a", sigma_a), "color_a": rays.samples("color_a", color_a, channels=True),
              "sigma_b": rays.samples("sigma_b", sigma_b), "color_b": rays.samples("color_b", color_b, channels=True),
              "delta": rays.samples("delta", delta)}
    if color_a.shape[-1] != color_b.shape[-1]:
        raise ValueError(f"color_b: expected {color_a.shape[-1]} channels like color_a, got {color_b.shape[-1]}")

    def run(sa, ca, sb, cb, d, *, requires_grad):
        t = rays.per_sample_output(requires_grad)
        out = rays.zeros((rays.count, ca.shape[1]), requires_grad)
        _launch(kernels.composite_two_fields, rays, [sa, ca, sb, cb, d, FIELD_MODES[mode]], [t, out], requires_grad)
        return (out,)

    return run_warp(run, inputs, device, _kind(*inputs.values()))[0]


def splat_composite(alpha, colors, offsets, *, device=None):
    """Gaussian-splat compositing per pixel: C = sum_i c_i alpha_i prod_{j<i} (1 - alpha_j) (seed 004 eq. 2.11).

    ``alpha [N]`` and ``colors [N, C]`` list each pixel's splats front to back, pixel p owning
    ``offsets[p]:offsets[p + 1]``; returns ``[P, C]``.
    """
    weights, _ = volume_weights(alpha, None, offsets, alpha=True, device=device)
    return composite(weights, colors, offsets, device=device)


def _penalty(weights, t, offsets, mode: int, distance: float, scale: float, device):
    if distance <= 0 or scale <= 0:
        raise ValueError(f"penalty distance and scale must be positive, got {distance} and {scale}")
    device = device_of(weights, device)
    rays = _Rays("weights", weights, offsets, device)
    inputs = {"weights": rays.samples("weights", weights), "t": rays.samples("t", t)}

    def run(w_wp, t_wp, *, requires_grad):
        loss = rays.zeros(rays.count, requires_grad)
        _launch(kernels.weight_penalty, rays, [w_wp, t_wp, mode, float(distance), float(scale)], [loss], requires_grad)
        return (loss,)

    return run_warp(run, inputs, device, _kind(*inputs.values()))[0]


def near_field_penalty(weights, t, near: float, offsets=None, *, device=None):
    """Per-ray ``sum_i w_i max(0, 1 - t_i / near)``: weight within ``near`` of the camera (floaters) costs its
    transport distance out of the near field (the OMT-style regulariser of seed 000 §6). Returns ``[R]``."""
    return _penalty(weights, t, offsets, 0, near, 1.0, device)


def far_background_penalty(weights, t, far: float, scale: float = 0.1, offsets=None, *, device=None):
    """Per-ray ``sum_i w_i (exp((t_i - far) / scale) - 1)`` over samples beyond ``far``: weight behind the
    capture volume grows exponentially in cost (seed 000 §6, containment variant). Returns ``[R]``."""
    return _penalty(weights, t, offsets, 1, far, scale, device)


def extract_mesh(density, iso: float, lower, upper, colors=None, *, largest_component: bool = True,
                 color_distance: float | None = None, color_samples: int = 16, device=None):
    """Surface of ``density [nx, ny, nz]`` at ``iso`` as a ``trimesh.Trimesh`` in the box ``lower``–``upper``.

    Warp's marching cubes extracts the surface, trimesh keeps its largest connected component, and with
    ``colors [nx, ny, nz, C]`` each vertex is coloured by volume rendering a short ray along its normal, from
    ``color_distance`` outside to as far inside (default: two voxels), with ``color_samples`` samples (seed 000
    §6), normalised by that ray's opacity; the result is ``mesh.vertex_attributes["color"]``.
    """
    import trimesh

    device = device_of(density, device)
    grid = np.ascontiguousarray(np.asarray(density, dtype=np.float32))
    if grid.ndim != 3 or min(grid.shape) < 2:
        raise ValueError(f"density: expected a [nx, ny, nz] grid with at least 2 nodes per axis, got {list(grid.shape)}")
    if not np.all(np.isfinite(grid)):
        raise ValueError("density: contains NaN or infinite values")
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    from warp.geometry import IsoSurfaceMarchingCubes

    verts, faces = IsoSurfaceMarchingCubes.extract(
        wp.array(grid, dtype=wp.float32, device=device), float(iso), lower=wp.vec3(*lower), upper=wp.vec3(*upper))
    mesh = trimesh.Trimesh(verts.numpy().astype(np.float64), faces.numpy().reshape(-1, 3), process=True)
    if largest_component and len(mesh.faces):
        parts = mesh.split(only_watertight=False)
        mesh = max(parts, key=lambda part: len(part.faces))
    if len(mesh.faces) and mesh.volume < 0:  # face the normals outwards, where the density falls
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    if colors is None or not len(mesh.vertices):
        return mesh
    colors = np.ascontiguousarray(np.asarray(colors, dtype=np.float32))
    if colors.shape[:3] != grid.shape or colors.ndim != 4:
        raise ValueError(f"colors: expected shape {list(grid.shape) + ['C']}, got {list(colors.shape)}")
    spacing = (upper - lower) / (np.array(grid.shape) - 1)
    distance = float(color_distance if color_distance is not None else 2.0 * spacing.max())
    normals = mesh.vertex_normals
    out = wp.zeros((len(mesh.vertices), colors.shape[3]), dtype=wp.float32, device=device)
    opacity = wp.zeros(len(mesh.vertices), dtype=wp.float32, device=device)
    wp.launch(kernels.proximity_colors, dim=len(mesh.vertices),
              inputs=[wp.array(grid[..., None], dtype=wp.float32, device=device), wp.array(colors, dtype=wp.float32, device=device),
                      wp.vec3(*lower), wp.vec3(*spacing), wp.array(mesh.vertices.astype(np.float32), dtype=wp.vec3, device=device),
                      wp.array(normals.astype(np.float32), dtype=wp.vec3, device=device), distance, int(color_samples)],
              outputs=[out, opacity], device=device)
    mesh.vertex_attributes["color"] = out.numpy()
    return mesh
