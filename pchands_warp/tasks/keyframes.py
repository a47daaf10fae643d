"""Scripted task trajectories: piecewise-linear keyframes (what a task returns: ``tasks.result``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.trajectory import Trajectory, validate


@dataclass
class Keyframes:
    """Piecewise-linear keyframes: times [K], joint targets [K, dof], base poses [K, 7]."""

    times: list
    q: list
    poses: list

    def add(self, dt: float, q, pose) -> None:
        self.times.append(self.times[-1] + dt if self.times else 0.0)
        self.q.append(np.asarray(q, float))
        self.poses.append(np.asarray(pose, float))

    def trajectory(self, m: Manipulator) -> Trajectory:
        return validate(m, self.times, np.stack(self.q), np.stack(self.poses), where="scripted trajectory")


def shifted(pose: np.ndarray, offset) -> np.ndarray:
    out = pose.copy()
    out[:3] += offset
    return out



