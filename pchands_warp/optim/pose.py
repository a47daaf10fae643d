"""A batch of posed manipulators as torch parameters: base position, base rotation in the continuous 6-D
representation (Zhou et al., "On the continuity of rotation representations", CVPR 2019: two columns of the
matrix, Gram-Schmidt), and joint angles; kernel-backed FK places anchors and link-surface points in the world."""

from __future__ import annotations

import numpy as np
import torch

from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.kinematics.fk import fk
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.manipulator import Manipulator


def rotation_from_6d(r6: torch.Tensor) -> torch.Tensor:
    """Rotation matrices ``[..., 3, 3]`` from ``[..., 6]`` (the first two columns, orthonormalised)."""
    a, b = r6[..., 0:3], r6[..., 3:6]
    x = torch.nn.functional.normalize(a, dim=-1)
    y = torch.nn.functional.normalize(b - (x * b).sum(-1, keepdim=True) * x, dim=-1)
    return torch.stack([x, y, torch.cross(x, y, dim=-1)], dim=-1)


def rotation_to_6d(rotation) -> np.ndarray:
    """The 6-D representation ``[..., 6]`` of rotation matrices ``[..., 3, 3]``."""
    r = np.asarray(rotation, dtype=np.float64)
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def quat_from_rotation(rotation: torch.Tensor) -> torch.Tensor:
    """Unit quaternions ``[..., 4]`` (x, y, z, w) of rotation matrices (Shepperd's method, batched, torch)."""
    m = rotation
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cands = torch.stack([
        torch.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1], 1 + tr],
                    -1),
        torch.stack([1 + m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2], m[..., 0, 1] + m[..., 1, 0],
                     m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1),
        torch.stack([m[..., 0, 1] + m[..., 1, 0], 1 + m[..., 1, 1] - m[..., 0, 0] - m[..., 2, 2],
                     m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1),
        torch.stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                     1 + m[..., 2, 2] - m[..., 0, 0] - m[..., 1, 1], m[..., 1, 0] - m[..., 0, 1]], -1)], -2)
    diag = torch.stack([tr, m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]], -1)
    best = diag.argmax(-1)
    q = torch.gather(cands, -2, best[..., None, None].expand(*best.shape, 1, 4)).squeeze(-2)
    q = torch.nn.functional.normalize(q, dim=-1)
    return torch.where(q[..., 3:4] < 0, -q, q)


class PosedManipulator:
    """``B`` configurations of one manipulator in the world: parameters ``position [B, 3]``, ``rotation
    [B, 6]`` and ``q [B, dof]`` (torch leaves), the root body at ``(position, R(rotation))``."""

    def __init__(self, manipulator: Manipulator, position, rotation, q, device: str | None = None):
        device = resolve_device(device)
        self.manipulator = manipulator
        self.device = device
        rotation = np.asarray(rotation, dtype=np.float64)
        r6 = rotation_to_6d(rotation) if rotation.shape[-2:] == (3, 3) else rotation

        def leaf(x):
            return torch.tensor(np.asarray(x, dtype=np.float32), device=device).requires_grad_(True)

        self.params = {"position": leaf(position), "rotation": leaf(r6), "q": leaf(q)}
        if self.params["q"].shape[-1] != manipulator.dof:
            raise InputError(f"expected [B, {manipulator.dof}], got {list(self.params['q'].shape)}", parameter="q")

    @classmethod
    def from_poses(cls, manipulator: Manipulator, poses, q, device: str | None = None) -> PosedManipulator:
        """From root poses ``[B, 7]`` (position, quaternion x, y, z, w) and ``q [B, dof]``."""
        poses = np.asarray(poses, dtype=np.float64)
        return cls(manipulator, poses[:, :3], quat_to_matrix(poses[:, 3:]), q, device)

    def world(self, params: dict, local: torch.Tensor) -> torch.Tensor:
        """Root-frame points ``[B, P, 3]`` in the world."""
        rotation = rotation_from_6d(params["rotation"])
        return local.to(rotation.dtype) @ rotation.transpose(-1, -2) + params["position"][:, None]

    def anchors(self, params: dict) -> torch.Tensor:
        """World anchors ``[B, 22, 3]``."""
        return self.world(params, fk(self.manipulator, params["q"]).anchors)

    def points(self, params: dict, points: PointSet) -> torch.Tensor:
        """World positions ``[B, P, 3]`` of points attached to the manipulator's frames."""
        return self.world(params, fk(self.manipulator, params["q"], points=points).points)

    def poses(self, params: dict | None = None) -> np.ndarray:
        """Root poses ``[B, 7]`` (position, quaternion x, y, z, w) as numpy."""
        params = params or self.params
        with torch.no_grad():
            q = quat_from_rotation(rotation_from_6d(params["rotation"]))
            return torch.cat([params["position"], q], dim=-1).cpu().double().numpy()
