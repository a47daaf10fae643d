"""Synthetic captures: a posed, coloured hand (optionally holding an object) ray-cast by ``render.raycast`` from a
rig of calibrated cameras on a hemisphere, in front of a cluttered backdrop, written as a rig folder
(``capture.rig``) with the true surface for the metrics.

A *hand source* is any function ``q -> list of trimesh.Trimesh`` with vertex colours (world frame, metres):
``manipulator_source`` poses a manipulator's collision meshes by FK, one colour per link; a skinned hand
template is another such function.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import trimesh

from pchands_warp.capture.background import sphere_exit
from pchands_warp.capture.options import SynthOptions
from pchands_warp.capture.rig import CAMERAS_FILE, RigView, rig_json, write_image
from pchands_warp.core.errors import InputError
from pchands_warp.core.limits import check_images
from pchands_warp.core.transforms import quat_rotate
from pchands_warp.io.files import check_output_dir, save_all
from pchands_warp.render.raycast import Camera, MeshScene

HandSource = Callable[[np.ndarray], list]

# one colour per link, cycled: distinct hues of moderate brightness (linear RGB)
LINK_PALETTE = np.array([[0.85, 0.55, 0.42], [0.30, 0.55, 0.80], [0.90, 0.75, 0.25], [0.40, 0.70, 0.40],
                         [0.75, 0.35, 0.55], [0.55, 0.45, 0.80], [0.35, 0.75, 0.75], [0.85, 0.45, 0.25]])
OBJECT_COLOR = (0.80, 0.80, 0.78)
LIGHT = (0.3, -0.4, 0.87)  # soft key light from above, fixed in the world: shading is view-independent
AMBIENT = 0.45
ELEVATIONS = (np.radians(-25.0), np.radians(75.0))  # the camera band (a hemisphere tilted to see the palm)
FOV = np.radians(40.0)
CAPTURE_MARGIN = 1.25  # capture-volume half-size / the scene's bounding radius
BACKDROP_RADIUS = 1.5  # backdrop sphere radius / camera distance: a room just behind the cameras (README: Capture)


def relaxed_pose(manipulator) -> np.ndarray:
    """A mid-flexion pose: 30 % of the way from the clipped zero pose to each joint's upper limit."""
    zero = manipulator.clipped_zero
    return zero + 0.3 * (manipulator.upper - zero)


def template_source(template) -> HandSource:
    """``q [dof] -> [mesh]``: a registration template's skinned surface (``registration.Template.surface``) posed
    at ``q``, each vertex coloured by its first bone's link (``LINK_PALETTE``): a capture whose true surface is
    the template's own, so that registering the reconstruction can be scored against it."""
    palette = LINK_PALETTE[template.bone_body[: template.n_surface, 0] % len(LINK_PALETTE)]

    def source(q) -> list:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (template.manipulator.dof,):
            raise InputError(f"expected [{template.manipulator.dof}] joint values of '{template.name}', got shape "
                             f"{list(q.shape)}", parameter="q")
        vertices, faces = template.surface(q)
        return [trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), faces, vertex_colors=_rgba(palette),
                                process=False)]

    return source


def manipulator_source(manipulator, object_name: str | None = None) -> HandSource:
    """``q [dof] -> meshes``: every collision shape posed by FK, coloured by its link (``LINK_PALETTE``),
    plus the visual mesh of a bundled or given object stage, upright, centred between the anchors (grey)."""
    from pchands_warp.io.library import as_manipulator
    from pchands_warp.io.objects import object_visual_mesh
    from pchands_warp.kinematics import fk
    from pchands_warp.model.geometry import shape_mesh

    m = as_manipulator(manipulator)
    if not m.collision_shapes:
        raise InputError(f"manipulator '{m.name}' has no collision shapes to render")
    shapes = [(m.body_index(s.body), *shape_mesh(s)) for s in m.collision_shapes]
    held = object_visual_mesh(object_name) if object_name is not None else None

    def source(q) -> list:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (m.dof,):
            raise InputError(f"expected [{m.dof}] joint values of '{m.name}', got shape {list(q.shape)}",
                             parameter="q")
        pose = fk(m, q[None])
        meshes = []
        for body, vertices, faces in shapes:
            world = pose.body_pos[0, body] + quat_rotate(pose.body_quat[0, body], vertices)
            color = np.broadcast_to(LINK_PALETTE[body % len(LINK_PALETTE)], world.shape)
            meshes.append(trimesh.Trimesh(world, faces, vertex_colors=_rgba(color), process=False))
        if held is not None:
            center = pose.anchors[0].mean(axis=0) if m.has_anchors else pose.body_pos[0].mean(axis=0)
            placed = held.copy().apply_translation(center - held.bounds.mean(axis=0))
            placed.visual.vertex_colors = _rgba(np.broadcast_to(OBJECT_COLOR, placed.vertices.shape))
            meshes.append(placed)
        return meshes

    return source


def _rgba(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([np.round(255 * np.clip(rgb, 0, 1)), np.full((len(rgb), 1), 255)], axis=1).astype(np.uint8)


def hemisphere_directions(n: int, elevations=ELEVATIONS, azimuth_offset: float = 0.0) -> np.ndarray:
    """``n`` unit vectors spread evenly (a Fibonacci spiral, equal areas) over the band of elevations."""
    if n < 1:
        raise InputError(f"views: expected at least 1 camera, got {n}")
    z = np.sin(elevations[0]) + (np.arange(n) + 0.5) / n * (np.sin(elevations[1]) - np.sin(elevations[0]))
    azimuth = azimuth_offset + np.arange(n) * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)


def rig_cameras(n: int, center, distance: float, size: int, fov: float = FOV, azimuth_offset: float = 0.0) \
        -> list[Camera]:
    """``n`` square ``size``-pixel cameras ``distance`` from ``center`` on the hemisphere band, looking at it."""
    return [Camera.look_at(center + distance * d, center, fov, size, size)
            for d in hemisphere_directions(n, azimuth_offset=azimuth_offset)]


class ClutterBackdrop:
    """A cluttered backdrop: a sphere of ``radius`` around ``center`` painted with soft-edged discs of random
    colour over a two-tone checker (band-limited, so images of it can be anti-aliased). Callable as a
    ``render.raycast`` background on rays starting inside the sphere."""

    def __init__(self, center, radius: float, seed: int = 0, discs: int = 80):
        rng = np.random.default_rng(seed)
        self.center, self.radius = np.asarray(center, dtype=np.float64), float(radius)
        axis = rng.normal(size=(discs, 3))
        self.axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
        self.size = np.radians(rng.uniform(4.0, 16.0, discs))
        self.color = rng.uniform(0.05, 0.95, (discs, 3))
        self.edge = np.radians(1.0)

    def points(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Unit vectors from the centre to where each ray meets the sphere."""
        s = sphere_exit(origins, directions, self.center, self.radius)
        return (origins - self.center + s[:, None] * directions) / self.radius

    def color_at(self, p: np.ndarray) -> np.ndarray:
        """Backdrop colour ``[N, 3]`` at unit vectors ``p [N, 3]``."""
        lon, lat = np.arctan2(p[:, 1], p[:, 0]), np.arcsin(np.clip(p[:, 2], -1, 1))
        checker = 0.5 + 0.5 * np.tanh(4.0 * np.sin(12 * lon) * np.sin(12 * lat))
        rgb = (0.25 + 0.35 * checker)[:, None] * np.array([0.9, 0.85, 0.75])
        for axis, size, color in zip(self.axis, self.size, self.color):
            angle = np.arccos(np.clip(p @ axis, -1.0, 1.0))
            cover = np.clip((size - angle) / self.edge + 0.5, 0.0, 1.0)
            rgb = rgb * (1 - cover[:, None]) + cover[:, None] * color
        return rgb

    def __call__(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        return self.color_at(self.points(origins, directions))

    def plate(self, camera: Camera, supersample: int = 1) -> np.ndarray:
        """The clean plate ``[H, W, 3]``: the backdrop alone seen by ``camera``, ``supersample`` x ``supersample``
        rays averaged per pixel as in ``MeshScene.render``."""
        colors = self(*camera.rays(supersample))
        return colors.reshape(camera.height, camera.width, supersample * supersample, 3).mean(axis=2)


def synthesize(source: HandSource, q, out, views: int = SynthOptions.views, held_out: int = SynthOptions.held_out,
               size: int = SynthOptions.size, supersample: int = SynthOptions.supersample,
               seed: int = SynthOptions.seed, overwrite: bool = False, device: str | None = None,
               progress: bool = False) -> Path:
    """Render ``source(q)`` from ``views`` training cameras and ``held_out`` test cameras (between them on the
    same band) into the rig folder ``out``: images and masks (PNG), ``cameras.json`` and ``true_mesh.ply``
    (all meshes, coloured). The capture volume is a cube ``CAPTURE_MARGIN`` times the scene's bounding radius
    around its centre; cameras stand where that radius fills 85 % of the field of view."""
    from tqdm import tqdm

    if held_out < 0 or size < 8 or supersample < 1:
        raise InputError(f"held_out >= 0, size >= 8 and supersample >= 1 expected, got {held_out}, {size}, "
                         f"{supersample}")
    check_images(views + held_out, size, size, "views + held_out")
    out = check_output_dir(out, overwrite=overwrite)
    meshes = source(np.asarray(q, dtype=np.float64))
    everything = trimesh.util.concatenate(meshes)
    center = everything.bounds.mean(axis=0)
    radius = float(np.linalg.norm(everything.vertices - center, axis=1).max())
    distance = radius / np.sin(0.85 * FOV / 2)
    half = CAPTURE_MARGIN * radius
    backdrop = ClutterBackdrop(center, BACKDROP_RADIUS * distance, seed=seed)
    cameras = rig_cameras(views, center, distance, size) + \
        rig_cameras(held_out, center, distance, size, azimuth_offset=np.pi / max(views, 1))
    scene = MeshScene(meshes, device=device)
    rig_views, writers = [], {}
    for k, camera in enumerate(tqdm(cameras, desc="render views", disable=not progress)):
        name = f"cam_{k:02d}"
        rgb, _, mask = scene.render(camera, backdrop, light=LIGHT, ambient=AMBIENT, supersample=supersample)
        plate = backdrop.plate(camera, supersample)
        rig_views.append(RigView(name, camera, f"images/{name}.png", "train" if k < views else "test",
                                 f"masks/{name}.png", f"clean_plates/{name}.png"))
        writers[out / "images" / f"{name}.png"] = lambda tmp, rgb=rgb: write_image(tmp, rgb)
        writers[out / "clean_plates" / f"{name}.png"] = lambda tmp, plate=plate: write_image(tmp, plate)
        writers[out / "masks" / f"{name}.png"] = lambda tmp, mask=mask: write_image(tmp, mask.astype(np.float64))
    text = rig_json(rig_views, center - half, center + half, center, backdrop.radius, "true_mesh.ply")
    writers[out / CAMERAS_FILE] = lambda tmp: Path(tmp).write_text(text)
    writers[out / "true_mesh.ply"] = lambda tmp: everything.export(tmp, file_type="ply")
    save_all(writers)
    return out
