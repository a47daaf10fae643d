"""Grasp-and-carry tasks on Newton: lift and relocate.

- lift: grasp the object (top-down for grippers, from the side for hands), lift it 10 cm, hold 2 s; a world
  succeeds if the object's centre of mass is still at least 8 cm above its start at the end.
- relocate: grasp, lift and carry the object to a target 15 cm away and 10 cm up; a world succeeds if the
  object's centre of mass ends within 8 cm of the target (RoboEdit supp. §E).

The grasp: scripted (``grasp_scene``), or synthesised and chosen by ``grasp.selection.select_grasp``, which
tries candidates in simulation with this module's plans (``_trials``). The results are ``TaskResult``s
(``tasks.result``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from pchands_warp.grasp.options import GraspChoice
from pchands_warp.grasp.scripted import GraspFrame, base_pose_for, grasp_frame, grasps_as_hand, palm_frame
from pchands_warp.grasp.selection import GraspSelection, TrialRun, Trials, check_selection_memory, select_grasp
from pchands_warp.io.library import as_manipulator
from pchands_warp.io.objects import object_info
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.options import TaskOptions
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.scene import PlacedObject, Scene
from pchands_warp.sim.stage import open_scene
from pchands_warp.tasks.keyframes import Keyframes, shifted
from pchands_warp.tasks.result import LiftMetrics, RelocateMetrics, TaskResult

DEFAULTS = {"lift": ("robotiq_2f85", "tomato_soup_can"), "relocate": ("allegro_hand_right", "mustard_bottle")}
LIFT_HEIGHT, LIFT_SUCCESS, RELOCATE_RADIUS = 0.10, 0.08, 0.08
RELOCATE_OFFSET = np.array([0.15, 0.0, LIFT_HEIGHT])
SIDE_GAP, SIDE_ALONG_FINGERS, SIDE_HEIGHT = 0.008, -0.03, 0.45  # side grasp: palm gap, axis offset, height fraction


def _grasp_plan(m: Manipulator, info, style: str) -> tuple[GraspFrame, np.ndarray, np.ndarray]:
    """Grasp pose and approach direction (world) for an object standing at the origin.

    top (grippers): approach straight down, open fingertips 3 cm (at most half the height) below the top.
    side (hands): palm facing the object along +x at 45 % of its height, fingers horizontal with the thumb on top
    (clear of the table), the object's surface 8 mm in front of the knuckles and its axis 3 cm back from them
    towards the wrist, so closing wraps the fingers round it.
    """
    frame = grasp_frame(m)
    if style == "top":
        open_tips = fk(m, frame.q_open[None].astype(np.float32), device="cpu").anchors[0][list(FINGERTIPS)].mean(axis=0)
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


def _grasp_keyframes(m: Manipulator, frame: GraspFrame, grasp: np.ndarray, approach: np.ndarray) -> Keyframes:
    k = Keyframes([], [], [])
    pre = shifted(grasp, -0.08 * approach)
    k.add(0.0, frame.q_open, pre)
    k.add(0.3, frame.q_open, pre)
    k.add(1.0, frame.q_open, grasp)
    k.add(0.8, frame.q_closed, grasp)
    return k


def _style(m: Manipulator) -> str:
    return "side" if grasps_as_hand(m) else "top"


def grasp_scene(manipulator: str, obj: str, style: str | None = None,
                closing: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Scene, Keyframes, object]:
    """The scene and grasp keyframes (approach, close) for ``manipulator`` taking ``obj`` standing at the origin.

    ``closing`` = (open, closed) configurations replaces the scripted closing motion (e.g. a synergy sweep).
    """
    m = as_manipulator(manipulator)
    info = object_info(obj)
    frame, grasp, approach = _grasp_plan(m, info, style or _style(m))
    if closing is not None:
        frame = replace(frame, q_open=np.asarray(closing[0], float), q_closed=np.asarray(closing[1], float))
    k = _grasp_keyframes(m, frame, grasp, approach)
    pre = k.poses[0]
    scene = Scene(m, base_pos=tuple(pre[:3]), base_quat=tuple(pre[3:]),
                  objects=[PlacedObject(obj, (0.0, 0.0, 0.0))], q0=frame.q_open)
    return scene, k, info


def synthesised_plan(manipulator, obj, grasps, index: int = 0) -> tuple[Scene, Keyframes]:
    """The scene and keyframes of grasp ``index`` of a ``GraspSet``: the hand ``APPROACH_DISTANCE`` back along
    the grasp's approach direction at its pre-grasp configuration, moving onto the grasp pose, then closing to
    the squeeze configuration."""
    from pchands_warp.grasp.synthesis import APPROACH_DISTANCE  # grasp.synthesis imports torch (about 2.5 s)

    m = as_manipulator(manipulator)
    pose = grasps.poses[index]
    pre = shifted(pose, -APPROACH_DISTANCE * grasps.approach[index])
    k = Keyframes([], [], [])
    k.add(0.0, grasps.q_pregrasp[index], pre)
    k.add(0.3, grasps.q_pregrasp[index], pre)
    k.add(1.0, grasps.q_pregrasp[index], pose)
    k.add(0.8, grasps.q_squeeze[index], pose)
    scene = Scene(m, base_pos=tuple(pre[:3]), base_quat=tuple(pre[3:]),
                  objects=[PlacedObject(obj, (0.0, 0.0, 0.0))], q0=grasps.q_pregrasp[index])
    return scene, k


def _with_moves(k: Keyframes, moves) -> Keyframes:
    """New keyframes: ``k``'s followed by moves of its last (grasp) pose by each ``(seconds, offset)`` (the last
    one held); ``k`` is left as it is."""
    out = Keyframes(list(k.times), list(k.q), list(k.poses))
    for seconds, offset in moves:
        out.add(seconds, k.q[-1], shifted(k.poses[-1], offset))
    return out


def lift_outcome(com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per world of a lift's object centre of mass ``[frames, worlds, 3]``: (success, the final rise in m)."""
    rise = com[-1, :, 2] - com[0, :, 2]
    return rise >= LIFT_SUCCESS, rise


def relocate_outcome(com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per world of a relocate's object centre of mass: (success, minus the final distance to the target in m)."""
    target = com[0] + RELOCATE_OFFSET  # per world: the jittered start of the centre of mass plus the carry offset
    distance = np.linalg.norm(com[-1] - target, axis=-1)
    return distance <= RELOCATE_RADIUS, -distance




@dataclass(frozen=True)
class CarryRun:
    """How a carry task runs: its worlds, seed and solver (``options``), the device (None: the default device), a
    progress bar, and the record written to ``out`` if given (replacing one only with ``overwrite``)."""

    options: TaskOptions
    device: str | None = None
    progress: bool = False
    out: str | Path | None = None
    overwrite: bool = False


def _trials(m: Manipulator, obj, moves, outcome, run: CarryRun) -> Trials:
    """How the grasp selection tries one batch's grasps (``grasp.selection``): each grasp's plan followed by
    ``moves``, simulated in the worlds of a jitter (one world per grasp and jitter offset, each starting at its own
    pre-grasp pose) and judged per world by ``outcome``; ``(success, score)`` ``[grasps, worlds]``."""

    def for_batch(grasps) -> TrialRun:
        stage = open_scene(synthesised_plan(m, obj, grasps, 0)[0])

        def trial(indices, jitter: Jitter) -> tuple[np.ndarray, np.ndarray]:
            per_grasp = len(jitter.offsets)
            plans = [synthesised_plan(m, obj, grasps, int(i))[1] for i in indices]
            trajectories = [_with_moves(k, moves).trajectory(stage.manipulator) for k in plans
                            for _ in range(per_grasp)]
            record = simulate(stage, trajectories, solver=run.options.solver, worlds=len(trajectories),
                              jitter=jitter, device=run.device, start_at_trajectory=True)
            return tuple(x.reshape(len(indices), per_grasp) for x in outcome(record.arrays()["object_com"][:, :, 0]))

        return trial

    return for_batch


def _carry(manipulator, obj, moves, outcome, run: CarryRun, closing=None,
           grasp: GraspChoice | None = None) -> tuple[np.ndarray, str, GraspSelection | None]:
    """Grasp ``obj``, then move the grasp pose by each ``(seconds, offset)`` of ``moves`` (the last one held);
    returns the object's centre of mass ``[frames, worlds, 3]``, what the grasp is called and the selection of a
    synthesised one (None for a scripted one), and writes the record to ``run.out`` if given. ``outcome``
    (``lift_outcome``, ``relocate_outcome``) judges the screened grasps."""
    choice = grasp or GraspChoice()  # checked when made (GraspChoice.__post_init__)
    m = as_manipulator(manipulator)
    check_selection_memory(m, choice, run.device)  # refused before the grasps are optimised
    selection = None
    if closing is not None or choice.method == "scripted":
        scene, k, _ = grasp_scene(m, obj, closing=closing)
    else:
        grasps, selection = select_grasp(m, obj, _trials(m, obj, moves, outcome, run), choice, run.options.seed,
                                         run.device)
        scene, k = synthesised_plan(m, obj, grasps, selection.rank)
    k = _with_moves(k, moves)
    record = simulate(scene, k.trajectory(open_scene(scene).manipulator), solver=run.options.solver,
                      worlds=run.options.worlds, seed=run.options.seed, device=run.device, progress=run.progress)
    if run.out:
        record.write(run.out, overwrite=run.overwrite)
    about = "scripted" if selection is None else selection.description
    return record.arrays()["object_com"][:, :, 0], about, selection


def _name(x) -> str:
    return x.name if isinstance(x, Manipulator) else str(x)


def lift(manipulator=None, obj=None, worlds: int = TaskOptions.worlds, seed: int = TaskOptions.seed,
         solver: str = TaskOptions.solver, device=None,
         progress: bool = False, out=None, closing=None, overwrite: bool = False,
         grasp: GraspChoice | None = None) -> TaskResult:
    """Close on the object, lift it 10 cm, hold 2 s; success if it is still >= 8 cm up (per world).

    ``grasp`` chooses the grasp (``GraspChoice``: synthesised by default); ``closing`` = (open, closed)
    configurations runs the scripted plan with that closing instead (see ``grasp_scene``).
    """
    manipulator, obj = manipulator or DEFAULTS["lift"][0], obj or DEFAULTS["lift"][1]
    run = CarryRun(TaskOptions(worlds, seed, solver), device, progress, out, overwrite)
    up = [0.0, 0.0, LIFT_HEIGHT]
    com, about, selection = _carry(manipulator, obj, [(1.0, up), (2.0, up)], lift_outcome, run, closing, grasp)
    success, rise = lift_outcome(com)
    return TaskResult.judged("lift", worlds, success, manipulator=_name(manipulator), object=str(obj),
                             metrics=LiftMetrics(LIFT_HEIGHT, float(rise.mean()), float(rise.min())), grasp=about,
                             selection=selection)


def relocate(manipulator=None, obj=None, worlds: int = TaskOptions.worlds, seed: int = TaskOptions.seed,
             solver: str = TaskOptions.solver, device=None,
             progress: bool = False, out=None, overwrite: bool = False,
             grasp: GraspChoice | None = None) -> TaskResult:
    """Grasp, lift and carry the object to a target; success if its centre of mass ends within 8 cm of it.
    ``grasp`` chooses the grasp (``GraspChoice``: synthesised by default)."""
    manipulator, obj = manipulator or DEFAULTS["relocate"][0], obj or DEFAULTS["relocate"][1]
    run = CarryRun(TaskOptions(worlds, seed, solver), device, progress, out, overwrite)
    moves = [(1.0, [0.0, 0.0, LIFT_HEIGHT]), (1.5, RELOCATE_OFFSET), (1.0, RELOCATE_OFFSET)]
    com, about, selection = _carry(manipulator, obj, moves, relocate_outcome, run, grasp=grasp)
    success, minus_distance = relocate_outcome(com)
    dist = -minus_distance
    metrics = RelocateMetrics(tuple(RELOCATE_OFFSET.tolist()), RELOCATE_RADIUS, float(dist.mean()),
                              float(dist.max()))
    return TaskResult.judged("relocate", worlds, success, manipulator=_name(manipulator), object=str(obj),
                             metrics=metrics, grasp=about, selection=selection)
