"""The wipe task: fingertips pressed on the table slide back and forth (the open hand held, or given finger targets
over every stroke); reports the fraction of wiping frames with every intended fingertip (all but the thumb) touching
the table and the mean normal force per fingertip (Pham et al. (cleaning tasks) §4.3–4.4)."""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_from_axis_angle, quat_multiply, quat_rotate
from pchands_warp.grasp.scripted import GraspFrame, base_pose_for, open_configuration, palm_frame
from pchands_warp.io.library import as_manipulator
from pchands_warp.io.stage import valid_identifier
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.options import TaskOptions
from pchands_warp.sim.record import CONTACT_THRESHOLD
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.scene import Scene
from pchands_warp.sim.stage import open_scene
from pchands_warp.tasks.keyframes import Keyframes, shifted
from pchands_warp.tasks.result import TaskResult, WipeMetrics

DEFAULT_HAND = "shadow_hand_right"
WIPE_PRESS, WIPE_STROKE, WIPE_STROKES = 0.01, 0.08, 2  # m into the table, m out and back, cycles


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


def _wipe_pose(m: Manipulator, press: float, stroke: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The open configuration, the base pose pressing its lowest fingertip ``press`` into the table at the start of
    a stroke, and the pose 5 cm above it."""
    q = open_configuration(m)
    a = fk(m, q[None].astype(np.float32), device="cpu").anchors[0].astype(np.float64)
    palm = palm_frame(m)
    frame = GraspFrame(palm.knuckles, palm.normal, palm.finger, q, q)
    tilt = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array(np.deg2rad(15.0)))
    flat = base_pose_for(frame, [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0])
    rot = quat_multiply(tilt, flat[3:])
    tips_world = quat_rotate(np.broadcast_to(rot, (4, 4)), a[list(FINGERTIPS[1:])])
    pose = np.concatenate([[-stroke / 2, 0.0, -tips_world[:, 2].min() - press], rot])
    return q, pose, shifted(pose, [0.0, 0.0, 0.05])


def _wipe_keyframes(pose: np.ndarray, above: np.ndarray, stroke: float, strokes: int, times, q) -> Keyframes:
    """Approach, then ``strokes`` cycles out ``stroke`` along +x and back, the fingers following ``q [K, dof]`` at
    ``times [K]`` (0 to the cycle's duration) in every cycle; the base moves linearly out and back."""
    times, q = np.asarray(times, float), np.asarray(q, float)
    half = times[-1] / 2
    if not np.isclose(times, half).any():  # the turning point is a keyframe, so the base path stays a triangle
        at = int(np.searchsorted(times, half))
        mid = q[at - 1] + (half - times[at - 1]) / (times[at] - times[at - 1]) * (q[at] - q[at - 1])
        times, q = np.insert(times, at, half), np.insert(q, at, mid, axis=0)
    k = Keyframes([], [], [])
    k.add(0.0, q[0], above)
    k.add(0.3, q[0], above)
    k.add(0.7, q[0], pose)
    for _ in range(strokes):
        for dt, t, qt in zip(np.diff(times), times[1:], q[1:]):
            k.add(dt, qt, shifted(pose, [stroke * (1.0 - abs(1.0 - t / half)), 0.0, 0.0]))
    return k


def wipe_plan(manipulator, press: float = WIPE_PRESS, stroke: float = WIPE_STROKE, strokes: int = WIPE_STROKES,
              fingers=None) -> tuple[Scene, Keyframes]:
    """Palm down, fingers straight along +x and tilted 15° so the tips lead, pressed ``press`` into the table.

    ``fingers`` = (times [K], q [K, dof]) replaces the held open hand by finger targets over one stroke cycle (out
    and back, times from 0 to the cycle's duration), repeated every cycle; the base is placed for the open hand
    either way, so the targets move the fingertips relative to the table. Without it a cycle takes 2 s.
    """
    m = as_manipulator(manipulator)
    if m.n_fingers < 4:
        raise InputError(f"wipe needs a hand with at least four fingers; {m.name} has {m.n_fingers}")
    q, pose, above = _wipe_pose(m, press, stroke)
    times, qs = fingers if fingers is not None else ([0.0, 1.0, 2.0], np.stack([q, q, q]))
    k = _wipe_keyframes(pose, above, stroke, strokes, times, qs)
    return Scene(m, base_pos=tuple(above[:3]), base_quat=tuple(above[3:]), objects=[], q0=k.q[0]), k


def wipe(manipulator=None, obj=None, worlds: int = TaskOptions.worlds, seed: int = TaskOptions.seed,
         solver: str = TaskOptions.solver, device=None,
         progress: bool = False, out=None, overwrite: bool = False, fingers=None) -> TaskResult:
    """Slide the fingertips along the table; contact fraction and mean normal force per fingertip, and per world
    the contact fraction, the mean normal force and the RMS finger-joint tracking error while wiping.

    ``fingers`` = (times [K], q [K, dof]) or (times [K], q [worlds, K, dof]): finger targets over one stroke cycle
    (see ``wipe_plan``), one set for every world or one per world.
    """
    if obj is not None:
        raise InputError("wipe takes no object: the fingertips wipe the table", parameter="obj")
    m = as_manipulator(manipulator or DEFAULT_HAND)
    per_world = fingers is not None and np.ndim(fingers[1]) == 3
    if per_world and len(fingers[1]) != worlds:
        raise InputError(f"wipe: {len(fingers[1])} finger trajectories for {worlds} worlds")
    scene, k = wipe_plan(m, fingers=(fingers[0], fingers[1][0]) if per_world else fingers)
    stage = open_scene(scene)
    plans = [_wipe_keyframes(k.poses[2], k.poses[0], WIPE_STROKE, WIPE_STROKES, fingers[0], q) for q in fingers[1]] \
        if per_world else [k]
    trajectories = [p.trajectory(stage.manipulator) for p in plans]
    record = simulate(stage, trajectories, solver=solver, worlds=worlds, seed=seed, device=device,
                      progress=progress, jitter=Jitter(0.0, 0.0))
    if out:
        record.write(out, overwrite=overwrite)
    arrays = record.arrays()
    labels = list(arrays["link_labels"])
    tips = _fingertip_links(stage.manipulator, stage.manipulator_path + "/")
    names = [t.rsplit("/", 1)[1] for t in tips]
    wiping = arrays["time"] >= k.times[2]
    normal = arrays["contact_force"][wiping][:, :, [labels.index(t) for t in tips], 2]  # [F, W, tips]
    fraction = (normal > CONTACT_THRESHOLD).all(axis=-1).mean(axis=0)  # [W]
    targets = np.stack([[t.at(time)[0] for t in trajectories] for time in arrays["time"][wiping]])  # [F, W or 1, dof]
    tracking = np.sqrt(((arrays["joint_q"][wiping] - targets) ** 2).mean(axis=(0, 2)))  # [W]
    metrics = WipeMetrics(fingertips=tuple(names), contact_fraction=float(fraction.mean()),
                          mean_normal_force_n=tuple(float(normal[..., i].mean()) for i in range(len(names))),
                          contact_fraction_per_world=tuple(fraction.tolist()),
                          mean_normal_force_per_world_n=tuple(normal.mean(axis=(0, 2)).tolist()),
                          tracking_rms_rad_per_world=tuple(tracking.tolist()))
    return TaskResult.judged("wipe", worlds, fraction >= 0.9, manipulator=m.name, metrics=metrics)
