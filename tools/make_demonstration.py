"""Write the bundled demonstration (stages_usd/demonstrations/human_grasp_lift_tomato_soup_can.npz).

    python tools/make_demonstration.py [--object tomato_soup_can] [--fps 30] [--out PATH]

A grasp-and-lift by the project's human hand (``human_hand_right``, 20 dof), made kinematically:

1. The object stands at the origin on the table; the hand takes the lift task's side grasp (``tasks.carry``: palm
   facing the object at 45 % of its height, thumb on top, the surface 8 mm in front of the knuckles).
2. Closing onto the surface: the fingers curl towards a power grasp (flexion joints at their upper limits, the
   thumb rotated into opposition), first all joints of a finger together,
   then each joint alone from the palm outwards (wrapping the finger round the object); each motion stops at the
   last of 200 steps at which no point of the finger's collision shapes (2 mm apart) is inside the object's
   collision hull (signed distance, ``physics.collision``). Each stage of all five fingers is one batched FK and
   one signed-distance query.
3. Timeline (minimum-jerk blends, 30 fps): hold open 8 cm back (0.4 s), approach (1.0 s), close (0.8 s), hold
   (0.3 s), lift 10 cm (1.0 s), hold (0.5 s). After the grasp the object moves with the hand.

The file holds the 22 anchors ``[T, 22, 3]`` and the wrist (``eef_link``) pose per frame, in the world, with the
object and its pose (``pchands_warp.retarget.motion`` documents the format).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.io.library import load_manipulator
from pchands_warp.kinematics.fk import fk
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.geometry import surface_samples
from pchands_warp.retarget.motion import HandMotion, default_motion_path
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.tasks.carry import LIFT_HEIGHT, grasp_scene

HAND = "human_hand_right"
FINGERS = ("thumb", "index", "middle", "ring", "little")
CLOSING_STEPS = 200
PHASES = (("hold", 0.4), ("approach", 1.0), ("close", 0.8), ("hold", 0.3), ("lift", 1.0), ("hold", 0.5))


def min_jerk(s: np.ndarray) -> np.ndarray:
    return 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5


def power_grasp(hand) -> np.ndarray:
    """The closing target of a power grasp: every flexion joint at its upper limit, the fingers unspread, the thumb
    rotated into opposition (its lower limit, -45°)."""
    q = hand.upper.copy()
    names = list(hand.joint_names)
    for f in FINGERS[1:]:
        q[names.index(f"{f}_abd")] = 0.0
    q[names.index("thumb_rot")] = hand.lower[names.index("thumb_rot")]
    return q


def close_onto(hand, obj: ObjectGeometry, base: np.ndarray, q_open: np.ndarray, q_closed: np.ndarray) -> np.ndarray:
    """Wrap every finger round the object: first all its joints together, then each joint alone from the palm
    outwards, closing towards ``q_closed`` and stopping at the last step before a point of the finger enters the
    object."""
    frames, offsets = surface_samples(hand, spacing=0.002)
    owner = np.array([next((k for k, f in enumerate(FINGERS) if hand.frame_names[i].startswith(f)), -1)
                      for i in frames])
    finger_of = np.array([next(k for k, f in enumerate(FINGERS) if j.startswith(f)) for j in hand.joint_names])
    s = np.linspace(0.0, 1.0, CLOSING_STEPS)[:, None]
    q = q_open.copy()
    levels = [finger_of >= 0] + [np.isin(np.arange(hand.dof), [np.flatnonzero(finger_of == k)[level]
                                                                 for k in range(len(FINGERS))]) for level in range(4)]
    for moving in levels:  # the joints of a finger in file order run from the palm outwards
        trial = q + s * (q_closed - q) * moving
        points = fk(hand, trial.astype(np.float32), points=PointSet(frames, offsets), device="cpu").points
        world = np.einsum("ij,tpj->tpi", quat_to_matrix(base[3:]), points.astype(np.float64)) + base[:3]
        depth = obj.depth(obj.to_local(world))  # [steps, P]; the object stands at its first pose
        stop = np.zeros(hand.dof)
        for k in range(len(FINGERS)):
            inside = np.flatnonzero(depth[:, owner == k].max(axis=1) > 0.0)
            stop[finger_of == k] = s[max(inside[0] - 1, 0), 0] if len(inside) else 1.0
        q = q + stop * (q_closed - q) * moving
    return q


def generate(obj: str = "tomato_soup_can", fps: float = 30.0) -> HandMotion:
    hand = load_manipulator(HAND)
    _, keys, _ = grasp_scene(hand, obj)
    pre, grasp = keys.poses[0], keys.poses[2]
    q_open = keys.q[0]
    geometry = ObjectGeometry.load(obj, np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]))
    q_grasp = close_onto(hand, geometry, grasp, q_open, power_grasp(hand))
    lifted = grasp.copy()
    lifted[2] += LIFT_HEIGHT
    stages = {"hold": None, "approach": (pre, grasp), "close": (q_open, q_grasp), "lift": (grasp, lifted)}
    base, q = [], []
    pose, joints = pre, q_open
    for name, seconds in PHASES:
        s = min_jerk(np.arange(1, int(round(seconds * fps)) + 1) / round(seconds * fps))[:, None]
        if name == "hold":
            base.append(np.repeat(pose[None], len(s), 0))
            q.append(np.repeat(joints[None], len(s), 0))
        elif name == "close":
            base.append(np.repeat(pose[None], len(s), 0))
            q.append(q_open + s * (q_grasp - q_open))
            joints = q_grasp
        else:
            a, b = stages[name]
            base.append(np.concatenate([a[:3] + s * (b[:3] - a[:3]), np.repeat(a[None, 3:], len(s), 0)], axis=1))
            q.append(np.repeat(joints[None], len(s), 0))
            pose = b
    base, q = np.concatenate([pre[None], *base]), np.concatenate([q_open[None], *q])
    local = fk(hand, q.astype(np.float32), device="cpu").anchors.astype(np.float64)
    anchors = np.einsum("tij,tpj->tpi", quat_to_matrix(base[:, 3:]), local) + base[:, None, :3]
    object_pose = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (len(base), 1))
    object_pose[:, 2] = np.maximum(base[:, 2] - grasp[2], 0.0)  # the hand moves only up once it holds the object
    return HandMotion(fps, anchors[:, [3, 7, 11, 15, 19]], base, anchors=anchors, object=obj, object_pose=object_pose)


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
