"""Kinematic retargeting of a hand motion onto a manipulator: the point-space method of the Zero-shot dexterity report
and the IK baseline.

Both place the manipulator's end-effector frame on the motion's wrist frame (its four wrist points coincide with
the human's: both are the same construction on frames of one convention), then solve the fingers by batched
damped least squares (``kinematics.solve_points``) in that frame:

- ``points`` (Zero-shot dexterity report §0.2): every human fingertip goes through its finger's rigid ICP map
  (``pointspace``) into the robot's reachable space first (eq. 3);
- ``ik`` (the report's naive IK baseline): the human fingertips are the targets as they are.

When the motion's hand is the manipulator itself (self-retargeting: ``human``, by default the motion file's
``hand`` field, is the manipulator) and the motion has anchors, each finger's three phalanx anchors join the
fingertip as targets, weighted ``posture_weight``: they choose among the postures that reach a fingertip, which is
what makes a redundant finger (4 joints, 3 coordinates) recover its own motion. Through another hand's fingertip
map they only pull the fingertips off their targets (Allegro from the human hand: 0 -> 22 mm mean at the thumb), so
they are left out there by default.

The first frame is solved from 16 starts at once (the best is kept: wide joint ranges have several basins), then
the frames follow in chunks of 8, each chunk one batch warm-started from the chunk before: a warm start frame to
frame keeps each finger in one basin (one batch from frame 0 puts LEAP's thumb in the wrong one mid-motion), and
chunks keep the launches few. Inside a chunk a weak pull towards the warm start (``CHUNK_PRIOR``) keeps a redundant
finger from sliding along its null space into another basin (the Allegro thumb did, 26 mm off for the rest of the
motion). Last, one batch over all frames re-solves each frame with a pull towards the trajectory low-passed over
time (a Gaussian of ``SMOOTH_FRAMES`` frames, ``SMOOTH_PRIOR``): among the postures that reach the targets it picks
the one nearest its neighbours', which takes out the steps at chunk boundaries (RMS jerk of the looped
demonstration on Allegro, point space: 1,415 -> 16 rad/s^3, fingertips 9.7 -> 5.5 mm from their targets). With
the phalanx anchors as targets (self-retargeting) the null space is the anchors' to fix, and neither pull runs.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.io.library import as_manipulator
from pchands_warp.kinematics.ik import solve_points
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.retarget.motion import HandMotion, source_hand
from pchands_warp.retarget.options import METHODS, RetargetOptions
from pchands_warp.retarget.pointspace import FingerMaps, finger_maps_many

POSTURE_WEIGHT = 0.1
ITERATIONS = 60
WARM_ITERATIONS = 20  # per chunk after the first, which starts near its solution
CHUNK = 8
DAMPING = 0.003  # rad-scale damping of the DLS steps: 0.01 stalls on joints the anchors barely see
STARTS = 16
CHUNK_PRIOR = 1e-5  # pull towards a chunk's warm start (rad^-2 relative to the metre-scale point residuals)
SMOOTH_FRAMES = 2.0  # standard deviation of the temporal low-pass the last pass is pulled towards (frames)
SMOOTH_PRIOR = 1e-3
SMOOTH_ITERATIONS = 10
FINGER_ANCHORS = np.array([[f - 3, f - 2, f - 1, f] for f in FINGERTIPS])  # [5, 4]: phalanges then tip


@dataclass
class Retargeted:
    """A kinematic trajectory of ``manipulator``: ``q [T, dof]`` (joint_names order), ``base_pose [T, 7]`` (root
    body, world), the fingertip targets ``[T, 5, 3]`` (world) and each fingertip's distance from its target
    ``error [T, 5]`` (m)."""

    manipulator: Manipulator
    method: str
    q: np.ndarray
    base_pose: np.ndarray
    targets: np.ndarray
    error: np.ndarray
    maps: FingerMaps | None
    seconds: float


def finger_points(m: Manipulator, posture: bool) -> PointSet:
    """The IK point set: the five fingertip anchors, then (``posture``) the 15 phalanx anchors, finger by finger."""
    index = list(FINGERTIPS) + ([int(a) for a in FINGER_ANCHORS[:, :3].ravel()] if posture else [])
    return PointSet(m.anchor_frame[index], m.anchor_offset[index])


def wrist_targets(motion: HandMotion) -> tuple[np.ndarray, np.ndarray | None]:
    """The motion's fingertips ``[T, 5, 3]`` and (anchor motions) phalanx anchors ``[T, 5, 3, 3]`` in its wrist
    frame."""
    tips = motion.to_wrist(motion.fingertips)
    if motion.anchors is None:
        return tips, None
    phalanges = motion.to_wrist(motion.anchors[:, FINGER_ANCHORS[:, :3].ravel()])
    return tips, phalanges.reshape(len(motion), 5, 3, 3)


def first_frame(m: Manipulator, points: PointSet, targets: np.ndarray, weights: np.ndarray, iterations: int,
                starts: int, device) -> np.ndarray:
    """The first frame's solution ``[dof]``: the best of ``starts`` solves (the middle of the limits and seeded
    uniform samples) in one batch, since wide joint ranges (LEAP's ±120°) have more than one basin."""
    q0 = np.concatenate([np.clip(0.5 * (m.lower + m.upper), m.lower, m.upper)[None], m.sample(starts - 1, seed=0)])
    r = solve_points(m, points, np.repeat(targets[:1], starts, axis=0), weights, q0=q0, iterations=iterations,
                     damping=DAMPING, device=device)
    return r.q[int(np.argmin((r.error ** 2 * weights).sum(axis=1)))]


def solve_chunks(m: Manipulator, points: PointSet, targets: np.ndarray, weights: np.ndarray,
                 iterations: int = ITERATIONS, chunk: int = CHUNK, steer_null_space: bool = True,
                 device=None) -> np.ndarray:
    """``q [T, dof]``: frame 0 from several starts, then the frames in chunks of ``chunk``, each chunk one batch
    warm-started from the last solution of the chunk before (``chunk=1``: frame by frame, as dex-retargeting;
    ``chunk=T``: one batch). ``steer_null_space``: each chunk pulled towards its warm start, then the temporal
    smoothing pass (``smooth_trajectory``), as the module docstring says; off where other targets fix the null
    space."""
    if chunk < 1:
        raise InputError(f"must be >= 1, got {chunk}", parameter="chunk")
    previous = first_frame(m, points, targets, weights, iterations, STARTS, device)
    rows = []
    for lo in range(0, len(targets), chunk):
        q = solve_points(m, points, targets[lo:lo + chunk], weights, q0=previous,
                         iterations=iterations if lo == 0 else WARM_ITERATIONS, damping=DAMPING,
                         prior_weight=CHUNK_PRIOR if lo and steer_null_space else 0.0, device=device).q
        rows.append(q)
        previous = q[-1]
    q = np.concatenate(rows)
    return smooth_trajectory(m, points, targets, weights, q, device=device) if steer_null_space else q


def smooth_trajectory(m: Manipulator, points: PointSet, targets: np.ndarray, weights: np.ndarray, q: np.ndarray,
                      smooth_frames: float = SMOOTH_FRAMES, device=None) -> np.ndarray:
    """Every frame of ``q [T, dof]`` re-solved in one batch from itself, pulled towards the trajectory low-passed
    by a Gaussian of ``smooth_frames`` frames (module docstring); ``smooth_frames=0`` returns ``q`` unchanged."""
    if not (np.isfinite(smooth_frames) and smooth_frames >= 0.0):
        raise InputError(f"expected a finite number of frames >= 0, got {smooth_frames}",
                         parameter="smooth_frames")
    if smooth_frames == 0.0 or len(q) < 3:
        return q
    from scipy.ndimage import gaussian_filter1d

    reference = gaussian_filter1d(q, smooth_frames, axis=0, mode="nearest")
    return solve_points(m, points, targets, weights, q0=q, iterations=SMOOTH_ITERATIONS, damping=DAMPING,
                        prior=reference, prior_weight=SMOOTH_PRIOR, device=device).q


def retarget(motion: HandMotion, manipulator, method: str = RetargetOptions.method, maps: FingerMaps | None = None,
             human: Manipulator | str | None = None, posture_weight: float | None = None,
             iterations: int = ITERATIONS, chunk: int = CHUNK, device: str | None = None) -> Retargeted:
    """The kinematic trajectory of ``manipulator`` for ``motion`` by ``method`` (module docstring); ``maps``
    defaults to the ICP maps from ``human``, the hand that made the motion (a hand model, or the robot itself for
    self-retargeting; default: the motion's ``hand`` field, else ``human_hand_right``, warned as
    ``motion.source_hand`` says); ``posture_weight`` defaults to 0.1 when ``human`` is the manipulator, else 0."""
    if method not in METHODS:
        raise InputError(f"expected one of {', '.join(METHODS)}, got '{method}'", parameter="method")
    m = as_manipulator(manipulator)
    if not m.has_anchors:
        raise InputError(f"{m.name}: retargeting needs the 22 anchors (fingertips and phalanges)")
    start = time.perf_counter()
    human, notice = source_hand(motion, human)
    if notice is not None:
        warnings.warn(notice, stacklevel=2)
    human = as_manipulator(human)
    if method == "points" and maps is None:
        maps = finger_maps_many([m], human, device=device)[0]
    if posture_weight is None:
        posture_weight = POSTURE_WEIGHT if human.name == m.name else 0.0
    tips, phalanges = wrist_targets(motion)
    if method == "points":
        tips = maps.apply(tips)
        phalanges = maps.apply(phalanges) if phalanges is not None else None
    posture = phalanges is not None and posture_weight > 0
    targets = np.concatenate([tips, phalanges.reshape(len(motion), 15, 3)], axis=1) if posture else tips
    weights = np.concatenate([np.ones(5), np.full(15, posture_weight)]) if posture else np.ones(5)
    q = solve_chunks(m, finger_points(m, posture), targets, weights, iterations, chunk, not posture, device)
    world = motion.from_wrist(tips)
    error = np.linalg.norm(fingertips_world(m, q, motion.wrist_pose, device) - world, axis=-1)
    return Retargeted(m, method, q, motion.wrist_pose.copy(), world, error, maps if method == "points" else None,
                      time.perf_counter() - start)


def fingertips_world(m: Manipulator, q: np.ndarray, base_pose: np.ndarray, device: str | None = None) -> np.ndarray:
    """Fingertip anchors ``[T, 5, 3]`` in the world for joints ``q [T, dof]`` and root poses ``[T, 7]``."""
    from pchands_warp.core.transforms import quat_to_matrix
    from pchands_warp.kinematics.fk import fk

    local = fk(m, np.asarray(q, np.float32), device=device).anchors[:, list(FINGERTIPS)].astype(np.float64)
    return np.einsum("tij,tpj->tpi", quat_to_matrix(base_pose[:, 3:]), local) + base_pose[:, None, :3]
