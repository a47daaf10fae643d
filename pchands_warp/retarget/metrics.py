"""What a retargeted trajectory is judged by: fingertip error (to its own targets and to the human's fingertips),
penetration depth into the object, contact agreement with the demonstration, and smoothness (jerk)."""

from __future__ import annotations

import numpy as np

from pchands_warp.kinematics.fk import fk
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.geometry import surface_samples
from pchands_warp.retarget.contacts import Contacts, contact_f1, fingertip_contacts
from pchands_warp.retarget.motion import HandMotion
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.retarget.solve import Retargeted, fingertips_world

DEPTH_SPACING = 0.005  # m between the surface samples whose depth is reported


def hull_points_world(r: Retargeted, spacing: float = DEPTH_SPACING, device: str | None = None) -> np.ndarray:
    """Points on the collision shapes ``[T, P, 3]`` (world) along the trajectory."""
    from pchands_warp.core.transforms import quat_to_matrix

    points = PointSet(*surface_samples(r.manipulator, spacing))
    local = fk(r.manipulator, r.q.astype(np.float32), points=points, device=device).points.astype(np.float64)
    return np.einsum("tij,tpj->tpi", quat_to_matrix(r.base_pose[:, 3:]), local) + r.base_pose[:, None, :3]


def penetration_depth(r: Retargeted, obj: ObjectGeometry, spacing: float = DEPTH_SPACING) -> np.ndarray:
    """The deepest point of the collision shapes inside the object per frame ``[T]`` (m)."""
    return obj.depth(obj.to_local(hull_points_world(r, spacing))).max(axis=1)


def joint_jerk(q: np.ndarray, fps: float) -> float:
    """RMS over frames and joints of the third time derivative of ``q [T, dof]`` (rad/s^3, finite differences)."""
    if len(q) < 4:
        return 0.0
    return float(np.sqrt(np.mean((np.diff(q, n=3, axis=0) * fps ** 3) ** 2)))


def evaluate(r: Retargeted, motion: HandMotion, obj: ObjectGeometry | None = None,
             human: Contacts | None = None) -> dict:
    """The metrics of ``r`` for ``motion`` (with the object: penetration and contact F1 against ``human``)."""
    tips = fingertips_world(r.manipulator, r.q, r.base_pose)
    metrics = {
        "fingertip_error_mm": 1e3 * float(r.error.mean()),
        "fingertip_error_max_mm": 1e3 * float(r.error.max()),
        "distance_to_human_fingertips_mm": 1e3 * float(np.linalg.norm(tips - motion.fingertips, axis=-1).mean()),
        "jerk_rad_s3": joint_jerk(r.q, motion.fps),
    }
    if obj is not None and human is not None:
        robot = fingertip_contacts(obj, tips, human.enter)
        depth = penetration_depth(r, obj)
        metrics.update(penetration_max_mm=1e3 * float(depth.max()), contact_f1=contact_f1(robot.active, human.active),
                       fingertip_object_distance_in_contact_mm=1e3 * float(robot.distance[human.active].mean())
                       if human.active.any() else 0.0)
    return metrics
