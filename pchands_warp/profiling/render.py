"""`pchands profile render`: volume-rendering samples/s, forward and forward+backward, against baselines in
the same process (vectorised numpy, torch autograd, and nerfacc where installed)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import warp as wp

from pchands_warp import render
from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.core.timing import best_of
from pchands_warp.profiling.bandwidth import PEAK_NOTE, copy_bandwidth
from pchands_warp.profiling.options import RenderProfile

NUMPY_MAX_SAMPLES = 5_000_000


def numpy_weights(sigma: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Baseline: dense weights by cumulative sums, vectorised over rays."""
    tau = sigma * delta
    return np.exp(-(np.cumsum(tau, axis=1) - tau)) * (1.0 - np.exp(-tau))


def _torch_baseline(sigma: np.ndarray, delta: np.ndarray, device: str):
    try:
        import torch
    except ImportError:
        return None
    dev = "cpu" if device == "cpu" else device
    s = torch.tensor(sigma, device=dev, requires_grad=True)
    d = torch.tensor(delta, device=dev)

    def forward():
        tau = s * d
        return torch.exp(-(torch.cumsum(tau, dim=1) - tau)) * (1.0 - torch.exp(-tau))

    def sync():
        if dev != "cpu":
            torch.cuda.synchronize()

    def fwd():
        with torch.no_grad():
            forward()
        sync()

    def fwd_bwd():
        forward().sum().backward()
        s.grad = None
        sync()

    return fwd, fwd_bwd


def _nerfacc_baseline(sigma: np.ndarray, delta: np.ndarray, device: str):
    try:
        import nerfacc
        import torch
    except ImportError:
        return None
    if device == "cpu":
        return None
    rays, samples = sigma.shape
    s = torch.tensor(sigma.ravel(), device=device, requires_grad=True)
    t_starts = torch.tensor(np.cumsum(delta, axis=1).ravel() - delta.ravel(), device=device)
    t_ends = t_starts + torch.tensor(delta.ravel(), device=device)
    ray_indices = torch.arange(rays, device=device).repeat_interleave(samples)

    def fwd():
        with torch.no_grad():
            nerfacc.render_weight_from_density(t_starts, t_ends, s, ray_indices=ray_indices, n_rays=rays)
        torch.cuda.synchronize()

    def fwd_bwd():
        w, _, _ = nerfacc.render_weight_from_density(t_starts, t_ends, s, ray_indices=ray_indices, n_rays=rays)
        w.sum().backward()
        s.grad = None
        torch.cuda.synchronize()

    return fwd, fwd_bwd


def profile_render(shapes=RenderProfile.rays, device: str | None = None, repeats: int = RenderProfile.repeats,
                   baselines: bool = True) -> Iterator[dict]:
    """Time ``render.volume_weights`` on packed rays of each (rays, samples) shape; yields one row per shape, its
    baselines included, as soon as it is measured."""
    init_warp()
    device = resolve_device(device)
    rng = np.random.default_rng(0)
    peak = copy_bandwidth(device)
    for rays, samples in shapes:
        n = rays * samples
        sigma_np = rng.uniform(0.0, 2.0, (rays, samples)).astype(np.float32)
        delta_np = np.full((rays, samples), 0.01, np.float32)
        offsets = np.arange(rays + 1, dtype=np.int64) * samples
        layout = render.RayLayout.packed(offsets, n, device)  # built once, as a caller reusing a layout would
        sigma = wp.array(sigma_np.ravel(), dtype=wp.float32, device=device, requires_grad=True)
        delta = wp.array(delta_np.ravel(), dtype=wp.float32, device=device, requires_grad=True)
        sigma_fwd, delta_fwd = wp.clone(sigma, requires_grad=False), wp.clone(delta, requires_grad=False)
        seed = wp.ones(n, dtype=wp.float32, device=device)

        def fwd(method=None):
            render.volume_weights(sigma_fwd, delta_fwd, layout, method=method)
            wp.synchronize_device(device)

        def fwd_bwd(method=None):
            tape = wp.Tape()
            w, _ = render.volume_weights(sigma, delta, layout, tape=tape, method=method)
            tape.backward(grads={w: seed})
            tape.zero()
            wp.synchronize_device(device)

        row = {"device": device, "rays": rays, "samples": samples, "forward_s": best_of(fwd, repeats),
               "forward_backward_s": best_of(fwd_bwd, repeats), "peak_bytes_per_s": peak}
        if baselines:
            if device.startswith("cuda"):  # the per-ray kernels (the CPU path) on the same card
                row["per_ray_forward_s"] = best_of(lambda: fwd("ray"), repeats)
                row["per_ray_forward_backward_s"] = best_of(lambda: fwd_bwd("ray"), repeats)
            if n <= NUMPY_MAX_SAMPLES:
                row["numpy_forward_s"] = best_of(lambda: numpy_weights(sigma_np, delta_np), repeats)
            for name, factory in (("torch", _torch_baseline), ("nerfacc", _nerfacc_baseline)):
                timed = factory(sigma_np, delta_np, device) if n <= NUMPY_MAX_SAMPLES or device != "cpu" else None
                if timed is not None:
                    row[f"{name}_forward_s"] = best_of(timed[0], repeats)
                    row[f"{name}_forward_backward_s"] = best_of(timed[1], repeats)
        yield row


FORWARD_BYTES, FORWARD_BACKWARD_BYTES = 16, 44  # per sample: sigma, delta in and w, T out; + T, gw, gT in, grads out


def format_render_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield ("Volume-rendering weights (packed rays): samples/s, GB/s of the arrays each pass must move "
           f"({FORWARD_BYTES} and {FORWARD_BACKWARD_BYTES} bytes a sample), and our speed-up over each baseline (x; "
           f"per-ray = this project's CPU kernels on the same device); {PEAK_NOTE}")
    yield (f"{'device':>8} {'rays':>9} {'samples':>7} {'fwd':>10} {'fwd+bwd':>10} {'fwd/s':>9} {'fwd+bwd/s':>10} "
           f"{'GB/s f':>7} {'% peak':>6} {'GB/s f+b':>8} {'% peak':>6} {'vs numpy':>9} {'vs torch fwd':>12} "
           f"{'vs torch f+b':>12} "
           f"{'vs nerfacc fwd':>14} {'vs nerfacc f+b':>14} {'vs per-ray f':>12} {'vs per-ray f+b':>14}")
    for r in rows:
        n = r["rays"] * r["samples"]

        def ratio(key, ours):
            return f"{r[key] / r[ours]:.1f}x" if key in r else "-"

        forward, both = FORWARD_BYTES * n / r["forward_s"], FORWARD_BACKWARD_BYTES * n / r["forward_backward_s"]

        yield (
            f"{r['device']:>8} {r['rays']:>9} {r['samples']:>7} {r['forward_s'] * 1e3:>8.3f}ms "
            f"{r['forward_backward_s'] * 1e3:>8.3f}ms {n / r['forward_s']:>9.3g} {n / r['forward_backward_s']:>10.3g} "
            f"{forward / 1e9:>7.1f} {100 * forward / r['peak_bytes_per_s']:>6.1f} "
            f"{both / 1e9:>8.1f} {100 * both / r['peak_bytes_per_s']:>6.1f} "
            f"{ratio('numpy_forward_s', 'forward_s'):>9} {ratio('torch_forward_s', 'forward_s'):>12} "
            f"{ratio('torch_forward_backward_s', 'forward_backward_s'):>12} "
            f"{ratio('nerfacc_forward_s', 'forward_s'):>14} "
            f"{ratio('nerfacc_forward_backward_s', 'forward_backward_s'):>14} "
            f"{ratio('per_ray_forward_s', 'forward_s'):>12} "
            f"{ratio('per_ray_forward_backward_s', 'forward_backward_s'):>14}")
