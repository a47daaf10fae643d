"""Point-space maps between hands (Zero-shot dexterity report §0.2, eqs. 1-3).

For each finger, the robot's fingertip cloud P_r is its fingertip position F_r(θ) over joint configurations drawn
uniformly within the limits (eq. 1); the human's cloud P_h is the same sampling of a human hand model (the
stand-in for the report's two minutes of free-form hand motion, which cover the hand's range of motion). ICP aligns
P_h to P_r with a rigid map (R, t) per finger (eq. 2), and the map sends every human fingertip into the robot's
reachable space (eq. 3). Both clouds live in each hand's end-effector frame, and all hands' clouds come from one
FK launch (``fk_many``).

ICP is ``trimesh.registration.icp`` (nearest neighbours by a k-d tree, closed-form Procrustes steps without
scale or reflection): it is the plain point-to-point ICP of eq. 2 on two small clouds. ``kiss-icp`` is built for
LiDAR odometry over scan sequences (voxel maps, adaptive thresholds, metres of motion) and has no two-cloud call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.io.library import as_manipulator
from pchands_warp.kinematics.fk import fk_many
from pchands_warp.model.manipulator import Manipulator

N_FINGERS = 5
DEFAULT_SAMPLES = 2048
HUMAN = "human_hand_right"


def fingertip_clouds(manipulators, samples: int = DEFAULT_SAMPLES, seed: int = 0,
                     device: str | None = None) -> list[np.ndarray]:
    """Per manipulator its fingertip clouds ``[5, samples, 3]`` (end-effector frame), all from one FK launch."""
    ms = [as_manipulator(m) for m in manipulators]
    for m in ms:
        if not m.has_anchors:
            raise InputError(f"{m.name}: point-space retargeting needs the 22 anchors (its fingertips)")
    results = fk_many([(m, m.sample(samples, seed=seed)) for m in ms], device=device)
    return [np.transpose(r.keypoints[:, :N_FINGERS], (1, 0, 2)).astype(np.float64) for r in results]


def nearest_distance(points: np.ndarray, cloud: np.ndarray) -> np.ndarray:
    """Distance ``[N]`` from each point to its nearest neighbour in ``cloud [M, 3]``."""
    from scipy.spatial import cKDTree

    return cKDTree(cloud).query(points, 1)[0]


def icp(source: np.ndarray, target: np.ndarray, initial: np.ndarray | None = None, iterations: int = 100,
        tolerance: float = 1e-14) -> np.ndarray:
    """The rigid 4x4 transform sending ``source [N, 3]`` onto ``target [M, 3]`` (eq. 2), from ``initial`` (default:
    the translation between the centroids); stops when the mean squared distance improves by < ``tolerance``."""
    import trimesh

    if initial is None:
        initial = np.eye(4)
        initial[:3, 3] = target.mean(axis=0) - source.mean(axis=0)
    matrix, _, _ = trimesh.registration.icp(source, target, initial=initial, threshold=tolerance,
                                            max_iterations=iterations, reflection=False, scale=False)
    return matrix


@dataclass
class FingerMaps:
    """One rigid map per finger (thumb, index, middle, ring, little) from a human's end-effector frame to a
    robot's: ``rotation [5, 3, 3]``, ``translation [5, 3]``; the alignment error (mean distance of the human
    cloud to the robot's, m) with centroids aligned and after ICP, ``[5]`` each."""

    human: str
    robot: str
    rotation: np.ndarray
    translation: np.ndarray
    error_centroid: np.ndarray
    error_icp: np.ndarray

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map end-effector-frame points ``[T, 5, 3]`` (one per finger) or ``[T, 5, K, 3]`` (K per finger)."""
        if points.ndim == 3:
            return np.einsum("fij,tfj->tfi", self.rotation, points) + self.translation
        return np.einsum("fij,tfkj->tfki", self.rotation, points) + self.translation[:, None]

    @classmethod
    def identity(cls, name: str) -> FingerMaps:
        zeros = np.zeros(N_FINGERS)
        return cls(name, name, np.tile(np.eye(3), (N_FINGERS, 1, 1)), np.zeros((N_FINGERS, 3)), zeros, zeros)

    def summary(self) -> dict:
        return {"human": self.human, "robot": self.robot,
                "cloud_error_centroid_mm": (1e3 * self.error_centroid).round(2).tolist(),
                "cloud_error_icp_mm": (1e3 * self.error_icp).round(2).tolist(),
                "rotation_deg": np.degrees(np.arccos(np.clip((np.trace(self.rotation, axis1=1, axis2=2) - 1) / 2,
                                                             -1.0, 1.0))).round(1).tolist(),
                "translation_mm": (1e3 * np.linalg.norm(self.translation, axis=1)).round(1).tolist()}


def finger_maps_many(robots, human: Manipulator | str = HUMAN, samples: int = DEFAULT_SAMPLES, seed: int = 0,
                     device: str | None = None) -> list[FingerMaps]:
    """The per-finger maps from ``human`` to each of ``robots``; every cloud from one FK launch."""
    human = as_manipulator(human)
    robots = [as_manipulator(r) for r in robots]
    clouds = fingertip_clouds([human, *robots], samples, seed, device)
    maps = []
    for robot, target in zip(robots, clouds[1:]):
        rotation, translation = np.zeros((N_FINGERS, 3, 3)), np.zeros((N_FINGERS, 3))
        before, after = np.zeros(N_FINGERS), np.zeros(N_FINGERS)
        for f in range(N_FINGERS):
            source = clouds[0][f]
            before[f] = nearest_distance(source - source.mean(0) + target[f].mean(0), target[f]).mean()
            matrix = icp(source, target[f])
            rotation[f], translation[f] = matrix[:3, :3], matrix[:3, 3]
            after[f] = nearest_distance(source @ rotation[f].T + translation[f], target[f]).mean()
        maps.append(FingerMaps(human.name, robot.name, rotation, translation, before, after))
    return maps


def finger_maps(robot, human: Manipulator | str = HUMAN, samples: int = DEFAULT_SAMPLES, seed: int = 0,
                device: str | None = None) -> FingerMaps:
    """The per-finger maps from ``human`` to ``robot`` (module docstring)."""
    return finger_maps_many([robot], human, samples, seed, device)[0]
