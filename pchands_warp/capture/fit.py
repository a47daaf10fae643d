"""Fitting a density field to calibrated views, mask-free (Shen et al. 2026, PCHands capture): photometric loss through
the transmittance kernels (``render.volume_weights`` / ``render.composite``, Pokhariya, thesis, eqs. 2.2-2.3), the
density regularisers of Shen et al. (``render.near_field_penalty``, ``render.far_background_penalty``), two priors
for a surface over fog (``render.opacity_entropy``, ``render.distortion_penalty``), Adam on the voxel grids and the
backdrop texture, occupancy-based empty-space skipping, and coarse-to-fine stages whose boxes shrink to the occupied
region (the tighter foreground box).

Every ray ends on the backdrop, C = sum_i w_i c_i + T_N c_bg. Where the rig has clean plates (each camera's image
of the empty rig), c_bg is the ray's pixel in its view's plate. Otherwise the backdrop is learned, from every ray
through its T_N (the capture box covers nearly every pixel of a rig's views, so rays that miss it are too few to
learn from); it cannot take over the foreground where other views see the same backdrop point past the subject,
which is why the synthetic rig's backdrop stands just behind the cameras (``capture.synth``) and why few views need
the plates (README: Capture)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from pchands_warp import render
from pchands_warp.capture.background import Backdrop, backdrop_size
from pchands_warp.capture.field import DensityField
from pchands_warp.capture.options import FitConfig
from pchands_warp.capture.rays import RaySampler, view_rays
from pchands_warp.core.errors import InputError
from pchands_warp.core.limits import check_fit_rays

MIN_TRANSMITTANCE = 1e-3  # samples behind this much transmittance are dropped before the differentiable pass


@dataclass
class FitResult:
    field: DensityField
    backdrop: Backdrop | None  # the learned backdrop; None where the fit was given clean plates
    seconds: float
    samples: int  # samples through the transmittance kernels, all iterations
    history: list = field(default_factory=list)  # (iteration, loss, batch PSNR)


class Renderer:
    """Renders rays of the field in front of given background colours; ``occupancy`` (cells of the field) skips
    empty space."""

    def __init__(self, field: DensityField, step: float, device: str, min_transmittance: float = MIN_TRANSMITTANCE):
        self.field, self.step, self.device = field, step, device
        self.min_transmittance = min_transmittance
        self.sampler = RaySampler(field.lower, field.upper, device)
        self.occupancy = None

    def update_occupancy(self, alpha: float) -> None:
        self.occupancy = self.field.occupancy(self.step, alpha)

    def __call__(self, origins, directions, background=None, jitter=None):
        """``(rgb [R, 3], opacity [R], samples, weights [N])`` of the rays in front of ``background [R, 3]``
        (black where None); weights None without samples; ``jitter``: a ``torch.Generator`` for the samples'
        offsets (``RaySampler.sample``), None for mid-step samples."""
        import torch

        if background is None:
            background = torch.zeros_like(origins)

        samples = self.sampler.sample(origins, directions, self.step, self.occupancy, self.field.lower,
                                      self.field.spacing, jitter)
        with torch.no_grad():  # early termination: drop the samples behind opaque surfaces
            _, transmittance = render.volume_weights(self.field.sigma(samples.points), samples.delta, samples.layout)
        samples = self.sampler.subset(samples, transmittance > self.min_transmittance)
        if not samples.layout.n:  # every ray passes through empty space only
            return background, torch.zeros_like(background[:, 0]), samples, None
        sigma, rgb = self.field.sigma(samples.points), self.field.rgb(samples.points)
        weights, _ = render.volume_weights(sigma, samples.delta, samples.layout)
        values = torch.cat([rgb, torch.ones_like(sigma)[:, None]], dim=1)
        out = render.composite(weights, values, samples.layout)
        opacity = out[:, 3]
        color = out[:, :3] + (1.0 - opacity)[:, None] * background
        return color, opacity, samples, weights


def pixel_colors(images, device: str):
    """The pixels of ``images`` (each ``[H, W, 3]``) as one ``[sum H W, 3]`` float32 tensor, in ``view_rays``'
    order."""
    import torch

    return torch.tensor(np.concatenate([np.asarray(i, dtype=np.float32).reshape(-1, 3) for i in images]),
                        device=device)


def total_variation(grid):
    """Mean squared difference of neighbouring nodes along the three axes of ``grid [nx, ny, nz, C]``."""
    return sum(grid.diff(dim=axis).square().mean() for axis in range(3))


def penalty_distances(cameras, lower, upper, config: FitConfig) -> tuple[float, float, float]:
    """``(near, far, far_scale)`` in metres from the cameras' distances to the capture centre."""
    center = 0.5 * (np.asarray(lower) + np.asarray(upper))
    distance = np.array([np.linalg.norm(c.center - center) for c in cameras])
    return (config.near_fraction * distance.min(), config.far_fraction * distance.max(),
            config.far_scale * distance.max())


def fit_field(cameras, images, lower, upper, backdrop_center=None, backdrop_radius=None,
              config: FitConfig | None = None, device: str = "cpu", progress: bool = False,
              clean_plates=None) -> FitResult:
    """Fit a field to ``images [H, W, 3]`` (linear RGB in [0, 1]) seen by ``cameras`` inside the capture box
    ``lower``–``upper``, in front of ``clean_plates`` (one ``[H, W, 3]`` per camera) or, where None, a learned
    backdrop on the sphere ``backdrop_center``/``backdrop_radius`` (at infinity where None); ``device`` is a
    torch/Warp device ("cpu", "cuda:0")."""
    import torch
    from tqdm import tqdm

    config = config or FitConfig()
    if len(cameras) != len(images) or not cameras:
        raise InputError(f"expected one image per camera ({len(cameras)}), got {len(images)}",
                         parameter="images")
    generator = torch.Generator(device=device).manual_seed(config.seed)
    origins, directions = view_rays(cameras, device)
    target = pixel_colors(images, device)
    longest = float(np.max(np.asarray(upper) - np.asarray(lower)))
    final_voxel = longest / (config.stages[-1].voxels - 1)
    field = DensityField.empty(lower, upper, longest / (config.stages[0].voxels - 1), 1.0 / final_voxel, device,
                               config.initial_raw_density)
    backdrop = plates = None
    if clean_plates is not None:
        if len(clean_plates) != len(cameras):
            raise InputError(f"expected one per camera ({len(cameras)}), got {len(clean_plates)}",
                             parameter="clean_plates")
        plates = pixel_colors(clean_plates, device)
    else:
        size = config.backdrop_size or backdrop_size(cameras, backdrop_center, backdrop_radius)
        backdrop = Backdrop(backdrop_center, backdrop_radius, size, device)
        backdrop_uv = backdrop.coordinates(origins, directions)
    diagonal = float(np.linalg.norm(np.asarray(upper) - np.asarray(lower)))
    near, far, far_scale = penalty_distances(cameras, lower, upper, config)
    started, total_samples, history, iteration = time.perf_counter(), 0, [], 0
    bar = tqdm(total=sum(s.iterations for s in config.stages), desc="fit field", disable=not progress)
    for number, stage in enumerate(config.stages):
        voxel = longest / (stage.voxels - 1)
        if number:
            box = field.occupied_box(config.crop_alpha, config.crop_margin * field.voxel)
            lo, hi = box if box is not None else (field.lower, field.upper)
            field = field.resampled(lo, hi, voxel)
        step = voxel / config.samples_per_voxel
        check_fit_rays(config.rays, int(np.ceil(np.linalg.norm(field.upper - field.lower) / step)), device, "rays",
                       "rays")
        renderer = Renderer(field, step, device)
        groups = [{"params": field.parameters, "lr": config.lr}]
        if backdrop is not None:
            groups.append({"params": [backdrop.texture], "lr": config.backdrop_lr})
        optimizer = torch.optim.Adam(groups)
        decay = torch.optim.lr_scheduler.ExponentialLR(optimizer, config.lr_decay ** (1.0 / stage.iterations))
        for k in range(stage.iterations):
            if (number or k >= config.warmup) and k % config.occupancy_every == 0:
                renderer.update_occupancy(config.occupancy_alpha)
            batch = torch.randint(0, origins.shape[0], (config.rays,), device=device, generator=generator)
            background = plates[batch] if backdrop is None else backdrop.color(backdrop_uv[batch])
            color, opacity, samples, weights = renderer(origins[batch], directions[batch], background, jitter=generator)
            mse = torch.mean((color - target[batch]) ** 2)
            loss = mse + config.opacity_weight * opacity.mean()
            if config.entropy_weight:
                loss = loss + config.entropy_weight * render.opacity_entropy(opacity).mean()
            if config.tv_weight:
                loss = loss + config.tv_weight * total_variation(field.density)
            if weights is not None and config.distortion_weight:
                loss = loss + config.distortion_weight * render.distortion_penalty(
                    weights, samples.t / diagonal, samples.delta / diagonal, samples.layout).mean()
            if weights is not None and config.near_weight:
                loss = loss + config.near_weight * render.near_field_penalty(weights, samples.t, near,
                                                                             samples.layout).mean()
            if weights is not None and config.far_weight:
                loss = loss + config.far_weight * render.far_background_penalty(weights, samples.t, far, far_scale,
                                                                                samples.layout).mean()
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            optimizer.step()
            decay.step()
            total_samples += samples.layout.n
            iteration += 1
            bar.update()
            if k % 50 == 0 or k == stage.iterations - 1:
                psnr = float(-10.0 * torch.log10(mse.detach()))
                history.append((iteration, float(loss.detach()), psnr))
                bar.set_postfix(stage=number, psnr=f"{psnr:.2f}", samples=samples.layout.n)
    bar.close()
    for p in field.parameters:
        p.requires_grad_(False)
    return FitResult(field, backdrop, time.perf_counter() - started, total_samples, history)
