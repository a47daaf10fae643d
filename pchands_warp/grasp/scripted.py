"""Scripted grasps from the spine's FK: a closing configuration and a grasp frame for any manipulator with anchors.

- ``grasps_as_hand``: whether a manipulator grasps like a hand (wraps the object) or like a gripper.
- ``closing_configuration``: per joint, the value (lower, middle or upper limit) that shrinks the grip aperture
  (mean thumb-tip to fingertip distance, Puang et al. 2025) most, found by coordinate descent over the batched FK.
- ``GraspFrame``: in the end-effector frame, the grasp point (mean fingertip at the closing configuration), the
  approach axis (palm centre towards the grasp point) and the spread axis (index tip to little tip; for grippers,
  whose tips repeat, the thumb-to-finger closing direction), orthogonalised against the approach.
- ``base_pose_for``: the root-body pose that puts the grasp point at a world point with the approach and spread
  axes along two given world directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_from_matrix
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGER_BASES, FINGERTIPS, INDEX_TIP, LITTLE_TIP, PALM, THUMB_TIP, aperture
from pchands_warp.model.manipulator import Manipulator


def grasps_as_hand(m: Manipulator) -> bool:
    """More than three fingers: the manipulator wraps an object like a hand (side grasps, pre-shaped fingers, sliding
    contact normals, tight pre-grasps); grippers and three-finger hands close their jaws on it from above."""
    return m.n_fingers > 3


def open_configuration(m: Manipulator) -> np.ndarray:
    return m.clipped_zero


def closing_configuration(m: Manipulator, sweeps: int = 2) -> np.ndarray:
    """The configuration ``[dof]`` of smallest aperture by coordinate descent over {lower, middle, upper} per joint."""
    return _aperture_extreme(m, sweeps, widest=False)


def opening_configuration(m: Manipulator, sweeps: int = 2) -> np.ndarray:
    """The configuration ``[dof]`` of largest aperture by coordinate ascent over {lower, middle, upper} per joint
    (a gripper's jaws wide open, whatever its q = 0 means)."""
    return _aperture_extreme(m, sweeps, widest=True)


def _aperture_extreme(m: Manipulator, sweeps: int, widest: bool) -> np.ndarray:
    if not m.has_anchors:
        raise InputError(f"{m.name}: a scripted grasp needs the 22 anchors (links A_00 … A_21)")
    q = open_configuration(m)
    for _ in range(sweeps):
        for d in range(m.dof):
            candidates = np.repeat(q[None], 3, axis=0)
            candidates[:, d] = [m.lower[d], 0.5 * (m.lower[d] + m.upper[d]), m.upper[d]]
            result = fk(m, candidates.astype(np.float32), device="cpu")
            opening = aperture(result.anchors)
            q = candidates[int(np.argmax(opening) if widest else np.argmin(opening))]
    return q


@dataclass
class GraspFrame:
    point: np.ndarray  # [3] grasp point in the end-effector frame
    approach: np.ndarray  # [3] unit
    spread: np.ndarray  # [3] unit, orthogonal to approach
    q_open: np.ndarray
    q_closed: np.ndarray


def grasp_frame(m: Manipulator) -> GraspFrame:
    """The grasp frame of ``m`` (see the module docstring)."""
    q_open, q_closed = open_configuration(m), closing_configuration(m)
    a = fk(m, np.stack([q_open, q_closed]).astype(np.float32), device="cpu").anchors.astype(np.float64)
    opened, closed = a[0], a[1]
    point = closed[list(FINGERTIPS)].mean(axis=0)
    palm = opened[list(PALM)].mean(axis=0)
    approach = point - palm
    approach /= np.linalg.norm(approach)
    spread = opened[LITTLE_TIP] - opened[INDEX_TIP]
    if np.linalg.norm(spread) < 1e-3:  # grippers repeat their tips: use the closing direction
        spread = opened[INDEX_TIP] - opened[THUMB_TIP]
    spread = spread - spread.dot(approach) * approach
    spread /= np.linalg.norm(spread)
    return GraspFrame(point, approach, spread, q_open, q_closed)


@dataclass
class PalmFrame:
    """A hand's palm in the end-effector frame, at its open configuration (Puang et al. 2025, anchor schema)."""

    knuckles: np.ndarray  # [3] mean of the finger base anchors (index, middle, ring, little)
    normal: np.ndarray  # [3] unit, out of the palm side (the side the fingers close towards)
    finger: np.ndarray  # [3] unit, palm centre towards the open fingertips, orthogonal to the normal
    thumb_side: float  # +1 if the thumb (index side) lies along normal x finger, else -1


def palm_frame(m: Manipulator) -> PalmFrame:
    """Palm normal, finger direction and knuckle point of ``m`` (anchors: palm 20-21, finger bases 4/8/12/16)."""
    frame = grasp_frame(m)
    a = fk(m, frame.q_open[None].astype(np.float32), device="cpu").anchors[0].astype(np.float64)
    palm = a[list(PALM)].mean(axis=0)
    finger = a[list(FINGERTIPS[1:])].mean(axis=0) - palm
    spread = a[LITTLE_TIP] - a[INDEX_TIP]
    normal = np.cross(finger, spread)
    normal *= np.sign(normal.dot(frame.approach)) / np.linalg.norm(normal)
    finger -= finger.dot(normal) * normal
    finger /= np.linalg.norm(finger)
    thumb_side = -float(np.sign(spread.dot(np.cross(normal, finger))))
    return PalmFrame(a[list(FINGER_BASES)].mean(axis=0), normal, finger, thumb_side)


def base_pose_for(frame: GraspFrame, point_world, approach_world, spread_world) -> np.ndarray:
    """Root-body pose ``[7]`` putting ``frame.point`` at ``point_world`` with approach/spread along the world axes."""
    aw = np.asarray(approach_world, float) / np.linalg.norm(approach_world)
    sw = np.asarray(spread_world, float) - np.dot(spread_world, aw) * aw
    sw /= np.linalg.norm(sw)
    local = np.stack([frame.approach, frame.spread, np.cross(frame.approach, frame.spread)], axis=1)
    world = np.stack([aw, sw, np.cross(aw, sw)], axis=1)
    rot = world @ local.T
    pos = np.asarray(point_world, float) - rot @ frame.point
    return np.concatenate([pos, quat_from_matrix(rot)])
