"""From a rig folder to a coloured hand mesh (Shen et al. 2026, PCHands capture): fit the density field on the training
views, extract the surface by marching cubes at an iso-density inside the final (tight) box, keep its largest
component, colour the vertices by proximity volume rendering, and score held-out views and the true surface."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pchands_warp import render
from pchands_warp.capture import metrics
from pchands_warp.capture.fit import FitResult, Renderer, fit_field, pixel_colors
from pchands_warp.capture.options import FitConfig
from pchands_warp.capture.rays import view_rays
from pchands_warp.capture.rig import Rig, RigView, load_rig, write_image
from pchands_warp.core.errors import InputError
from pchands_warp.model.sampling import farthest_point_indices

ISO_OPTICAL_DEPTH = 1.0  # the surface: sigma x final voxel size = 1 (an opacity of 63 % per voxel)
HIDDEN_MARGIN = 2.0  # final voxels behind every training view's rendered surface: the subject's unseen inside
RENDER_CHUNK = 16384  # rays per chunk when rendering whole views


@dataclass
class ViewRender:
    view: RigView
    image: np.ndarray  # [H, W, 3] rendered
    truth: np.ndarray  # [H, W, 3] captured
    opacity: np.ndarray  # [H, W] of the field


@dataclass
class Reconstruction:
    """What ``reconstruct`` returns: the surface (``trimesh.Trimesh`` with vertex colours), the fit, the
    held-out renders and the metrics (``metrics`` keys: psnr, ssim, chamfer_mm, seconds, …)."""

    mesh: object
    fit: FitResult
    renders: list[ViewRender]
    metrics: dict
    iso: float


def select_views(views: list[RigView], count: int | None) -> list[RigView]:
    """``count`` of ``views`` spread over the rig (farthest-point sampling of the camera centres, from the
    first); all of them when ``count`` is None."""
    if count is None or count >= len(views):
        return list(views)
    if count < 1:
        raise InputError(f"expected at least 1 training view, got {count}", parameter="views")
    centers = np.array([v.camera.center for v in views])
    return [views[i] for i in sorted(farthest_point_indices(centers, count))]


def _view_chunks(renderer: Renderer, camera, background=None):
    """The renderer's outputs ``(rgb, opacity, samples, weights)`` for ``camera``'s rays in front of
    ``background [H W, 3]`` (black where None), a chunk at a time (no grad)."""
    import torch

    origins, directions = view_rays([camera], renderer.device)
    with torch.no_grad():
        for lo in range(0, origins.shape[0], RENDER_CHUNK):
            chunk = slice(lo, lo + RENDER_CHUNK)
            yield renderer(origins[chunk], directions[chunk], None if background is None else background[chunk])


def view_background(fit: FitResult, rig: Rig, view: RigView):
    """``[H W, 3]`` (torch): what ``view``'s rays show behind the field, its clean plate where the fit used
    plates, else the learned backdrop."""
    import torch

    if fit.backdrop is None:
        plate = rig.clean_plate(view)
        if plate is None:
            raise InputError(f"{rig.folder}: camera '{view.name}' has no clean_plate, and the fit used clean plates")
        return pixel_colors([plate], fit.field.density.device)
    origins, directions = view_rays([view.camera], fit.field.density.device)
    with torch.no_grad():
        return fit.backdrop.color(fit.backdrop.coordinates(origins, directions))


def render_view(renderer: Renderer, camera, background=None) -> tuple[np.ndarray, np.ndarray]:
    """``(rgb [H, W, 3], opacity [H, W])`` of the fitted field seen by ``camera`` in front of ``background
    [H W, 3]`` (``view_background``; black where None)."""
    import torch

    colors, opacities = [], []
    for color, opacity, _, _ in _view_chunks(renderer, camera, background):
        colors.append(color.clamp(0.0, 1.0))
        opacities.append(opacity)
    shape = (camera.height, camera.width)
    return (torch.cat(colors).cpu().numpy().reshape(*shape, 3).astype(np.float64),
            torch.cat(opacities).cpu().numpy().reshape(shape).astype(np.float64))


def view_depth(renderer: Renderer, camera) -> np.ndarray:
    """``[H, W]``: where each of ``camera``'s rays ends in the field, the mean distance of its weight
    (sum_i w_i t_i / sum_i w_i), inf where the ray stays more clear than opaque."""
    import torch

    depths = []
    for _, opacity, samples, weights in _view_chunks(renderer, camera):
        clear = torch.full_like(opacity, float("inf"))
        if weights is None:  # every ray of the chunk passes through empty space only
            depths.append(clear)
            continue
        depth = render.composite(weights, samples.t[:, None], samples.layout)[:, 0] / opacity.clamp(min=1e-6)
        depths.append(torch.where(opacity > 0.5, depth, clear))
    return torch.cat(depths).cpu().numpy().reshape(camera.height, camera.width)


def hidden_nodes(renderer: Renderer, cameras, margin: float) -> np.ndarray:
    """Nodes of the field ``[nx, ny, nz]`` (bool) that every training camera framing them sees only behind its
    rendered surface, by more than ``margin`` metres: the inside of the subject, which no view observed (its density
    is whatever the fit left, and its cavities would be iso-surfaces inside the hand)."""
    field = renderer.field
    points = field.node_points().cpu().numpy().astype(np.float64)
    framed = np.zeros(len(points), dtype=np.int32)
    behind = np.zeros(len(points), dtype=np.int32)
    for camera in cameras:
        depth = view_depth(renderer, camera)
        pixel, z = camera.project(points)
        ij = np.round(pixel).astype(np.int64)
        inside = (z > 0) & np.all((ij >= 0) & (ij < [camera.width, camera.height]), axis=1)
        distance = np.linalg.norm(points - camera.center, axis=1)
        surface = np.full(len(points), np.inf)
        surface[inside] = depth[ij[inside, 1], ij[inside, 0]]
        framed += inside
        behind += inside & (distance > surface + margin)
    return ((framed > 0) & (behind == framed)).reshape(field.shape)


def fill_hidden(density, hidden, iso: float):
    """``density`` (node densities, torch or numpy) raised to twice ``iso`` at the ``hidden`` nodes
    (``hidden_nodes``), so the unseen inside is solid and only the observed surface crosses the iso-level."""
    import torch

    density = torch.as_tensor(density)
    hidden = torch.as_tensor(hidden, device=density.device)
    return torch.where(hidden, density.clamp(min=2.0 * iso), density)


def extract_surface(fit: FitResult, iso: float, largest_component: bool = True, density=None):
    """The iso-surface of the fitted density (``iso`` in 1/m; ``density``: the node densities to use instead) as
    a coloured ``trimesh.Trimesh``."""
    field = fit.field
    density = field.node_density() if density is None else density
    return render.extract_mesh(density, iso, field.lower, field.upper, colors=field.node_colors(),
                               largest_component=largest_component)


def uses_clean_plates(rig: Rig, train: list[RigView], clean_plates: bool) -> bool:
    """Whether a fit on ``train`` uses the rig's clean plates: asked for, and every view (training and held-out)
    has one; a rig with plates for some views only is refused."""
    if not clean_plates:
        return False
    views = [*train, *rig.split("test")]
    missing = [v.name for v in views if v.clean_plate is None]
    if len(missing) == len(views):
        return False
    if missing:
        raise InputError(f"{rig.folder}: cameras {', '.join(missing)} have no clean_plate while others do (give "
                         f"every camera one, or learn the backdrop)")
    return True


def reconstruct(rig: Rig | str | Path, config: FitConfig | None = None, views: int | None = None,
                iso_optical_depth: float = ISO_OPTICAL_DEPTH, device: str | None = None,
                progress: bool = False, clean_plates: bool = True) -> Reconstruction:
    """Reconstruct the rig's subject from its training views (``views`` of them, spread over the rig, or all)
    and score it on the held-out ("test") views and, where the rig has one, the true surface. The backdrop comes
    from the rig's clean plates where it has them (and ``clean_plates``), else it is learned."""
    from pchands_warp.core.device import resolve_device

    rig = rig if isinstance(rig, Rig) else load_rig(rig)
    config = config or FitConfig()
    device = resolve_device(device)
    train = select_views(rig.split("train"), views)
    if not train:
        raise InputError(f"{rig.folder}: the rig has no training views")
    plates = [rig.clean_plate(v) for v in train] if uses_clean_plates(rig, train, clean_plates) else None
    started = time.perf_counter()
    fit = fit_field([v.camera for v in train], [rig.image(v) for v in train], rig.lower, rig.upper,
                    rig.background_center, rig.background_radius, config, device, progress, plates)
    iso = iso_optical_depth / fit.field.voxel
    renderer = Renderer(fit.field, fit.field.voxel / config.samples_per_voxel, device)
    renderer.update_occupancy(config.occupancy_alpha)
    hidden = hidden_nodes(renderer, [v.camera for v in train], HIDDEN_MARGIN * fit.field.voxel)
    density = fill_hidden(fit.field.node_density(), hidden, iso)
    everything = extract_surface(fit, iso, largest_component=False, density=density)
    mesh = extract_surface(fit, iso, density=density)
    seconds = time.perf_counter() - started
    renders = [ViewRender(v, *_render_pair(renderer, fit, rig, v)) for v in rig.split("test")]
    faces = len(everything.faces)
    scores = {"views": len(train), "held_out": len(renders), "backdrop": "learned" if fit.backdrop else "clean plates",
              "seconds": seconds, "fit_seconds": fit.seconds,
              "samples": fit.samples, "samples_per_second": fit.samples / fit.seconds, "device": device,
              "faces": len(mesh.faces), "floater_faces": (faces - len(mesh.faces)) / faces if faces else 0.0,
              "components": len(everything.split(only_watertight=False)) if faces else 0}
    if renders:
        scores["psnr"] = float(np.mean([metrics.psnr(r.image, r.truth) for r in renders]))
        scores["ssim"] = float(np.mean([metrics.ssim(r.image, r.truth) for r in renders]))
        masks = [rig.mask(r.view) for r in renders]
        if all(m is not None for m in masks):
            scores["psnr_hand"] = float(np.mean([metrics.psnr(r.image, r.truth, m) for r, m in zip(renders, masks)]))
            scores["stray_opacity"] = float(np.mean([r.opacity[~m].mean() for r, m in zip(renders, masks)]))
    truth = rig.true_surface()
    if truth is not None:  # None (JSON null) when no surface was extracted
        scores["chamfer_mm"] = 1e3 * metrics.chamfer_distance(mesh, truth) if len(mesh.faces) else None
    return Reconstruction(mesh, fit, renders, scores, iso)


def _render_pair(renderer: Renderer, fit: FitResult, rig: Rig, view: RigView):
    image, opacity = render_view(renderer, view.camera, view_background(fit, rig, view))
    return image, rig.image(view), opacity


def registration_input(result: Reconstruction):
    """The mesh that registration fits the hand template to (Shen et al. 2026, "then registration"): the
    reconstruction's largest component in the rig's world frame, metres, faces outwards, vertex colours."""
    return result.mesh


def write_reconstruction(result: Reconstruction, out: Path, overwrite: bool = False,
                         inputs: tuple = ()) -> list[Path]:
    """``mesh.ply``, ``field.npz``, ``renders/<view>.png``, ``views.png`` (truth | render | error) and
    ``metrics.json`` in ``out``, written together."""
    from pchands_warp.capture.report import save_view_grid
    from pchands_warp.io.files import check_output_dir, save_all, write_npz

    out = check_output_dir(out, inputs=inputs, overwrite=overwrite)
    field, backdrop = result.fit.field, result.fit.backdrop
    arrays = {"density": field.node_density().cpu().numpy(), "colors": field.node_colors().cpu().numpy(),
              "lower": field.lower, "upper": field.upper, "iso": result.iso}
    if backdrop is not None:  # the learned texture (longitude x latitude, RGB)
        arrays["backdrop"] = backdrop.texture.detach().sigmoid()[0].permute(1, 2, 0).cpu().numpy()
    writers = {
        out / "mesh.ply": lambda tmp: result.mesh.export(tmp, file_type="ply"),
        out / "field.npz": lambda tmp: write_npz(tmp, arrays),
        out / "metrics.json": lambda tmp: Path(tmp).write_text(json.dumps(result.metrics, indent=1) + "\n"),
    }
    for r in result.renders:
        writers[out / "renders" / f"{r.view.name}.png"] = lambda tmp, r=r: write_image(tmp, r.image)
    if result.renders:
        writers[out / "views.png"] = lambda tmp: save_view_grid(result.renders, result.metrics, tmp)
    return save_all(writers)
