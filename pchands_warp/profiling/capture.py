"""`pchands profile capture`: seconds per reconstructed frame and samples/s through the transmittance kernels,
with the two halves of a training step (field lookup; weights + compositing) timed against torch formulations
of the same step on the same samples in the same run."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator

from pchands_warp.core.timing import best_of
from pchands_warp.profiling.options import CaptureProfile


def default_rig():
    """The bundled synthetic capture of the human hand (20 + 4 views, 128 px)."""
    from pchands_warp.io.library import stages_dir

    return stages_dir() / "captures" / "human_hand_right"


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        import torch

        torch.cuda.synchronize()


def torch_lookup(field, points):
    """Baseline field lookup: torch's ``grid_sample`` (trilinear, align_corners) on the same grids."""
    import torch

    scale = torch.as_tensor(2.0 / (field.upper - field.lower), dtype=torch.float32, device=points.device)
    coords = ((points - torch.as_tensor(field.lower, dtype=torch.float32, device=points.device)) * scale - 1.0)
    coords = coords.flip(-1).view(1, 1, 1, -1, 3)  # grid_sample indexes (x = last axis, …)
    out = []
    for grid in (field.density, field.color):
        volume = grid.permute(3, 0, 1, 2)[None]
        out.append(torch.nn.functional.grid_sample(volume, coords, align_corners=True)[0, :, 0, 0].T)
    return out


def torch_composite(sigma, delta, values, ray, offsets, rays: int):
    """Baseline weights + compositing on packed samples: exclusive segment cumsums of sigma delta."""
    import torch

    tau = sigma * delta
    before = torch.cumsum(tau, 0) - tau
    first = offsets[:-1].long().clamp(max=max(int(tau.numel()) - 1, 0))
    transmittance = torch.exp(-(before - before[first][ray]))
    weights = transmittance * (1.0 - torch.exp(-tau))
    return torch.zeros(rays, values.shape[1], device=values.device).index_add_(0, ray, weights[:, None] * values)


def profile_capture(rig=None, config=None, views: int | None = None, device: str | None = None,
                    repeats: int = CaptureProfile.repeats, baselines: bool = True, progress: bool = True,
                    clean_plates: bool = True) -> Iterator[dict]:
    """Reconstruct ``rig`` once (seconds per frame, samples/s; ``clean_plates`` as in ``reconstruct``) and time
    one training step of its final stage against the torch baselines; yields each row, its baseline included, as
    soon as it is measured."""
    import torch
    import warp as wp

    from pchands_warp import render
    from pchands_warp.capture.fit import Renderer
    from pchands_warp.capture.options import FitConfig
    from pchands_warp.capture.rays import view_rays
    from pchands_warp.capture.reconstruct import reconstruct
    from pchands_warp.capture.rig import load_rig
    from pchands_warp.core.device import resolve_device

    device = resolve_device(device)
    config = config or FitConfig()
    rig = load_rig(rig or default_rig())
    started = time.perf_counter()
    result = reconstruct(rig, config, views=views, device=device, progress=progress,
                         clean_plates=clean_plates)
    frame = time.perf_counter() - started
    m = result.metrics
    yield {"row": "reconstruct one frame", "device": device, "seconds": m["seconds"], "frame_seconds": frame,
           "samples": m["samples"], "samples_per_second": m["samples_per_second"],
           "psnr": m.get("psnr"), "ssim": m.get("ssim"), "chamfer_mm": m.get("chamfer_mm")}
    field = result.fit.field
    for p in field.parameters:
        p.requires_grad_(True)
    renderer = Renderer(field, field.voxel / config.samples_per_voxel, device)
    renderer.update_occupancy(config.occupancy_alpha)
    origins, directions = view_rays([v.camera for v in rig.split("train")], device)
    batch = torch.randint(0, origins.shape[0], (config.rays,), device=device,
                          generator=torch.Generator(device=device).manual_seed(0))
    samples = renderer.sampler.sample(origins[batch], directions[batch], renderer.step, renderer.occupancy,
                                      field.lower, field.spacing, jitter=True)
    n = samples.layout.n

    def ours_lookup():
        (field.sigma(samples.points).sum() + field.rgb(samples.points).sum()).backward()
        _sync(device)

    def baseline_lookup():
        density, color = torch_lookup(field, samples.points)
        (torch.nn.functional.softplus(density).sum() + color.sigmoid().sum()).backward()
        _sync(device)

    sigma = field.sigma(samples.points).detach().requires_grad_(True)
    values = torch.cat([field.rgb(samples.points).detach(), torch.ones(n, 1, device=sigma.device)], 1)
    values.requires_grad_(True)
    offsets = wp.to_torch(samples.layout.offsets)

    def ours_render():
        weights, _ = render.volume_weights(sigma, samples.delta, samples.layout)
        render.composite(weights, values, samples.layout).sum().backward()
        _sync(device)

    def baseline_render():
        torch_composite(sigma, samples.delta, values, samples.ray, offsets, config.rays).sum().backward()
        _sync(device)

    for name, ours, baseline in (("field lookup, fwd+bwd", ours_lookup, baseline_lookup),
                                 ("weights + composite, fwd+bwd", ours_render, baseline_render)):
        row = {"row": name, "device": device, "samples": n, "seconds": best_of(ours, repeats)}
        row["samples_per_second"] = n / row["seconds"]
        if baselines:
            row["torch_seconds"] = best_of(baseline, repeats)
        yield row


def format_capture_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield "Capture: one reconstructed frame, and one training step's halves against torch on the same samples"
    yield f"{'row':<30} {'device':>7} {'samples':>11} {'time':>10} {'samples/s':>10} {'vs torch':>9}  quality"
    for r in rows:
        ratio = f"{r['torch_seconds'] / r['seconds']:.2f}x" if "torch_seconds" in r else "-"
        quality = ""
        if r.get("psnr") is not None:
            quality = f"PSNR {r['psnr']:.2f} dB, SSIM {r['ssim']:.3f}"
            if r.get("chamfer_mm") is not None:
                quality += f", Chamfer {r['chamfer_mm']:.2f} mm"
        shown = f"{r['seconds']:.2f}s" if r["seconds"] >= 1 else f"{r['seconds'] * 1e3:.2f}ms"
        yield (f"{r['row']:<30} {r['device']:>7} {r['samples']:>11} {shown:>10} {r['samples_per_second']:>10.3g} "
               f"{ratio:>9}  {quality}")
