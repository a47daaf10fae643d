"""Batched inverse kinematics on anchors: damped least squares over the spine's FK Jacobian, under joint limits.

Minimises Σ_a w_a ‖p_a(q) − target_a‖² per configuration; each iteration solves
(Jᵀ W J + λ² I) Δq = Jᵀ W e for every batch row at once and clips q to the limits. Written here rather than
taken from Newton's IK module because it works on the ``Manipulator`` anchors and the batched Warp FK Jacobian
that every other pipeline uses, with no second model of the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.kinematics.fk import fk, jacobian
from pchands_warp.model.manipulator import Manipulator


@dataclass
class IKResult:
    q: np.ndarray  # [B, dof]
    error: np.ndarray  # [B, 22] final distance per anchor (m)
    iterations: int


def solve_anchors(m: Manipulator, targets: np.ndarray, weights: np.ndarray | None = None, q0: np.ndarray | None = None,
                  iterations: int = 40, damping: float = 0.01, device: str | None = "cpu") -> IKResult:
    """Joint angles ``[B, dof]`` whose anchors reach ``targets [B, 22, 3]`` (end-effector frame) within limits."""
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim != 3 or targets.shape[1:] != (22, 3):
        raise ValueError(f"targets must have shape [B, 22, 3], got {list(targets.shape)}")
    b = len(targets)
    w = np.ones(22) if weights is None else np.asarray(weights, dtype=np.float64)
    w3 = np.repeat(w, 3)
    mid = np.clip(0.5 * (m.lower + m.upper), m.lower, m.upper)
    q = np.broadcast_to(mid if q0 is None else q0, (b, m.dof)).astype(np.float64).copy()
    eye = damping ** 2 * np.eye(m.dof)
    for _ in range(iterations):
        anchors = fk(m, q.astype(np.float32), device=device).anchors.astype(np.float64)
        e = (targets - anchors).reshape(b, 66)
        jac = jacobian(m, q.astype(np.float32), device=device).astype(np.float64).reshape(b, 66, m.dof)
        jtw = np.transpose(jac, (0, 2, 1)) * w3
        dq = np.linalg.solve(jtw @ jac + eye, (jtw @ e[..., None]))[..., 0]
        q = np.clip(q + dq, m.lower, m.upper)
    anchors = fk(m, q.astype(np.float32), device=device).anchors.astype(np.float64)
    return IKResult(q, np.linalg.norm(anchors - targets, axis=-1), iterations)
