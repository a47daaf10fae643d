"""The object a grasp is optimised on: its convex collision parts (what the simulation collides with) as
collision meshes on a device, and the signed distance of their union.

The union's signed distance is the minimum over the parts (exact outside the object; inside, the depth below
the nearest part's surface). Each query returns the closest point ``c`` and the SDF gradient ``n`` (the outward
normal at ``c``) from the collision kernels; the torch value ``d = n · (x - c)`` with ``c`` and ``n`` held fixed
equals the signed distance and has its gradient ``n`` (the closest point is stationary to first order), so every
term built on it is differentiable w.r.t. the query points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
import trimesh
import warp as wp

from pchands_warp.core.autodiff import torch_stream
from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import InputError
from pchands_warp.io.objects import ObjectInfo, collision_parts, object_info
from pchands_warp.physics.collision import FAR, CollisionMesh


@dataclass
class Surface:
    """Per query point: signed distance ``d [N]`` (differentiable), outward normal ``n [N, 3]`` and closest
    point ``c [N, 3]`` (both detached), ``hit [N]`` (bool: a surface point lies within the query radius)."""

    d: torch.Tensor
    n: torch.Tensor
    c: torch.Tensor
    hit: torch.Tensor


class GraspObject:
    """An object stage (bundled name or path) standing with its bottom centre at the world origin, as the tasks
    place it, and the table top at ``table_height``."""

    def __init__(self, obj, device: str | None = None, table_height: float = 0.0):
        device = resolve_device(device)
        self.info: ObjectInfo = object_info(obj)
        self.source = obj
        self.device, self.table_height = device, float(table_height)
        self.parts = collision_parts(obj)
        self.meshes = [CollisionMesh(v, f, device, name=f"{self.info.path} part {k}")
                       for k, (v, f) in enumerate(self.parts)]
        vertices = np.concatenate([v for v, _ in self.parts])
        self.vertices = vertices
        self.hull = trimesh.convex.convex_hull(vertices)
        self.centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))

    @property
    def name(self) -> str:
        return self.info.name

    def support(self, direction: np.ndarray) -> np.ndarray:
        """``max_v (v - centre) · u`` for unit directions ``[..., 3]``: how far the object reaches along each."""
        return np.max((self.vertices - self.centre) @ np.asarray(direction, dtype=np.float64).T, axis=0)

    def narrowest_width(self) -> tuple[float, np.ndarray]:
        """The smallest width of the object's convex hull and its direction (the minimum over the hull's face
        normals, where the minimum width of a convex polytope is attained)."""
        normals = self.hull.face_normals
        projected = self.vertices @ normals.T
        widths = projected.max(axis=0) - projected.min(axis=0)
        k = int(np.argmin(widths))
        return float(widths[k]), normals[k]

    def surface(self, points: torch.Tensor, max_distance: float = FAR) -> Surface:
        """Signed distance to the union of the parts of world points ``[N, 3]`` (torch), with the normals and
        closest points of the nearest part. Points with no part's surface within ``max_distance`` get
        ``d = max_distance`` and no gradient (cheap queries for terms that vanish beyond a margin; a point deeper
        than that inside the object is not seen either)."""
        if not max_distance > 0:
            raise InputError(f"must be positive, got {max_distance}", parameter="max_distance")
        flat = wp.from_torch(points.detach().reshape(-1, 3).contiguous().float(), dtype=wp.vec3)
        best_d = best_n = best_c = None
        for mesh in self.meshes:
            with torch_stream(self.device):
                q = mesh.query(flat, max_distance=max_distance)
            d, n, c = wp.to_torch(q.distance), wp.to_torch(q.gradient), wp.to_torch(q.closest)
            if best_d is None:
                best_d, best_n, best_c = d, n, c
                continue
            closer = d < best_d
            best_d = torch.where(closer, d, best_d)
            best_n = torch.where(closer[:, None], n, best_n)
            best_c = torch.where(closer[:, None], c, best_c)
        hit = best_d < max_distance
        x = points.reshape(-1, 3)
        d = torch.where(hit, (best_n.to(x.dtype) * (x - best_c.to(x.dtype))).sum(-1),
                        torch.full_like(x[:, 0], max_distance))
        return Surface(d, best_n.to(x.dtype), best_c.to(x.dtype), hit)

    def signed_distance(self, points: torch.Tensor, max_distance: float = FAR) -> torch.Tensor:
        """Signed distance ``[...]`` of points ``[..., 3]`` to the object (negative inside)."""
        return self.surface(points, max_distance).d.reshape(points.shape[:-1])
