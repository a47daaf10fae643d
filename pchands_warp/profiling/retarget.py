"""`pchands profile retarget`: retargeting and refinement speed and quality against dex-retargeting in one run.

The motion is the bundled demonstration played forward, backward and forward again, cut to ``frames`` (300 by
default: the issue's 10 s at 30 fps). Per manipulator, ours: the point-space method and the IK baseline (chunks of
8 frames, each one batch warm-started from the last), the IK baseline frame by frame (``chunk=1``), and the
refinement (``steps`` Adam steps over the whole window). dex-retargeting (``pip install -e '.[bench]'``; its
``PositionOptimizer`` and ``VectorOptimizer`` with their defaults: nlopt SLSQP per frame, warm-started from the
last frame, Huber loss, 4e-3 regularisation towards the last solution) on the manipulator's URDF in
``tests/data/urdf``: positions on the same targets as each of our two methods, vectors from the wrist to the human
fingertips. Each row: ms per frame, mean fingertip distance from the row's targets, RMS joint jerk, and the
speed-up of ours over the dex-retargeting row on the same targets.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np

from pchands_warp.io.library import load_manipulator
from pchands_warp.profiling.options import RetargetProfile
from pchands_warp.retarget.metrics import joint_jerk
from pchands_warp.retarget.motion import HandMotion, load_motion
from pchands_warp.retarget.solve import fingertips_world, retarget, wrist_targets

URDF_DIR = Path(__file__).resolve().parents[2] / "tests" / "data" / "urdf"


def looped_demonstration(frames: int = RetargetProfile.frames) -> HandMotion:
    """The bundled demonstration forward, backward, forward … for ``frames`` frames."""
    d = load_motion("human_grasp_lift_tomato_soup_can")
    order = np.concatenate([np.arange(len(d)), np.arange(len(d) - 2, 0, -1)])
    index = np.resize(order, frames)
    return HandMotion(d.fps, d.fingertips[index], d.wrist_pose[index], d.anchors[index], object=d.object,
                      object_pose=d.object_pose[index], source=f"{d.source} (looped to {frames} frames)", hand=d.hand)


def _row(what, m, motion, q, base, targets, seconds, baseline=None) -> dict:
    error = np.linalg.norm(fingertips_world(m, q, base) - targets, axis=-1)
    return {"what": what, "ms_per_frame": 1e3 * seconds / len(q), "error_mm": 1e3 * float(error.mean()),
            "jerk": joint_jerk(q, motion.fps), "baseline": baseline}


def _dex_rows(m, motion: HandMotion, points_targets: np.ndarray) -> Iterator[dict]:
    """dex-retargeting's position optimiser on the IK and point-space targets, and its vector optimiser; yields
    each row as soon as it is measured."""
    try:
        from dex_retargeting.optimizer import PositionOptimizer, VectorOptimizer
        from dex_retargeting.robot_wrapper import RobotWrapper
    except ImportError as err:
        yield {"what": f"dex-retargeting: not installed ({err}; pip install -e '.[bench]')"}
        return
    urdf = URDF_DIR / f"{m.name}.urdf"
    robot = RobotWrapper(str(urdf))
    tips = [f"A_{i:02d}" for i in (3, 7, 11, 15, 19)]
    fixed = np.zeros(robot.dof - m.dof)
    robot.compute_forward_kinematics(np.zeros(robot.dof))
    eef = robot.get_link_pose(robot.get_link_index(m.eef_body))  # the wrist frame in pinocchio's world
    human_local, _ = wrist_targets(motion)

    def run(optimiser, refs):
        limits = robot.joint_limits[optimiser.idx_pin2target]
        optimiser.set_joint_limit(limits)
        q, last = [], np.clip(np.zeros(m.dof), limits[:, 0], limits[:, 1])
        start = time.perf_counter()
        for ref in refs:  # float32 solutions can round past nlopt's bounds: clipped back before the next start
            last = optimiser.retarget(ref, fixed, np.clip(last, limits[:, 0], limits[:, 1]).astype(np.float64))
            q.append(last)
        return np.array(q, dtype=np.float64), time.perf_counter() - start

    for what, local, targets in (("IK", human_local, motion.fingertips),
                                 ("point-space", motion.to_wrist(points_targets), points_targets)):
        opt = PositionOptimizer(robot, list(m.joint_names), tips, np.arange(5))
        q, seconds = run(opt, local @ eef[:3, :3].T + eef[:3, 3])
        yield _row(f"dex-retargeting position, on the {what} targets", m, motion, q, motion.wrist_pose, targets,
                   seconds)
    opt = VectorOptimizer(robot, list(m.joint_names), [m.eef_body] * 5, tips, np.arange(5))
    q, seconds = run(opt, human_local @ eef[:3, :3].T)
    yield _row("dex-retargeting vector (wrist to human fingertips)", m, motion, q, motion.wrist_pose,
               motion.fingertips, seconds)


def profile_retarget(manipulators=RetargetProfile.manipulators, frames: int = RetargetProfile.frames,
                     steps: int = RetargetProfile.steps,
                     device: str | None = None, baselines: bool = True) -> Iterator[dict]:
    """Rows per manipulator (module docstring), each yielded as soon as it is measured; ``steps`` 0 skips the
    refinement row."""
    from pchands_warp.retarget.contacts import fingertip_contacts
    from pchands_warp.retarget.objects import ObjectGeometry
    from pchands_warp.retarget.pointspace import finger_maps
    from pchands_warp.retarget.refine import refine

    motion = looped_demonstration(frames)
    for name in manipulators:
        m = load_manipulator(name)
        start = time.perf_counter()
        maps = finger_maps(m, device=device)
        yield {"what": f"{name}: fingertip clouds (human + robot, one FK launch) and 5 ICP maps",
               "seconds": time.perf_counter() - start}
        retarget(motion, m, "ik", chunk=8, device=device)  # warm-up: kernels loaded, models on the device
        ours = {}
        for method, chunk in (("points", 8), ("ik", 8), ("ik", 1)):
            r = retarget(motion, m, method, maps=maps, chunk=chunk, device=device)
            ours[(method, chunk)] = r
            yield _row(f"{name}: ours ({device}), {method}, chunks of {chunk}", m, motion, r.q, r.base_pose,
                       r.targets, r.seconds)
        for row in (_dex_rows(m, motion, ours[("points", 8)].targets) if baselines else ()):
            if "ms_per_frame" in row:
                row["what"] = f"{name}: {row['what']}"
                reference = ours[("points", 8)] if "point-space" in row["what"] else ours[("ik", 8)]
                row["ours_speedup"] = row["ms_per_frame"] / (1e3 * reference.seconds / frames)
            yield row
        if steps:
            obj = ObjectGeometry.load(motion.object, motion.object_pose, device)
            human = fingertip_contacts(obj, motion.fingertips)
            result = refine(ours[("points", 8)], obj, human, steps=steps, device=device or "cpu")
            yield {"what": f"{name}: ours ({device}), refinement, {steps} steps over {frames} frames",
                   "seconds": result.seconds, "ms_per_frame": 1e3 * result.seconds / frames,
                   "jerk": joint_jerk(result.retargeted.q, motion.fps)}


def format_retarget_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The rows as table lines, the header first, then one line per row as ``rows`` yields it; 'ours x' is the
    dex-retargeting row's ms per frame over ours on the same targets."""
    yield f"{'what':<84} {'ms/frame':>9} {'error mm':>9} {'jerk':>8} {'ours x':>7}"
    for r in rows:
        if "ms_per_frame" not in r:
            seconds = f"{r['seconds']:.2f} s" if "seconds" in r else ""
            yield f"{r['what']:<84} {seconds:>9}"
            continue
        error = f"{r['error_mm']:>9.2f}" if "error_mm" in r else " " * 9
        speedup = f"{r['ours_speedup']:>6.0f}x" if "ours_speedup" in r else ""
        yield f"{r['what']:<84} {r['ms_per_frame']:>9.2f} {error} {r.get('jerk', 0.0):>8.0f} {speedup}"
