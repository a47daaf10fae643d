"""Energy terms shared by the fitting problems, each ``[B]`` per candidate (torch)."""

from __future__ import annotations

import numpy as np
import torch

from pchands_warp.model.manipulator import Manipulator
from pchands_warp.physics.collision import CollisionMesh


def joint_limits(m: Manipulator, q: torch.Tensor) -> torch.Tensor:
    """sum_d ([q_d - upper_d]_+^2 + [lower_d - q_d]_+^2): a hinge that is zero inside the limits."""
    lower = torch.tensor(np.array(m.lower), dtype=q.dtype, device=q.device)
    upper = torch.tensor(np.array(m.upper), dtype=q.dtype, device=q.device)
    return limit_hinge(q, lower, upper)


def limit_hinge(q: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
    """``joint_limits`` with the limits given as tensors on ``q``'s device (no host copy: graph-capturable)."""
    return (torch.relu(q - upper) ** 2 + torch.relu(lower - q) ** 2).sum(dim=-1)


def weighted_squared_distance(points: torch.Tensor, targets: torch.Tensor, weights=None) -> torch.Tensor:
    """sum_p w_p ||x_p - t_p||^2 over ``[B, P, 3]`` points."""
    d2 = ((points - targets) ** 2).sum(dim=-1)
    if weights is not None:
        d2 = d2 * torch.as_tensor(np.asarray(weights), dtype=d2.dtype, device=d2.device)
    return d2.sum(dim=-1)


def mesh_penalty(mesh: CollisionMesh, points: torch.Tensor, mode: int, **kwargs) -> torch.Tensor:
    """The per-point penalty of ``physics.collision`` on world points ``[B, P, 3]``, summed per candidate."""
    b, p, _ = points.shape
    values, _ = mesh.penalty_values(points.reshape(b * p, 3), mode, **kwargs)
    return values.reshape(b, p).sum(dim=-1)


def below_plane(points: torch.Tensor, height: float = 0.0) -> torch.Tensor:
    """sum_p [height - z_p]_+^2: points below a horizontal plane (a table top)."""
    return (torch.relu(height - points[..., 2]) ** 2).sum(dim=-1)
