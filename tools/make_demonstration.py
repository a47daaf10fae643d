"""Write the bundled demonstration (stages_usd/demonstrations/human_grasp_lift_tomato_soup_can.npz).

    python tools/make_demonstration.py [--object tomato_soup_can] [--fps 30] [--out PATH]

A grasp-and-lift by the project's human hand (``human_hand_right``, 20 dof), made kinematically:

1. The object stands at the origin on the table. The grasp is a pinch from above: the thumb tip on one side of
   the object and the index, middle and ring tips on the other, 2 cm under its top, found by the composition
   module (``optim``: the four fingertips to those points, the hand's collision shapes out of the object's hull
   and above the table, joints within their limits; base pose and joints together, from the open hand 5 cm above
   with its thumb spread and opposed). A side power grasp closed onto the surface was tried first: it has no
   opposition across the object, and in Newton the can squeezes out of it even for the human hand itself.
2. Timeline (minimum-jerk blends, 30 fps): hold open 5 cm above the grasp (0.4 s), descend while closing (1.2 s:
   the way the optimisation went), hold (0.3 s), lift 10 cm (1.0 s), hold (0.5 s). After the grasp the object
   moves with the hand.

The file holds the 22 anchors ``[T, 22, 3]`` and the wrist (``eef_link``) pose per frame, in the world, with the
object and its pose, and ``hand`` = ``human_hand_right`` (``pchands_warp.retarget.motion`` documents the format).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.grasp.scripted import base_pose_for, grasp_frame
from pchands_warp.io.library import load_manipulator
from pchands_warp.io.objects import object_info
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import INDEX_TIP, MIDDLE_TIP, RING_TIP, THUMB_TIP
from pchands_warp.optim import (
    Objective,
    PosedManipulator,
    below_plane,
    joint_limits,
    minimize,
    weighted_squared_distance,
)
from pchands_warp.retarget.motion import HandMotion, default_motion_path
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.retarget.refine import spaced_samples
from pchands_warp.tasks.carry import LIFT_HEIGHT

HAND = "human_hand_right"
PINCH_BELOW_TOP = 0.02  # m
APPROACH = 0.05  # m above the grasp the hand starts (where the grasp's optimisation starts)
PHASES = (("hold", 0.4), ("approach", 1.2), ("hold", 0.3), ("lift", 1.0), ("hold", 0.5))


def min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def pinch_grasp(hand, geometry: ObjectGeometry, info) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(base pose [7], open q, grasp q): the thumb tip on one side of the object and the index, middle and ring
    tips on the other, ``PINCH_BELOW_TOP`` under its top, by the composition module from an open hand above it."""
    frame = grasp_frame(hand)
    names = list(hand.joint_names)
    q_open = frame.q_open.copy()
    for joint, value in (("thumb_cmc", hand.upper), ("thumb_rot", hand.lower)):  # thumb spread and opposed
        q_open[names.index(joint)] = value[names.index(joint)]
    height, r = info.height - PINCH_BELOW_TOP, info.radius
    start = base_pose_for(frame, [0.0, 0.0, height + 0.05], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])
    local = fk(hand, q_open[None].astype(np.float32), device="cpu").anchors[0].astype(np.float64)
    tips = local @ quat_to_matrix(start[3:]).T + start[:3]
    side = np.sign(tips[THUMB_TIP, 0] - tips[INDEX_TIP, 0])  # the thumb's side of the object along x
    targets = torch.tensor([[[side * r, 0.0, height], [-side * r, 0.018, height], [-side * r, 0.0, height],
                             [-side * r, -0.018, height]]], dtype=torch.float32)
    pinch = [THUMB_TIP, INDEX_TIP, MIDDLE_TIP, RING_TIP]
    hull = spaced_samples(hand, 0.004)
    posed = PosedManipulator.from_poses(hand, start[None], q_open[None])
    objective = Objective({
        "tips": (1.0, lambda p: weighted_squared_distance(posed.anchors(p)[:, pinch], targets)),
        "penetration": (1e3, lambda p: geometry.penalties(posed.points(p, hull))[0]),
        "table": (1e3, lambda p: below_plane(posed.points(p, hull))),
        "limits": (10.0, lambda p: joint_limits(hand, p["q"])),
    })
    result = minimize(objective, posed.params, steps=400, lr=3e-3)
    q = np.clip(result.params["q"].double().numpy()[0], hand.lower, hand.upper)
    return posed.poses(result.params)[0], q_open, q


def generate(obj: str = "tomato_soup_can", fps: float = 30.0) -> HandMotion:
    hand = load_manipulator(HAND)
    geometry = ObjectGeometry.load(obj, np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]))
    grasp, q_open, q_grasp = pinch_grasp(hand, geometry, object_info(obj))
    pre = grasp + [0.0, 0.0, APPROACH, 0.0, 0.0, 0.0, 0.0]
    lifted = grasp.copy()
    lifted[2] += LIFT_HEIGHT
    stages = {"approach": (pre, grasp), "lift": (grasp, lifted)}
    base, q = [], []
    pose, joints = pre, q_open
    for name, seconds in PHASES:
        s = min_jerk(np.arange(1, int(round(seconds * fps)) + 1) / round(seconds * fps))[:, None]
        if name == "hold":
            base.append(np.repeat(pose[None], len(s), 0))
            q.append(np.repeat(joints[None], len(s), 0))
        else:  # the hand descends closing (the path the grasp's optimisation took), then lifts
            a, b = stages[name]
            base.append(np.concatenate([a[:3] + s * (b[:3] - a[:3]), np.repeat(a[None, 3:], len(s), 0)], axis=1))
            q.append(q_open + s * (q_grasp - q_open) if name == "approach" else np.repeat(joints[None], len(s), 0))
            pose, joints = b, q_grasp
    base, q = np.concatenate([pre[None], *base]), np.concatenate([q_open[None], *q])
    local = fk(hand, q.astype(np.float32), device="cpu").anchors.astype(np.float64)
    anchors = np.einsum("tij,tpj->tpi", quat_to_matrix(base[:, 3:]), local) + base[:, None, :3]
    object_pose = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (len(base), 1))
    held = np.arange(len(base)) >= len(base) - sum(round(t * fps) for name, t in PHASES[-2:])  # lift and hold
    object_pose[held, 2] = base[held, 2] - grasp[2]
    return HandMotion(fps, anchors[:, [3, 7, 11, 15, 19]], base, anchors=anchors, object=obj, object_pose=object_pose,
                      hand=HAND)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--object", default="tomato_soup_can")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--out", type=Path, default=default_motion_path())
    args = parser.parse_args(argv)
    motion = generate(args.object, args.fps)
    path = motion.save(args.out, overwrite=True)
    print(f"{len(motion)} frames at {motion.fps:g} fps ({len(motion) / motion.fps:.2f} s), {HAND} lifting "
          f"{args.object} by {motion.object_pose[-1, 2] * 100:.1f} cm -> {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
