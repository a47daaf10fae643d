"""Grasp energies, each ``[B]`` per candidate (torch, differentiable w.r.t. the points they are given).

- ``contact_distance``: attraction of the contact anchors to the object surface, sum_i w_i rho(d_i) with
  rho(d) = sqrt(d^2 + eps^2) - eps (|d| smoothed below eps = 1 mm; DexGraspNet's E_dis = sum_i |d_i|).
- ``force_closure``: DexGraspNet's E_fc on the contact normals, squared so that it is smooth where it vanishes:
  ||G c||^2 with G = [I ... I; [x_1]x ... [x_n]x] and c the stacked inward normals, here with per-contact force
  weights w_i (the thumb opposes the other fingers together) and the lever arms x_i - o in units of the object's
  size L: ||sum_i w_i n_i||^2 + ||sum_i w_i ((x_i - o) / L) x n_i||^2.
- ``sliding_normals``: the normals the closure term sees. A mesh's face normals are piecewise constant, so the
  force part of E_fc would have no gradient w.r.t. the contact points; n(x) = normalise(R n_c + t(x)), with t the
  point's drift along the face since the query, keeps the face normal's value and turns it as on a convex surface
  of radius R (the object's half width) when the point slides, so contacts move round the object to oppose.
- ``penetration``: sum_p [-d_p]_+^2 over the link-surface points (RoboEdit supp. §A.2), or the sigmoid contact loss of
  Pokhariya, thesis, eq. 3.8, -sum_p (1 + exp(-k d_p))^-1, which pushes every point outwards (a soft penetration term).
- the table (``optim.below_plane``), self-collision (``physics.self_collision``) and joint limits
  (``optim.joint_limits``) come from the composition module as they are.
"""

from __future__ import annotations

import torch

from pchands_warp.core.errors import InputError
from pchands_warp.physics.collision import DEFAULT_STEEPNESS

CONTACT_EPS = 1e-3  # m: below this the contact attraction is quadratic
PENETRATION_MODES = ("hinge", "sigmoid")


def contact_distance(d: torch.Tensor, weights) -> torch.Tensor:
    """sum_i w_i (sqrt(d_i^2 + eps^2) - eps) over signed distances ``d [B, C]`` of the contact anchors (weights
    ``[C]``, numpy or a tensor on ``d``'s device: the latter copies nothing, as a CUDA graph needs)."""
    w = torch.as_tensor(weights, dtype=d.dtype, device=d.device)
    return ((torch.sqrt(d * d + CONTACT_EPS ** 2) - CONTACT_EPS) * w).sum(dim=-1)


def force_closure(points: torch.Tensor, normals: torch.Tensor, weights, origin, length: float) -> torch.Tensor:
    """||sum_i w_i n_i||^2 + ||sum_i w_i ((x_i - o) / L) x n_i||^2 for contacts ``points [B, C, 3]`` with inward
    unit normals ``normals [B, C, 3]``, force weights ``[C]``, origin ``o [3]`` and length ``L`` (m)."""
    w = torch.as_tensor(weights, dtype=points.dtype, device=points.device)[None, :, None]
    o = torch.as_tensor(origin, dtype=points.dtype, device=points.device)
    force = (w * normals).sum(dim=1)
    torque = (w * torch.cross((points - o) / length, normals, dim=-1)).sum(dim=1)
    return (force * force).sum(dim=-1) + (torque * torque).sum(dim=-1)


def sliding_normals(points: torch.Tensor, closest: torch.Tensor, normals: torch.Tensor, radius: float) -> torch.Tensor:
    """normalise(R n + t), t = (x - c) - ((x - c) . n) n, for points ``[N, 3]`` with (detached) closest points and
    outward unit normals ``[N, 3]`` and a curvature radius ``R`` (m): equal to ``n`` where it was queried, with
    gradient (I - n n^T) / R w.r.t. the point."""
    offset = points - closest
    drift = offset - (offset * normals).sum(dim=-1, keepdim=True) * normals
    return torch.nn.functional.normalize(radius * normals + drift, dim=-1)


def penetration(d: torch.Tensor, mode: str = "hinge", steepness: float = DEFAULT_STEEPNESS) -> torch.Tensor:
    """Penetration of points with signed distances ``d [B, P]``: sum_p [-d_p]_+^2 ("hinge") or the sigmoid
    contact loss -sum_p (1 + exp(-k d_p))^-1 (Pokhariya, thesis, eq. 3.8, "sigmoid")."""
    if mode == "hinge":
        return (torch.relu(-d) ** 2).sum(dim=-1)
    if mode == "sigmoid":
        return -torch.sigmoid(steepness * d).sum(dim=-1)
    raise InputError(f"penetration mode: expected one of {PENETRATION_MODES}, got '{mode}'")
