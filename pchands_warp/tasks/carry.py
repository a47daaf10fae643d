"""Manipulation tasks on Newton, each a scripted trajectory on a composed scene and a metric over many worlds.

- lift: grasp the object (top-down for grippers, from the side for hands), lift it 10 cm, hold 2 s; a world
  succeeds if the object's centre of mass is still at least 8 cm above its start at the end.
- relocate: grasp, lift and carry the object to a target 15 cm away and 10 cm up; a world succeeds if the
  object's centre of mass ends within 8 cm of the target (seed 003 §E).
- wipe: fingertips pressed on the table slide back and forth; reports the fraction of wiping frames with every
  intended fingertip (all but the thumb) touching the table and the mean normal force per fingertip
  (seed 001 §4.3–4.4).

Every task returns a JSON-ready dict with at least ``success_rate`` and ``worlds``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pchands_warp.grasp.scripted import TIPS, GraspFrame, base_pose_for, grasp_frame, open_configuration, palm_frame
from pchands_warp.kinematics.fk import fk
from pchands_warp.io.library import load_manipulator
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.io.objects import object_info
from pchands_warp.sim.scene import PlacedObject, Scene
from pchands_warp.sim.stage import open_scene
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.record import CONTACT_THRESHOLD
from pchands_warp.io.files import valid_identifier
from pchands_warp.sim.trajectory import Trajectory, validate
from pchands_warp.core.transforms import quat_from_axis_angle, quat_multiply, quat_rotate

TASKS = ("lift", "relocate", "wipe")
DEFAULTS = {"lift": ("robotiq_2f85", "tomato_soup_can"), "relocate": ("allegro_hand_right", "mustard_bottle"),
            "wipe": ("shadow_hand_right", None)}
LIFT_HEIGHT, LIFT_SUCCESS, RELOCATE_RADIUS = 0.10, 0.08, 0.08
RELOCATE_OFFSET = np.array([0.15, 0.0, LIFT_HEIGHT])
SIDE_GAP, SIDE_ALONG_FINGERS, SIDE_HEIGHT = 0.008, -0.03, 0.45  # side grasp: palm gap, axis offset, height fraction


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


def _grasp_plan(m: Manipulator, info, style: str) -> tuple[GraspFrame, np.ndarray, np.ndarray]:
    """Grasp pose and approach direction (world) for an object standing at the origin.

    top (grippers): approach straight down, open fingertips 3 cm (at most half the height) below the top.
    side (hands): palm facing the object along +x at 45 % of its height, fingers horizontal with the thumb on top
    (clear of the table), the object's surface 8 mm in front of the knuckles and its axis 3 cm back from them towards the wrist,
    so closing wraps the fingers round it.
    """
    frame = grasp_frame(m)
    if style == "top":
        open_tips = fk(m, frame.q_open[None].astype(np.float32), device="cpu").anchors[0][list(TIPS)].mean(axis=0)
        closing_travel = float(np.dot(frame.point - open_tips, frame.approach))
        point = np.array([0.0, 0.0, info.height - min(0.03, 0.5 * info.height) - closing_travel])
        approach = np.array([0.0, 0.0, -1.0])
        return frame, base_pose_for(frame, point, approach, [0.0, 1.0, 0.0]), approach
    palm = palm_frame(m)
    centre = palm.knuckles + palm.normal * (info.radius + SIDE_GAP) + SIDE_ALONG_FINGERS * palm.finger
    local = GraspFrame(centre, palm.normal, palm.finger, frame.q_open, frame.q_closed)
    approach = np.array([1.0, 0.0, 0.0])
    fingers_world = [0.0, palm.thumb_side, 0.0]  # approach x fingers = +z on the thumb side
    return frame, base_pose_for(local, [0.0, 0.0, SIDE_HEIGHT * info.height], approach, fingers_world), approach


def _shifted(pose: np.ndarray, offset) -> np.ndarray:
    out = pose.copy()
    out[:3] += offset
    return out


def _grasp_keyframes(m: Manipulator, frame: GraspFrame, grasp: np.ndarray, approach: np.ndarray) -> Keyframes:
    k = Keyframes([], [], [])
    pre = _shifted(grasp, -0.08 * approach)
    k.add(0.0, frame.q_open, pre)
    k.add(0.3, frame.q_open, pre)
    k.add(1.0, frame.q_open, grasp)
    k.add(0.8, frame.q_closed, grasp)
    return k


def _style(m: Manipulator) -> str:
    return "top" if m.n_fingers <= 3 else "side"


def grasp_scene(manipulator: str, obj: str, style: str | None = None,
                closing: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Scene, Keyframes, object]:
    """The scene and grasp keyframes (approach, close) for ``manipulator`` taking ``obj`` standing at the origin.

    ``closing`` = (open, closed) configurations replaces the scripted closing motion (e.g. a synergy sweep).
    """
    m = load_manipulator(manipulator)
    info = object_info(obj)
    frame, grasp, approach = _grasp_plan(m, info, style or _style(m))
    if closing is not None:
        frame = replace(frame, q_open=np.asarray(closing[0], float), q_closed=np.asarray(closing[1], float))
    k = _grasp_keyframes(m, frame, grasp, approach)
    pre = k.poses[0]
    scene = Scene(manipulator, base_pos=tuple(pre[:3]), base_quat=tuple(pre[3:]),
                  objects=[PlacedObject(obj, (0.0, 0.0, 0.0))], q0=frame.q_open)
    return scene, k, info


def _summary(name: str, worlds: int, success: np.ndarray, **metrics) -> dict:
    return {"task": name, "worlds": int(worlds), "success_rate": float(np.mean(success)),
            "successes": int(np.sum(success)), **metrics}


def _carry(manipulator, obj, moves, worlds, seed, solver, device, progress, out, closing=None) -> np.ndarray:
    """Grasp ``obj``, then move the grasp pose by each ``(seconds, offset)`` of ``moves`` (the last one held);
    returns the object's centre of mass ``[frames, worlds, 3]`` and writes the record to ``out`` if given."""
    scene, k, _ = grasp_scene(manipulator, obj, closing=closing)
    grasp = k.poses[-1]
    for seconds, offset in moves:
        k.add(seconds, k.q[-1], _shifted(grasp, offset))
    record = simulate(scene, k.trajectory(open_scene(scene).manipulator), solver=solver, worlds=worlds, seed=seed,
                      device=device, progress=progress)
    if out:
        record.write(out)
    return record.arrays()["object_com"][:, :, 0]


def lift(manipulator=None, obj=None, worlds: int = 16, seed: int = 0, solver: str = "mujoco", device=None,
         progress: bool = False, out=None, closing=None) -> dict:
    """Close on the object, lift it 10 cm, hold 2 s; success if it is still >= 8 cm up (per world).

    ``closing`` = (open, closed) configurations replaces the scripted closing (see ``grasp_scene``).
    """
    manipulator, obj = manipulator or DEFAULTS["lift"][0], obj or DEFAULTS["lift"][1]
    up = [0.0, 0.0, LIFT_HEIGHT]
    com = _carry(manipulator, obj, [(1.0, up), (2.0, up)], worlds, seed, solver, device, progress, out, closing)
    rise = com[-1, :, 2] - com[0, :, 2]
    return _summary("lift", worlds, rise >= LIFT_SUCCESS, manipulator=manipulator, object=obj,
                    lift_height_m=LIFT_HEIGHT, mean_final_rise_m=float(rise.mean()), min_final_rise_m=float(rise.min()))


def relocate(manipulator=None, obj=None, worlds: int = 16, seed: int = 0, solver: str = "mujoco", device=None,
             progress: bool = False, out=None) -> dict:
    """Grasp, lift and carry the object to a target; success if its centre of mass ends within 8 cm of it."""
    manipulator, obj = manipulator or DEFAULTS["relocate"][0], obj or DEFAULTS["relocate"][1]
    moves = [(1.0, [0.0, 0.0, LIFT_HEIGHT]), (1.5, RELOCATE_OFFSET), (1.0, RELOCATE_OFFSET)]
    com = _carry(manipulator, obj, moves, worlds, seed, solver, device, progress, out)
    target = com[0] + RELOCATE_OFFSET  # per world: the jittered start of the centre of mass plus the carry offset
    dist = np.linalg.norm(com[-1] - target, axis=-1)
    return _summary("relocate", worlds, dist <= RELOCATE_RADIUS, manipulator=manipulator, object=obj,
                    target_offset_m=RELOCATE_OFFSET.tolist(), success_radius_m=RELOCATE_RADIUS,
                    mean_distance_m=float(dist.mean()), max_distance_m=float(dist.max()))


def _fingertip_links(m: Manipulator, prefix: str) -> list[str]:
    """Prim path of the simulated (moving) link carrying each fingertip anchor but the thumb's, without repeats."""
    frame_body = {int(f): i for i, f in enumerate(m.body_frame)}
    links = []
    for a in TIPS[1:]:
        f = m.rigid_point(int(m.anchor_frame[a]), np.zeros(3))[0]
        path = prefix + valid_identifier(m.body_names[frame_body[f]])
        if path not in links:
            links.append(path)
    return links


def wipe_plan(manipulator: str, press: float = 0.01, stroke: float = 0.08, strokes: int = 2) -> tuple[Scene, Keyframes]:
    """Palm down, fingers straight along +x and tilted 15° so the tips lead, pressed ``press`` into the table."""
    m = load_manipulator(manipulator)
    if m.n_fingers < 4:
        raise ValueError(f"wipe needs a hand with at least four fingers; {manipulator} has {m.n_fingers}")
    q = open_configuration(m)
    a = fk(m, q[None].astype(np.float32), device="cpu").anchors[0].astype(np.float64)
    palm = palm_frame(m)
    frame = GraspFrame(palm.knuckles, palm.normal, palm.finger, q, q)
    tilt = quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array(np.deg2rad(15.0)))
    flat = base_pose_for(frame, [0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0])
    rot = quat_multiply(tilt, flat[3:])
    tips_world = quat_rotate(np.broadcast_to(rot, (4, 4)), a[list(TIPS[1:])])
    lowest = tips_world[:, 2].min()
    pose = np.concatenate([[-stroke / 2, 0.0, -lowest - press], rot])
    above = _shifted(pose, [0.0, 0.0, 0.05])
    k = Keyframes([], [], [])
    k.add(0.0, q, above)
    k.add(0.3, q, above)
    k.add(0.7, q, pose)
    for _ in range(strokes):
        k.add(1.0, q, _shifted(pose, [stroke, 0.0, 0.0]))
        k.add(1.0, q, pose)
    scene = Scene(manipulator, base_pos=tuple(above[:3]),
                  base_quat=tuple(above[3:]), objects=[], q0=q)
    return scene, k


def wipe(manipulator=None, obj=None, worlds: int = 1, seed: int = 0, solver: str = "mujoco", device=None,
         progress: bool = False, out=None) -> dict:
    """Slide the fingertips along the table; contact fraction and mean normal force per fingertip."""
    if obj is not None:
        raise ValueError("wipe takes no --object: the fingertips wipe the table")
    manipulator = manipulator or DEFAULTS["wipe"][0]
    scene, k = wipe_plan(manipulator)
    stage = open_scene(scene)
    record = simulate(stage, k.trajectory(stage.manipulator), solver=solver, worlds=worlds, seed=seed, device=device,
                      progress=progress, jitter=Jitter(0.0, 0.0))
    if out:
        record.write(out)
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
    return _summary("wipe", worlds, fraction >= 0.9, manipulator=manipulator, fingertips=[t.rsplit("/", 1)[1] for t in tips],
                    contact_fraction=float(fraction.mean()),
                    mean_normal_force_n={t.rsplit("/", 1)[1]: float(normal[..., i].mean()) for i, t in enumerate(tips)})


def example_scene(task: str) -> Scene:
    """The scene a task composes for its default manipulator and object (bundled in ``stages_usd/scenes``)."""
    manipulator, obj = DEFAULTS[task]
    return wipe_plan(manipulator)[0] if task == "wipe" else grasp_scene(manipulator, obj)[0]


def example_scene_name(task: str) -> str:
    manipulator, obj = DEFAULTS[task]
    return f"{task}_{manipulator}_{obj or 'table'}"


RUNNERS = {"lift": lift, "relocate": relocate, "wipe": wipe}


def run_task(name: str, **kwargs) -> dict:
    if name not in RUNNERS:
        raise ValueError(f"unknown task '{name}' (expected one of {', '.join(TASKS)})")
    return RUNNERS[name](**kwargs)
