"""Pinhole cameras and shaded ray casting of triangle meshes with Warp's BVH (``wp.mesh_query_ray``; kernel
``cast_mesh_rays`` in ``kernels/transmittance.py``).

Cameras use OpenCV's axes: x right, y down, z forward; ``world_to_camera [4, 4]`` maps world points into the
camera frame and ``K [3, 3]`` projects them, pixel (0, 0) being the centre of the top-left pixel. Rays go
through pixel centres, directions unit length, so depths are distances along the ray (metres).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_shape
from pchands_warp.core.device import launch_ranges, resolve_device, run_ranges
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import transmittance as kernels

DEFAULT_AMBIENT = 0.35
GREY = (0.7, 0.7, 0.7)
MAX_DEPTH = 1.0e6  # m: rays look this far


@dataclass(frozen=True, eq=False)
class Camera:
    """A calibrated pinhole camera: intrinsics ``K [3, 3]``, extrinsics ``world_to_camera [4, 4]`` (OpenCV
    axes), image ``width`` x ``height`` pixels."""

    K: np.ndarray
    world_to_camera: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        K = np.asarray(self.K, dtype=np.float64)
        pose = np.asarray(self.world_to_camera, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InputError(f"K: expected a [3, 3] intrinsic matrix with positive focal lengths, got {K.tolist()}")
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise InputError(f"world_to_camera: expected a finite [4, 4] matrix, got shape {list(pose.shape)}")
        rotation = pose[:3, :3]
        if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-5) or np.linalg.det(rotation) < 0:
            raise InputError("world_to_camera: its upper-left [3, 3] block is not a rotation")
        if int(self.width) < 1 or int(self.height) < 1:
            raise InputError(f"width, height: expected positive pixel counts, got {self.width} x {self.height}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "world_to_camera", pose)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @classmethod
    def look_at(cls, eye, target, fov: float, width: int, height: int, up=(0.0, 0.0, 1.0)) -> Camera:
        """A camera at ``eye`` looking at ``target`` with horizontal field of view ``fov`` (radians), image up
        as close to world ``up`` as the view allows, principal point at the image centre."""
        eye, target = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
        forward = target - eye
        if np.linalg.norm(forward) == 0:
            raise InputError("look_at: eye and target coincide")
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, np.asarray(up, dtype=np.float64))
        if np.linalg.norm(right) < 1e-9:  # looking along up: any right will do
            right = np.cross(forward, [1.0, 0.0, 0.0] if abs(forward[0]) < 0.9 else [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        down = np.cross(forward, right)
        rotation = np.stack([right, down, forward])  # rows: camera axes in world coordinates
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rotation, -rotation @ eye
        if not 0 < fov < np.pi:
            raise InputError(f"expected a field of view in (0, pi) radians, got {fov}", parameter="fov")
        focal = 0.5 * width / np.tan(0.5 * fov)
        K = np.array([[focal, 0.0, 0.5 * (width - 1)], [0.0, focal, 0.5 * (height - 1)], [0.0, 0.0, 1.0]])
        return cls(K, pose, width, height)

    @property
    def center(self) -> np.ndarray:
        """The camera's position in world coordinates ``[3]``."""
        return -self.world_to_camera[:3, :3].T @ self.world_to_camera[:3, 3]

    def rays(self, supersample: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """World ray origins and unit directions ``[H * W * s^2, 3]`` through the pixels in row-major order, ``s
        x s`` evenly spaced sub-pixel rays per pixel (consecutive) with ``supersample=s``."""
        if supersample < 1:
            raise InputError(f"expected a positive integer, got {supersample}", parameter="supersample")
        sub = (np.arange(supersample) + 0.5) / supersample - 0.5
        y, x, sy, sx = np.meshgrid(np.arange(self.height), np.arange(self.width), sub, sub, indexing="ij")
        pixels = np.stack([(x + sx).ravel(), (y + sy).ravel(), np.ones(x.size)], axis=1)
        local = pixels @ np.linalg.inv(self.K).T
        directions = local @ self.world_to_camera[:3, :3]  # rotation^T applied to each row
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        return np.broadcast_to(self.center, directions.shape).copy(), directions

    def project(self, points) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates ``[N, 2]`` (x, y) and camera-frame depth z ``[N]`` of world ``points [N, 3]``."""
        check_shape("points", points, ("N", 3))
        local = np.asarray(points, dtype=np.float64) @ self.world_to_camera[:3, :3].T + self.world_to_camera[:3, 3]
        image = local @ self.K.T
        return image[:, :2] / image[:, 2:3], local[:, 2]


def _as_mesh(mesh, k: int) -> tuple[np.ndarray | None, np.ndarray | None, wp.Mesh | None]:
    if isinstance(mesh, wp.Mesh):
        return None, None, mesh
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    else:
        try:
            vertices, faces = (np.asarray(a) for a in mesh)
        except (TypeError, ValueError):
            raise InputError(f"meshes[{k}]: expected a trimesh.Trimesh, a (vertices, faces) pair or a wp.Mesh") \
                from None
    check_shape(f"meshes[{k}] vertices", vertices, ("V", 3))
    check_shape(f"meshes[{k}] faces", faces, ("F", 3))
    if not np.all(np.isfinite(vertices)):
        raise InputError(f"meshes[{k}] vertices: contain NaN or infinite values")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise InputError(f"meshes[{k}] faces: indices must lie in [0, {len(vertices)})")
    return vertices, faces, None


def _vertex_colors(mesh, color, n_vertices: int, k: int) -> np.ndarray:
    """Per-vertex RGB in [0, 1] ``[V, 3]`` from a colour [3], colours [V, 3], or the trimesh's own colours."""
    if color is None:
        visual = getattr(mesh, "visual", None)
        if visual is not None and getattr(visual, "kind", None) == "vertex":
            return np.asarray(visual.vertex_colors, dtype=np.float64)[:, :3] / 255.0
        color = GREY
    color = np.asarray(color, dtype=np.float64)
    if color.shape == (3,):
        return np.broadcast_to(color, (n_vertices, 3))
    if color.shape != (n_vertices, 3):
        raise InputError(f"colors[{k}]: expected an RGB colour [3] or per-vertex colours [{n_vertices}, 3], "
                         f"got shape {list(color.shape)}")
    return color


class MeshScene:
    """Triangle meshes on a device, built once and cast against from any number of cameras.

    ``meshes``: ``trimesh.Trimesh``, ``(vertices [V, 3], faces [F, 3])`` pairs or ``wp.Mesh`` objects (on the
    scene's device). ``colors``: one entry per mesh, an RGB colour ``[3]`` or per-vertex colours ``[V, 3]`` in
    [0, 1], or None (a trimesh's vertex colours where it has them, else grey); None for all: every mesh's own.
    """

    def __init__(self, meshes: Sequence, colors: Sequence | None = None, device: str | None = None):
        self.device = resolve_device(device)
        colors = [None] * len(meshes) if colors is None else list(colors)
        if len(colors) != len(meshes):
            raise InputError(f"expected one entry per mesh ({len(meshes)}), got {len(colors)}",
                             parameter="colors")
        self._meshes, rows, starts = [], [], [0]
        for k, (mesh, color) in enumerate(zip(meshes, colors)):
            vertices, faces, built = _as_mesh(mesh, k)
            if built is None:
                if not len(faces):
                    continue
                built = wp.Mesh(points=wp.array(vertices.astype(np.float32), dtype=wp.vec3, device=self.device),
                                indices=wp.array(faces.astype(np.int32).ravel(), dtype=wp.int32, device=self.device))
            elif str(built.device) != self.device:
                raise InputError(f"meshes[{k}]: the wp.Mesh is on {built.device}, the scene on {self.device}")
            n_vertices = built.points.shape[0]
            rows.append(_vertex_colors(mesh, color, n_vertices, k))
            starts.append(starts[-1] + n_vertices)
            self._meshes.append(built)  # keeps the BVHs alive
        self.mesh_ids = wp.array(np.array([m.id for m in self._meshes], dtype=np.uint64), dtype=wp.uint64,
                                 device=self.device)
        self.vertex_start = wp.array(np.array(starts[:-1], dtype=np.int32), dtype=wp.int32, device=self.device)
        table = np.concatenate(rows) if rows else np.zeros((1, 3))
        self.vertex_colors = wp.array(table.astype(np.float32), dtype=wp.vec3, device=self.device)

    def cast(self, origins, directions, background=None, light=None, ambient: float = DEFAULT_AMBIENT):
        """Shade rays ``origins, directions [R, 3]`` (directions unit length): ``(rgb [R, 3], depth [R],
        mesh [R], face [R])``; misses have the ``background`` colour ``[3]`` or ``[R, 3]`` (default black),
        depth inf and mesh = face = -1. ``light``: a world direction towards the light, None for a headlight."""
        origins = np.asarray(origins, dtype=np.float32)
        directions = np.asarray(directions, dtype=np.float32)
        check_shape("origins", origins, ("R", 3))
        n = check_shape("directions", directions, (origins.shape[0], 3))[0]
        if not (np.all(np.isfinite(origins)) and np.all(np.isfinite(directions))):
            raise InputError("origins, directions: contain NaN or infinite values")
        if n and not np.allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-4):
            raise InputError("expected unit vectors", parameter="directions")
        if not 0.0 <= ambient <= 1.0:
            raise InputError(f"expected a fraction in [0, 1], got {ambient}", parameter="ambient")
        back = np.asarray(np.zeros(3) if background is None else background, dtype=np.float32)
        back = np.broadcast_to(back, (n, 3)) if back.shape == (3,) else back
        check_shape("background", back, (n, 3))
        to_light = np.array([0.0, 0.0, 1.0]) if light is None else np.asarray(light, dtype=np.float64)
        if to_light.shape != (3,) or not np.linalg.norm(to_light) > 0:
            raise InputError(f"expected a non-zero direction [3], got {to_light.tolist()}", parameter="light")
        to_light = to_light / np.linalg.norm(to_light)
        arrays = [wp.array(a, dtype=wp.vec3, device=self.device) for a in (origins, directions,
                                                                          np.ascontiguousarray(back, np.float32))]
        rgb = wp.empty(n, dtype=wp.vec3, device=self.device)
        depth = wp.empty(n, dtype=wp.float32, device=self.device)
        mesh = wp.empty(n, dtype=wp.int32, device=self.device)
        face = wp.empty(n, dtype=wp.int32, device=self.device)

        def launch(lo: int, hi: int) -> None:
            wp.launch(kernels.cast_mesh_rays, dim=hi - lo,
                      inputs=[self.mesh_ids, self.vertex_start, self.vertex_colors, *(a[lo:hi] for a in arrays),
                              MAX_DEPTH, wp.vec3(*to_light), int(light is None), float(ambient)],
                      outputs=[rgb[lo:hi], depth[lo:hi], mesh[lo:hi], face[lo:hi]], device=self.device)

        run_ranges(launch_ranges(self.device, n), launch)
        return rgb.numpy().astype(np.float64), depth.numpy().astype(np.float64), mesh.numpy(), face.numpy()

    def render(self, camera: Camera, background=None, light=None, ambient: float = DEFAULT_AMBIENT,
               supersample: int = 1):
        """``(rgb [H, W, 3], depth [H, W], mask [H, W])`` of the scene seen by ``camera``.

        ``background``: an image ``[H, W, 3]``, a colour ``[3]``, or a function ``(origins [R, 3], directions
        [R, 3]) -> [R, 3]`` evaluated on every (sub-pixel) ray. ``supersample=s`` averages ``s x s`` rays per
        pixel (anti-aliased edges); the mask is then coverage >= 1/2 and the depth the mean over hit rays
        (inf where none hit). Depth is the distance along the pixel's ray.
        """
        origins, directions = camera.rays(supersample)
        per_pixel = supersample * supersample
        if callable(background):
            back = np.asarray(background(origins, directions), dtype=np.float64)
        elif background is not None and np.shape(background) != (3,):
            check_shape("background", background, (camera.height, camera.width, 3))
            back = np.repeat(np.asarray(background, dtype=np.float64).reshape(-1, 3), per_pixel, axis=0)
        else:
            back = background
        rgb, depth, mesh, _ = self.cast(origins, directions, back, light, ambient)
        shape = (camera.height, camera.width, per_pixel)
        hit = (mesh >= 0).reshape(shape)
        coverage = hit.mean(axis=-1)
        with np.errstate(invalid="ignore"):
            mean_depth = np.where(hit, depth.reshape(shape), 0.0).sum(-1) / hit.sum(-1)
        depth_image = np.where(coverage > 0, mean_depth, np.inf)
        return rgb.reshape(shape + (3,)).mean(axis=2), depth_image, coverage >= 0.5


def render_meshes(meshes: Sequence, colors: Sequence | None, camera: Camera, *,
                  background: np.ndarray | Callable | None = None, light=None, ambient: float = DEFAULT_AMBIENT,
                  supersample: int = 1, device: str | None = None):
    """``(rgb [H, W, 3], depth [H, W], mask [H, W])`` of ``meshes`` (see ``MeshScene``) seen by ``camera``:
    Lambert shading c (ambient + (1 - ambient) max(0, n . l)) with a headlight (``light=None``) or a world
    light direction, per-mesh or per-vertex colours, the ``background`` where no mesh is hit. Build a
    ``MeshScene`` once to render many cameras."""
    return MeshScene(meshes, colors, device).render(camera, background, light, ambient, supersample)
