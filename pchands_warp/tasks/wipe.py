"""The wipe task: fingertips pressed on the table slide back and forth; reports the fraction of wiping frames with
every intended fingertip (all but the thumb) touching the table and the mean normal force per fingertip
(seed 001 §4.3–4.4)."""

from __future__ import annotations

import numpy as np

from pchands_warp.core.transforms import quat_from_axis_angle, quat_multiply, quat_rotate
from pchands_warp.grasp.scripted import GraspFrame, base_pose_for, open_configuration, palm_frame
from pchands_warp.io.library import as_manipulator
from pchands_warp.io.stage import valid_identifier
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.record import CONTACT_THRESHOLD
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.scene import Scene
from pchands_warp.sim.stage import open_scene
from pchands_warp.tasks.keyframes import Keyframes, shifted, summary

DEFAULT_HAND = "shadow_hand_right"


def _fingertip_links(m: Manipulator, prefix: str) -> list[str]:
    """Prim path of the simulated (moving) link carrying each fingertip anchor but the thumb's, without repeats."""
    frame_body = {int(f): i for i, f in enumerate(m.body_frame)}
    links = []
    for a in FINGERTIPS[1:]:
        f = m.rigid_point(int(m.anchor_frame[a]), np.zeros(3))[0]
        path = prefix + valid_identifier(m.body_names[frame_body[f]])
        if path not in links:
            links.append(path)
    return links


def wipe_plan(manipulator: str, press: float = 0.01, stroke: float = 0.08, strokes: int = 2) -> tuple[Scene, Keyframes]:
    """Palm down, fingers straight along +x and tilted 15° so the tips lead, pressed ``press`` into the table."""
    m = as_manipulator(manipulator)
    if m.n_fingers < 4:
        raise ValueError(f"wipe needs a hand with at least four fingers; {m.name} has {m.n_fingers}")
    q = open_configuration(m)
    a = fk(m, q[None].astype(np.float32), device="cpu").anchors[0].astype(np.float64)
    palm = palm_frame(m)
    frame = GraspFrame(palm.knuckles, palm.normal, palm.finger, q, q)
    tilt = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array(np.deg2rad(15.0)))
    flat = base_pose_for(frame, [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0])
    rot = quat_multiply(tilt, flat[3:])
    tips_world = quat_rotate(np.broadcast_to(rot, (4, 4)), a[list(FINGERTIPS[1:])])
    lowest = tips_world[:, 2].min()
    pose = np.concatenate([[-stroke / 2, 0.0, -lowest - press], rot])
    above = shifted(pose, [0.0, 0.0, 0.05])
    k = Keyframes([], [], [])
    k.add(0.0, q, above)
    k.add(0.3, q, above)
    k.add(0.7, q, pose)
    for _ in range(strokes):
        k.add(1.0, q, shifted(pose, [stroke, 0.0, 0.0]))
        k.add(1.0, q, pose)
    scene = Scene(m, base_pos=tuple(above[:3]),
                  base_quat=tuple(above[3:]), objects=[], q0=q)
    return scene, k


def wipe(manipulator=None, obj=None, worlds: int = 1, seed: int = 0, solver: str = "mujoco", device=None,
         progress: bool = False, out=None, overwrite: bool = False) -> dict:
    """Slide the fingertips along the table; contact fraction and mean normal force per fingertip."""
    if obj is not None:
        raise ValueError("wipe takes no --object: the fingertips wipe the table")
    manipulator = manipulator or DEFAULT_HAND
    scene, k = wipe_plan(manipulator)
    stage = open_scene(scene)
    record = simulate(stage, k.trajectory(stage.manipulator), solver=solver, worlds=worlds, seed=seed, device=device,
                      progress=progress, jitter=Jitter(0.0, 0.0))
    if out:
        record.write(out, overwrite=overwrite)
    arrays = record.arrays()
    labels = list(arrays["link_labels"])
    tips = _fingertip_links(stage.manipulator, stage.manipulator_path + "/")
    idx = [labels.index(t) for t in tips]
    wiping = arrays["time"] >= k.times[2]
    force = arrays["contact_force"][wiping][:, :, idx]  # [F, W, tips, 3]
    normal = force[..., 2]
    touching = normal > CONTACT_THRESHOLD
    all_touching = touching.all(axis=-1)  # [F, W]
    fraction = all_touching.mean(axis=0)
    return summary("wipe", worlds, fraction >= 0.9, manipulator=manipulator, fingertips=[t.rsplit("/",
                                                                                                  1)[1] for t in tips],
                    contact_fraction=float(fraction.mean()),
                    mean_normal_force_n={t.rsplit("/", 1)[1]: float(normal[..., i].mean()) for i, t in enumerate(tips)})


