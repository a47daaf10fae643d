"""An object of a demonstration as the refinement sees it: its convex collision parts and its visual surface, on
a device, queried in the object's frame with points moved there by the demonstrated object pose per frame."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import torch
from pxr import UsdGeom, UsdPhysics

from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import FileFormatError
from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.io.objects import FORMAT, object_stage_path
from pchands_warp.io.stage import open_stage
from pchands_warp.physics.collision import CLEARANCE, DEFAULT_CLEARANCE, PENETRATION, CollisionMesh


def _mesh(prim) -> tuple[np.ndarray, np.ndarray]:
    mesh = UsdGeom.Mesh(prim)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    if not np.all(counts == 3):
        raise FileFormatError(f"{prim.GetPath()}: expected a triangle mesh")
    return (np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64),
            np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3))


def read_object_meshes(name_or_path) -> tuple[str, list[tuple[np.ndarray, np.ndarray]], tuple]:
    """(name, collision parts [(vertices, faces)], visual (vertices, faces)) of an object stage, object frame."""
    path = object_stage_path(name_or_path)
    stage = open_stage(path)
    prim = stage.GetDefaultPrim()
    if not prim or prim.GetAttribute("pchands:format").Get() != FORMAT:
        raise FileFormatError(f"{path}: not an object stage written by pchands_warp (no pchands:format = {FORMAT})")
    parts = [_mesh(p) for p in prim.GetChildren() if p.HasAPI(UsdPhysics.CollisionAPI) and p.IsA(UsdGeom.Mesh)]
    visual = [_mesh(p) for p in prim.GetChildren() if p.GetName() == "visual" and p.IsA(UsdGeom.Mesh)]
    if not parts:
        raise FileFormatError(f"{path}: {prim.GetPath()} has no collision mesh")
    return prim.GetAttribute("pchands:name").Get() or prim.GetName(), parts, (visual[0] if visual else parts[0])


@dataclass
class ObjectGeometry:
    """Collision parts (closed convex meshes) and the visual surface (often open: signed by winding number) of one
    object, each a ``CollisionMesh`` built once; ``poses [T, 7]`` place the object per frame.

    The penalties query only points within ``NEAR`` of the object's bounding box (object frame), since both
    vanish farther out: exact, and most of a hand is far from the object most of the time.
    """

    name: str
    parts: list[CollisionMesh]
    visual: CollisionMesh
    poses: np.ndarray
    device: str
    lower: np.ndarray  # [3] bounding box of the parts and the visual surface, object frame
    upper: np.ndarray

    @classmethod
    def load(cls, name_or_path, poses, device: str | None = None) -> ObjectGeometry:
        device = resolve_device(device)
        name, parts, visual = read_object_meshes(name_or_path)
        with warnings.catch_warnings():  # scanned visual meshes have holes; the winding number signs them
            warnings.filterwarnings("ignore", message=".*not closed.*")
            meshes = [CollisionMesh(v, f, device, name=f"{name} collision part {k}") for k, (v, f) in enumerate(parts)]
            surface = CollisionMesh(*visual, device, name=f"{name} visual mesh")
        vertices = np.concatenate([visual[0], *(v for v, _ in parts)])
        return cls(name, meshes, surface, np.asarray(poses, dtype=np.float64), device, vertices.min(0), vertices.max(0))

    def to_local(self, points):
        """World points ``[T, P, 3]`` (numpy or torch) in the object's frame of each frame."""
        rotation = quat_to_matrix(self.poses[:, 3:])
        if isinstance(points, torch.Tensor):
            r = torch.as_tensor(rotation, dtype=points.dtype, device=points.device)
            p = torch.as_tensor(self.poses[:, :3], dtype=points.dtype, device=points.device)
            return torch.einsum("tji,tpj->tpi", r, points - p[:, None])
        return np.einsum("tji,tpj->tpi", rotation, np.asarray(points) - self.poses[:, None, :3])

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """Object-frame points ``[T, P, 3]`` in the world."""
        return np.einsum("tij,tpj->tpi", quat_to_matrix(self.poses[:, 3:]), local) + self.poses[:, None, :3]

    def near(self, local: torch.Tensor, margin: float) -> tuple[torch.Tensor, torch.Tensor]:
        """(frame index ``[N]``, flat index ``[N]``) of the points of ``local [T, P, 3]`` within ``margin`` of the
        bounding box."""
        with torch.no_grad():
            centre = torch.as_tensor((self.lower + self.upper) / 2, dtype=local.dtype, device=local.device)
            half = torch.as_tensor((self.upper - self.lower) / 2 + margin, dtype=local.dtype, device=local.device)
            inside = ((local.detach() - centre).abs() <= half).all(dim=-1).reshape(-1)
            flat = inside.nonzero()[:, 0]
            return flat // local.shape[1], flat

    def penalties(self, local: torch.Tensor, delta: float = DEFAULT_CLEARANCE) -> tuple[torch.Tensor, torch.Tensor]:
        """Per frame ``[T]`` of object-frame points ``[T, P, 3]`` (RoboEdit supp. §A.2, L_geo's two terms): penetration
        sum_c [-d_c]_+^2 into the collision parts, and clearance sum_u [delta - s_u]_+^2 to the visual surface."""
        frame, flat = self.near(local, delta)
        zero = torch.zeros(local.shape[0], dtype=local.dtype, device=local.device)
        if not len(flat):
            return zero, zero
        points = local.reshape(-1, 3)[flat].contiguous()
        penetration = sum(part.penalty_values(points, PENETRATION)[0] for part in self.parts)
        clearance = self.visual.penalty_values(points, CLEARANCE, threshold=delta)[0]
        return (zero.index_add(0, frame, penetration.to(local.dtype)),
                zero.index_add(0, frame, clearance.to(local.dtype)))

    def depth(self, local: np.ndarray) -> np.ndarray:
        """Penetration depth ``[T, P]`` (m, >= 0) of object-frame points into the deepest collision part."""
        flat = np.asarray(local, dtype=np.float64).reshape(-1, 3)
        d = np.min([part.signed_distance(flat) for part in self.parts], axis=0)
        return np.maximum(-d, 0.0).reshape(local.shape[:-1])

    def nearest_surface(self, local: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance ``[N]`` to the visual surface, 0 inside; nearest surface points ``[N, 3]``) of object-frame
        points ``[N, 3]``."""
        q = self.visual.query(np.asarray(local, dtype=np.float64))
        return np.maximum(q.distance.numpy().astype(np.float64), 0.0), q.closest.numpy().astype(np.float64)
