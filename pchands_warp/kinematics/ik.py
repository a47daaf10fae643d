"""Batched inverse kinematics on points: damped least squares over the spine's FK Jacobian, under joint limits.

Minimises Σ_p w_p ‖x_p(q) − target_p‖² + μ ‖q − q_ref‖² per configuration (μ = ``prior_weight``, 0 by
default); each iteration solves (Jᵀ W J + (λ² + μ) I) Δq = Jᵀ W e + μ (q_ref − q) for every batch row at once
(a Tikhonov-regularised Gauss-Newton step) and clips q to the limits. Written here rather than
taken from Newton's IK module because it works on the ``Manipulator`` point sets and the batched Warp FK Jacobian
that every other pipeline uses, with no second model of the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.kinematics.fk import points_and_jacobian
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.anchors import N_ANCHORS
from pchands_warp.model.manipulator import Manipulator


@dataclass
class IKResult:
    q: np.ndarray  # [B, dof]
    error: np.ndarray  # [B, P] final distance per point (m)
    iterations: int


def solve_points(m: Manipulator, points: str | PointSet, targets, weights=None, q0=None, iterations: int = 40,
                 damping: float = 0.01, prior=None, prior_weight: float = 0.0,
                 device: str | None = "cpu") -> IKResult:
    """Joint angles ``[B, dof]`` whose points (a ``PointSet`` or "anchors"/"keypoints") reach ``targets
    [B, P, 3]`` (root frame) within the joint limits; ``q0 [dof]`` or ``[B, dof]`` starts the iteration
    (default: the middle of the limits). ``prior_weight`` > 0 pulls every row towards ``prior`` (``[dof]`` or
    ``[B, dof]``, default the start): among the postures that reach the targets (a redundant finger) or come
    closest (unreachable ones) it picks the one nearest the prior."""
    point_set = points if isinstance(points, PointSet) else PointSet.named(m, points)
    n = len(point_set)
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim != 3 or targets.shape[1:] != (n, 3):
        raise InputError(f"expected shape [B, {n}, 3], got {list(targets.shape)}", parameter="targets")
    b = len(targets)
    w3 = np.repeat(np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64), 3)
    mid = np.clip(0.5 * (m.lower + m.upper), m.lower, m.upper)
    q = np.broadcast_to(mid if q0 is None else q0, (b, m.dof)).astype(np.float64).copy()
    if not (np.isfinite(prior_weight) and prior_weight >= 0.0):
        raise InputError(f"expected a finite weight >= 0, got {prior_weight}", parameter="prior_weight")
    reference = np.broadcast_to(q if prior is None else prior, (b, m.dof)).astype(np.float64).copy()
    eye = (damping ** 2 + prior_weight) * np.eye(m.dof)
    for _ in range(iterations):
        x, jac = points_and_jacobian(m, q.astype(np.float32), point_set, device=device)
        e = (targets - x.astype(np.float64)).reshape(b, 3 * n)
        jac = jac.astype(np.float64).reshape(b, 3 * n, m.dof)
        jtw = np.transpose(jac, (0, 2, 1)) * w3
        rhs = jtw @ e[..., None] + prior_weight * (reference - q)[..., None]
        dq = np.linalg.solve(jtw @ jac + eye, rhs)[..., 0]
        q = np.clip(q + dq, m.lower, m.upper)
    x, _ = points_and_jacobian(m, q.astype(np.float32), point_set, device=device)
    return IKResult(q, np.linalg.norm(x.astype(np.float64) - targets, axis=-1), iterations)


def solve_anchors(m: Manipulator, targets, weights=None, q0=None, iterations: int = 40, damping: float = 0.01,
                  device: str | None = "cpu") -> IKResult:
    """``solve_points`` on the 22 anchors: targets ``[B, 22, 3]`` in the end-effector frame."""
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim != 3 or targets.shape[1:] != (N_ANCHORS, 3):
        raise InputError(f"expected shape [B, {N_ANCHORS}, 3], got {list(targets.shape)}", parameter="targets")
    return solve_points(m, "anchors", targets, weights, q0, iterations, damping, device=device)
