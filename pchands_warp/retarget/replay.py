"""Closing the loop: a retargeted trajectory executed in Newton with the demonstration's object.

The scene is the demonstration's: a table (top at z = 0), the object at its first demonstrated pose, the
manipulator on its 6-DoF base at the first base pose. The base follows the trajectory's base poses and the finger
joints its q through the scene's PD drives (``sim.simulate``, MuJoCo, one world, no jitter).

A position-driven finger pushes only as hard as its target lies inside what it touches, and a kinematic
trajectory that touches the surface holds nothing; so where the demonstration's fingertip k is in contact, the
replay's targets for the joints that move it go ``grip`` (half) of the way further towards the scripted closing
configuration, the one the lift task closes to, once the fingertip has arrived (within 5 mm of its closest
approach in the contact segment; pressing from the 2 cm entry on strikes the object on the way): a grip margin,
ours (RoboEdit's controller is learned instead).

Success (the issue's rule): the object's origin stays within 2 cm of its demonstrated path at every recorded
frame, or, for a lift (the demonstrated object rises >= 5 cm), it ends at least 80 % as high as demonstrated.
"""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.grasp.scripted import closing_configuration
from pchands_warp.kinematics.fk import jacobian
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.retarget.contacts import Contacts, segment_weights
from pchands_warp.retarget.motion import HandMotion
from pchands_warp.retarget.solve import Retargeted
from pchands_warp.sim.options import DEFAULT_SOLVER
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.scene import PlacedObject, Scene
from pchands_warp.sim.trajectory import validate

GRIP = 0.5  # fraction of the way to the closing configuration
ARRIVED = 0.005  # m from a fingertip's closest approach in its contact segment
PATH_TOLERANCE = 0.02  # m
LIFT_RISE = 0.05  # m: a demonstration whose object rises this much is a lift
LIFT_FRACTION = 0.8


def finger_joints(m) -> np.ndarray:
    """``[5, dof]`` bool: which joints move each fingertip (non-zero columns of its Jacobian at the open pose and
    the middle of the limits)."""
    q = np.stack([m.clipped_zero, np.clip(0.5 * (m.lower + m.upper), m.lower, m.upper)]).astype(np.float32)
    jac = jacobian(m, q, PointSet(m.anchor_frame[list(FINGERTIPS)], m.anchor_offset[list(FINGERTIPS)]), device="cpu")
    return np.abs(jac).max(axis=(0, 2)) > 1e-6


def arrived(contacts: Contacts, margin: float = ARRIVED) -> np.ndarray:
    """``[T, 5]`` weights of the frames in which a contacting fingertip is within ``margin`` of its closest approach
    in that contact segment (the finger has arrived; entering at τ = 2 cm it is still on its way), ramped as the
    contact weights are."""
    active = contacts.active.copy()
    for k in range(active.shape[1]):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], active[:, k].astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2]):
            segment = contacts.distance[start:stop, k]
            active[start:stop, k] = segment <= segment.min() + margin
    return segment_weights(active)


def grip_joints(r: Retargeted, contacts: Contacts, grip: float = GRIP) -> np.ndarray:
    """Joint targets ``[T, dof]`` with the joints of each arrived contacting finger moved ``grip`` times its
    weight of the way towards the scripted closing configuration (``grasp.scripted.closing_configuration``); a
    joint shared by several fingers takes the largest weight."""
    m = r.manipulator
    owner = finger_joints(m)  # [5, dof]
    weight = (arrived(contacts)[:, :, None] * owner[None]).max(axis=1)  # [T, dof]
    return r.q + grip * weight * (closing_configuration(m)[None] - r.q)


def replay(r: Retargeted, motion: HandMotion, contacts: Contacts, grip: float = GRIP,
           solver: str = DEFAULT_SOLVER, device: str | None = None, progress: bool = False):
    """Simulate ``r`` with the demonstration's object; returns (metrics dict, ``SimRecord``)."""
    if motion.object is None:
        raise InputError(f"{motion.source}: replay needs the demonstration's object ('object', 'object_pose')")
    m = r.manipulator
    q = grip_joints(r, contacts, grip) if grip > 0 else r.q
    start = motion.object_pose[0]
    scene = Scene(m, base_pos=tuple(r.base_pose[0, :3]), base_quat=tuple(r.base_pose[0, 3:]),
                  objects=[PlacedObject(motion.object, tuple(start[:3]), tuple(start[3:]))], q0=q[0])
    trajectory = validate(m, motion.time, q, r.base_pose, where="retargeted trajectory")
    record = simulate(scene, trajectory, solver=solver, worlds=1, jitter=Jitter(0.0, 0.0), device=device,
                      progress=progress)
    arrays = record.arrays()
    simulated = arrays["object_pose"][:, 0, 0, :3]
    demonstrated = np.stack([np.interp(arrays["time"], motion.time, motion.object_pose[:, i]) for i in range(3)], 1)
    error = np.linalg.norm(simulated - demonstrated, axis=1)
    demo_rise = float(motion.object_pose[:, 2].max() - start[2])
    rise = float(simulated[-1, 2] - simulated[0, 2])
    lift = demo_rise >= LIFT_RISE
    lifted = lift and rise >= LIFT_FRACTION * demo_rise
    metrics = {"success": bool(error.max() <= PATH_TOLERANCE or lifted), "path_error_max_mm": 1e3 * float(error.max()),
               "path_error_final_mm": 1e3 * float(error[-1]), "demonstrated_rise_mm": 1e3 * demo_rise,
               "rise_mm": 1e3 * rise, "lifted": bool(lifted), "grip": grip, "solver": record.solver,
               "simulated_s": float(arrays["time"][-1]), "loop_seconds": record.loop_seconds}
    return metrics, record
