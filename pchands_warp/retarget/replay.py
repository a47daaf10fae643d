"""Closing the loop: a retargeted trajectory executed in Newton with the demonstration's object.

The scene is the demonstration's: a table (top at z = 0), the object at its first demonstrated pose, the
manipulator on its 6-DoF base at the first base pose. The base follows the trajectory's base poses and the finger
joints its q through the scene's PD drives (``sim.simulate``, MuJoCo, one world, no jitter).

A position-driven finger pushes only as hard as its target lies inside what it touches, and a kinematic
trajectory that touches the surface holds nothing; so where the demonstration's fingertip k is in contact, the
replay's target for it is moved ``squeeze`` (1.5 cm, times the contact weight w_{t,k}) further towards the
object's centre and the finger joints re-solved from the trajectory's q (``kinematics.solve_points``): a grip
margin, ours (the seed's controller is learned instead).

Success (the issue's rule): the object's origin stays within 2 cm of its demonstrated path at every recorded
frame, or, for a lift (the demonstrated object rises >= 5 cm), it ends at least 80 % as high as demonstrated.
"""

from __future__ import annotations

import numpy as np

from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.kinematics.ik import solve_points
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.retarget.contacts import Contacts
from pchands_warp.retarget.motion import HandMotion
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.retarget.solve import Retargeted, fingertips_world
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.scene import PlacedObject, Scene
from pchands_warp.sim.trajectory import validate

SQUEEZE = 0.015  # m
PATH_TOLERANCE = 0.02  # m
LIFT_RISE = 0.05  # m: a demonstration whose object rises this much is a lift
LIFT_FRACTION = 0.8


def grip_joints(r: Retargeted, obj: ObjectGeometry, contacts: Contacts, squeeze: float = SQUEEZE) -> np.ndarray:
    """Joint targets ``[T, dof]`` with the contacting fingertips pressed ``squeeze`` into the object (module
    docstring)."""
    m = r.manipulator
    tips = fingertips_world(m, r.q, r.base_pose)
    centre = obj.to_world(np.broadcast_to((obj.lower + obj.upper) / 2, (len(tips), 1, 3)))
    inward = centre - tips
    inward /= np.maximum(np.linalg.norm(inward, axis=-1, keepdims=True), 1e-9)
    pressed = tips + squeeze * contacts.weight[..., None] * inward
    rotation = quat_to_matrix(r.base_pose[:, 3:])
    local = np.einsum("tji,tpj->tpi", rotation, pressed - r.base_pose[:, None, :3])
    points = PointSet(m.anchor_frame[list(FINGERTIPS)], m.anchor_offset[list(FINGERTIPS)])
    return solve_points(m, points, local, q0=r.q, iterations=20, damping=0.003, device="cpu").q


def replay(r: Retargeted, motion: HandMotion, obj: ObjectGeometry, contacts: Contacts, squeeze: float = SQUEEZE,
           solver: str = "mujoco", device: str | None = None, progress: bool = False):
    """Simulate ``r`` with the demonstration's object; returns (metrics dict, ``SimRecord``)."""
    if motion.object is None:
        raise ValueError(f"{motion.source}: replay needs the demonstration's object ('object', 'object_pose')")
    m = r.manipulator
    q = grip_joints(r, obj, contacts, squeeze) if squeeze > 0 else r.q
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
               "rise_mm": 1e3 * rise, "lifted": bool(lifted), "squeeze_mm": 1e3 * squeeze, "solver": record.solver,
               "simulated_s": float(arrays["time"][-1]), "loop_seconds": record.loop_seconds}
    return metrics, record
