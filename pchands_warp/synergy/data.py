"""The PCHands anchor data set (Puang et al. 2025, anchor schema): 22 anchors per configuration, every manipulator in
one FK call.

Configurations are farthest-point sampled (in limit-normalised joint space) from uniform candidates, as the
original data generation does; anchors are expressed in each manipulator's (aligned) end-effector frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_rotate
from pchands_warp.kinematics.fk import fk_many
from pchands_warp.model.manipulator import Manipulator


@dataclass
class Frame:
    """A rigid transform applied to end-effector-frame anchors: p' = R p + t (R as a quaternion x, y, z, w)."""

    quat: np.ndarray
    trans: np.ndarray

    @classmethod
    def identity(cls) -> Frame:
        return cls(np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))

    def apply(self, points: np.ndarray) -> np.ndarray:
        return quat_rotate(np.broadcast_to(self.quat, points.shape[:-1] + (4,)), points) + self.trans

    def inverse_apply(self, points: np.ndarray) -> np.ndarray:
        conj = self.quat * np.array([-1.0, -1.0, -1.0, 1.0])
        return quat_rotate(np.broadcast_to(conj, points.shape[:-1] + (4,)), points - self.trans)


def sample_configurations(manipulators: list[Manipulator], n: int, seed: int, oversample: int = 2) -> list[np.ndarray]:
    """``n`` farthest-point samples from ``oversample * n`` uniform candidates, per manipulator."""
    return [m.sample(n, seed=seed + k, method="fps", oversample=oversample) for k, m in enumerate(manipulators)]


def raw_anchors(manipulators: list[Manipulator], configurations: list[np.ndarray], device=None) -> np.ndarray:
    """End-effector-frame anchors ``[M, n, 22, 3]`` (float64) of every manipulator, all in one FK launch."""
    for m in manipulators:
        if not m.has_anchors:
            raise InputError(f"{m.name}: the synergy model needs the 22 anchors (links A_00 … A_21)")
    results = fk_many(list(zip(manipulators, configurations)), device=device)
    return np.stack([np.asarray(r.anchors, dtype=np.float64) for r in results])
