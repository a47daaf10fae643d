"""Grasp-and-carry tasks on Newton: lift and relocate.

- lift: grasp the object (top-down for grippers, from the side for hands), lift it 10 cm, hold 2 s; a world
  succeeds if the object's centre of mass is still at least 8 cm above its start at the end.
- relocate: grasp, lift and carry the object to a target 15 cm away and 10 cm up; a world succeeds if the
  object's centre of mass ends within 8 cm of the target (RoboEdit supp. §E).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pchands_warp.core.limits import check_worlds
from pchands_warp.grasp.options import GraspChoice
from pchands_warp.grasp.scripted import GraspFrame, base_pose_for, grasp_frame, grasps_as_hand, palm_frame
from pchands_warp.io.library import as_manipulator
from pchands_warp.io.objects import object_info
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.options import TaskOptions
from pchands_warp.sim.runner import Jitter, simulate
from pchands_warp.sim.scene import PlacedObject, Scene
from pchands_warp.sim.stage import open_scene
from pchands_warp.tasks.keyframes import Keyframes, shifted, summary
from pchands_warp.tasks.screening import confirmed_best, screen_in_rounds, screened_best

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
    from pchands_warp.grasp.synthesis import APPROACH_DISTANCE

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


def _synthesised(m: Manipulator, obj, choice: GraspChoice, device, batch: int = 0):
    from pchands_warp.core.device import resolve_device
    from pchands_warp.grasp.synthesis import synthesize

    device = resolve_device(device)
    if choice.grasps is not None:
        return choice.grasps
    space = None
    if choice.synergy is not None:
        from pchands_warp.grasp.synergy_space import SynergySpace

        space = SynergySpace(choice.synergy, m, k=choice.synergies, device=device)
    return synthesize(m, obj, candidates=choice.candidates, seed=choice.seed + batch, space=space, device=device)


def _with_moves(k: Keyframes, moves) -> Keyframes:
    """New keyframes: ``k``'s followed by moves of its last (grasp) pose by each ``(seconds, offset)`` (the last
    one held); ``k`` is left as it is."""
    out = Keyframes(list(k.times), list(k.q), list(k.poses))
    for seconds, offset in moves:
        out.add(seconds, k.q[-1], shifted(k.poses[-1], offset))
    return out


SCREEN_SEED_OFFSET = 1000  # the screen's worlds are jittered with the task's seed plus this: not the scored worlds
VERIFY_SEED_OFFSET = 2000  # and the kept grasp's verification worlds with this


def lift_outcome(com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per world of a lift's object centre of mass ``[frames, worlds, 3]``: (success, the final rise in m)."""
    rise = com[-1, :, 2] - com[0, :, 2]
    return rise >= LIFT_SUCCESS, rise


def relocate_outcome(com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per world of a relocate's object centre of mass: (success, minus the final distance to the target in m)."""
    target = com[0] + RELOCATE_OFFSET  # per world: the jittered start of the centre of mass plus the carry offset
    distance = np.linalg.norm(com[-1] - target, axis=-1)
    return distance <= RELOCATE_RADIUS, -distance


def _screen(m: Manipulator, obj, grasps, moves, outcome, choice: GraspChoice, seed: int, solver,
            device) -> tuple[int, dict, np.ndarray, np.ndarray]:
    """Simulate the best-ranked grasps in rounds of ``choice.screen`` (``screen_in_rounds``), each in
    ``choice.screen_worlds`` worlds jittered as the task's are (seed ``seed + SCREEN_SEED_OFFSET``, every grasp
    meeting the same jitters) and judged by the task's ``outcome``, then confirm the best (``confirmed_best``:
    ``choice.confirm`` grasps in the jitter box's 8 corners, its extremes) and, with more than one batch, verify
    the kept grasp in ``choice.verify`` worlds (seed ``seed + VERIFY_SEED_OFFSET``); the index kept and the scores
    (rank order; ``[grasps, worlds]``), and the kept grasp's results ``(success, score)`` over all its worlds."""
    stage = open_scene(synthesised_plan(m, obj, grasps, 0)[0])

    def run(indices, jitter: Jitter):
        per_grasp = len(jitter.offsets)
        plans = [synthesised_plan(m, obj, grasps, int(i))[1] for i in indices]
        trajectories = [_with_moves(k, moves).trajectory(stage.manipulator) for k in plans for _ in range(per_grasp)]
        record = simulate(stage, trajectories, solver=solver, worlds=len(trajectories), jitter=jitter,
                          device=device, start_at_trajectory=True)
        return tuple(x.reshape(len(indices), per_grasp) for x in outcome(record.arrays()["object_com"][:, :, 0]))

    screen_worlds = Jitter().repeating(choice.screen_worlds, seed + SCREEN_SEED_OFFSET)
    success, score = screen_in_rounds(lambda i: run(i, screen_worlds), len(grasps), choice.screen,
                                      choice.screen_rounds)
    index, confirmed, more = confirmed_best(success, score, lambda i: run(i, Jitter().corners()), choice.confirm)
    kept_success, kept_score, verified = more["kept_success"], more["kept_score"], np.zeros(0)
    if choice.batches > 1 and choice.verify > 0:
        verify_success, verified = (x[0] for x in run([index], Jitter().repeating(choice.verify,
                                                                                  seed + VERIFY_SEED_OFFSET)))
        kept_success, kept_score = np.hstack([kept_success, verify_success]), np.hstack([kept_score, verified])
    report = {"screen_score_m": np.round(score, 4).tolist(), "confirm_ranks": confirmed,
              "confirm_score_m": np.round(more.get("score", np.zeros((0, 0))), 4).tolist(),
              "verify_score_m": np.round(verified, 4).tolist(), "kept_worlds_passed": int(kept_success.sum()),
              "kept_worlds": len(kept_success), "kept_mean_score_m": round(float(kept_score.mean()), 4)}
    return index, report, kept_success, kept_score


def _synthesised_and_screened(m: Manipulator, obj, moves, outcome, choice: GraspChoice, seed: int, solver,
                              device) -> tuple[object, int, dict]:
    """Grasps optimised and screened in batches (``GraspChoice.batches``): the batch's grasps, the kept index and
    what the result reports of it."""
    if choice.screen <= 1:
        grasps = _synthesised(m, obj, choice, device)
        return grasps, 0, {"screen_score_m": [], "confirm_ranks": [], "confirm_score_m": [], "batches": []}
    if choice.grasps is not None:  # the grasps given are the one batch
        choice = replace(choice, batches=1)
    tried, kept_success, kept_score = [], [], []  # per batch: (grasps, index, report); the kept grasp's worlds
    for batch in range(choice.batches):
        grasps = _synthesised(m, obj, choice, device, batch)
        index, report, success, score = _screen(m, obj, grasps, moves, outcome, choice, seed, solver, device)
        tried.append((grasps, index, report))
        kept_success.append(success)
        kept_score.append(score)
        if success.all():
            break
    best = screened_best(np.stack(kept_success), np.stack(kept_score))  # every batch's kept grasp meets the same worlds
    grasps, index, report = tried[best]
    report = {**report, "grasp_batch": best,
              "batches": [{"seed": choice.seed + b, "grasp_rank": i, "worlds_passed": r["kept_worlds_passed"],
                           "worlds": r["kept_worlds"], "grasp_seconds": float(g.seconds)}
                          for b, (g, i, r) in enumerate(tried)]}
    return grasps, index, report


def _carry(manipulator, obj, moves, outcome, worlds, seed, solver, device, progress, out, closing=None,
           overwrite: bool = False, grasp: GraspChoice | None = None) -> tuple[np.ndarray, dict]:
    """Grasp ``obj``, then move the grasp pose by each ``(seconds, offset)`` of ``moves`` (the last one held);
    returns the object's centre of mass ``[frames, worlds, 3]`` and what was grasped, and writes the record to
    ``out`` if given. ``outcome`` (``lift_outcome``, ``relocate_outcome``) judges the screened grasps."""
    choice = grasp or GraspChoice()  # checked when made (GraspChoice.__post_init__)
    m = as_manipulator(manipulator)
    if choice.method == "synthesised" and choice.screen > 1:  # refused before the grasps are optimised
        from pchands_warp.core.device import resolve_device

        check_worlds(min(choice.screen, choice.candidates) * choice.screen_worlds, m.n_bodies + 1,
                     resolve_device(device), "grasp screen (screen x screen_worlds)", "screen_worlds")
        check_worlds(min(choice.confirm, choice.screen * choice.screen_rounds, choice.candidates)
                     * len(Jitter().corners().offsets), m.n_bodies + 1, resolve_device(device),
                     "grasp confirmation (confirm x 8 corner worlds)", "confirm")
        check_worlds(choice.verify, m.n_bodies + 1, resolve_device(device), "grasp verification worlds", "verify")
    if closing is not None or choice.method == "scripted":
        scene, k, _ = grasp_scene(m, obj, closing=closing)
        about = {"grasp": "scripted"}
    else:
        grasps, index, screened = _synthesised_and_screened(m, obj, moves, outcome, choice, seed, solver, device)
        scene, k = synthesised_plan(m, obj, grasps, index)
        about = {"grasp": f"synthesised ({grasps.space} space)", "grasp_rank": index,
                 "grasp_energy": float(grasps.total[index]), "grasp_seconds": float(grasps.seconds), **screened}
    k = _with_moves(k, moves)
    record = simulate(scene, k.trajectory(open_scene(scene).manipulator), solver=solver, worlds=worlds, seed=seed,
                      device=device, progress=progress)
    if out:
        record.write(out, overwrite=overwrite)
    return record.arrays()["object_com"][:, :, 0], about


def _name(x) -> str:
    return x.name if isinstance(x, Manipulator) else str(x)


def lift(manipulator=None, obj=None, worlds: int = TaskOptions.worlds, seed: int = TaskOptions.seed,
         solver: str = TaskOptions.solver, device=None,
         progress: bool = False, out=None, closing=None, overwrite: bool = False,
         grasp: GraspChoice | None = None) -> dict:
    """Close on the object, lift it 10 cm, hold 2 s; success if it is still >= 8 cm up (per world).

    ``grasp`` chooses the grasp (``GraspChoice``: synthesised by default); ``closing`` = (open, closed)
    configurations runs the scripted plan with that closing instead (see ``grasp_scene``).
    """
    manipulator, obj = manipulator or DEFAULTS["lift"][0], obj or DEFAULTS["lift"][1]
    up = [0.0, 0.0, LIFT_HEIGHT]
    com, about = _carry(manipulator, obj, [(1.0, up), (2.0, up)], lift_outcome, worlds, seed, solver, device,
                        progress, out, closing, overwrite, grasp)
    success, rise = lift_outcome(com)
    return summary("lift", worlds, success, manipulator=_name(manipulator), object=str(obj),
                   lift_height_m=LIFT_HEIGHT, mean_final_rise_m=float(rise.mean()), min_final_rise_m=float(rise.min()),
                   **about)


def relocate(manipulator=None, obj=None, worlds: int = TaskOptions.worlds, seed: int = TaskOptions.seed,
             solver: str = TaskOptions.solver, device=None,
             progress: bool = False, out=None, overwrite: bool = False, grasp: GraspChoice | None = None) -> dict:
    """Grasp, lift and carry the object to a target; success if its centre of mass ends within 8 cm of it.
    ``grasp`` chooses the grasp (``GraspChoice``: synthesised by default)."""
    manipulator, obj = manipulator or DEFAULTS["relocate"][0], obj or DEFAULTS["relocate"][1]
    moves = [(1.0, [0.0, 0.0, LIFT_HEIGHT]), (1.5, RELOCATE_OFFSET), (1.0, RELOCATE_OFFSET)]
    com, about = _carry(manipulator, obj, moves, relocate_outcome, worlds, seed, solver, device, progress, out,
                        overwrite=overwrite, grasp=grasp)
    success, minus_distance = relocate_outcome(com)
    dist = -minus_distance
    return summary("relocate", worlds, success, manipulator=_name(manipulator), object=str(obj),
                   target_offset_m=RELOCATE_OFFSET.tolist(), success_radius_m=RELOCATE_RADIUS,
                   mean_distance_m=float(dist.mean()), max_distance_m=float(dist.max()), **about)
