"""Trajectories: joint position targets and base poses over time, as a documented ``.npz``.

File layout (``pchands sim --trajectory FILE``)::

    time           [T]        seconds, strictly increasing, time[0] >= 0
    joint_targets  [T, dof]   radians / metres, in the manipulator's ``joint_names`` order
    base_poses     [T, 7]     world position (x, y, z) and quaternion (x, y, z, w) of the manipulator's root body

Targets outside the joint limits are clamped to them with a warning (a PD target past a limit only presses
the joint into its limit stop, so clamping keeps the intent); NaN or infinite values are refused.
Between samples targets are linearly interpolated (quaternions by normalised lerp on the shorter arc).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import TrajectoryError
from pchands_warp.core.limits import check_sim_time
from pchands_warp.core.transforms import quat_conjugate, quat_multiply, quat_rotate, quat_to_matrix
from pchands_warp.io.files import save_npz_atomically
from pchands_warp.model.manipulator import Manipulator

FIELDS = ("time", "joint_targets", "base_poses")


@dataclass
class Trajectory:
    time: np.ndarray  # [T]
    joint_targets: np.ndarray  # [T, dof]
    base_poses: np.ndarray  # [T, 7]

    @property
    def duration(self) -> float:
        return float(self.time[-1])

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint targets ``[dof]`` and base pose ``[7]`` at time ``t`` (held constant outside the samples)."""
        k = int(np.clip(np.searchsorted(self.time, t, side="right") - 1, 0, len(self.time) - 1))
        if k == len(self.time) - 1 or t <= self.time[0]:
            k2, w = k, 0.0
        else:
            k2, w = k + 1, (t - self.time[k]) / (self.time[k + 1] - self.time[k])
        q = (1 - w) * self.joint_targets[k] + w * self.joint_targets[k2]
        qa, qb = self.base_poses[k, 3:], self.base_poses[k2, 3:]
        qb = qb if np.dot(qa, qb) >= 0 else -qb
        rot = (1 - w) * qa + w * qb
        pose = np.concatenate([(1 - w) * self.base_poses[k, :3] + w * self.base_poses[k2, :3],
                               rot / np.linalg.norm(rot)])
        return q, pose

    def save(self, path) -> Path:
        return save_npz_atomically(path, time=self.time, joint_targets=self.joint_targets, base_poses=self.base_poses)


def validate(manipulator: Manipulator, time, joint_targets, base_poses, where: str = "trajectory") -> Trajectory:
    """Check shapes and values (see the module docstring) and return a clean float64 ``Trajectory``."""
    time = np.asarray(time, dtype=np.float64)
    joint_targets = np.asarray(joint_targets, dtype=np.float64)
    base_poses = np.asarray(base_poses, dtype=np.float64)
    if time.ndim != 1 or len(time) == 0:
        raise TrajectoryError(f"{where}: 'time' must have shape [T] with T >= 1, got {time.shape}")
    n, dof = len(time), manipulator.dof
    if joint_targets.shape != (n, dof):
        raise TrajectoryError(f"{where}: 'joint_targets' must have shape [T, dof] = [{n}, {dof}] "
                              f"({manipulator.name}), got {list(joint_targets.shape)}")
    if base_poses.shape != (n, 7):
        raise TrajectoryError(f"{where}: 'base_poses' must have shape [T, 7] = [{n}, 7], got {list(base_poses.shape)}")
    for name, value in zip(FIELDS, (time, joint_targets, base_poses)):
        bad = ~np.isfinite(value)
        if bad.any():
            raise TrajectoryError(f"{where}: '{name}' holds NaN or infinite values (first at index "
                                  f"{tuple(int(i) for i in np.argwhere(bad)[0])})")
    if time[0] < 0 or np.any(np.diff(time) <= 0):
        raise TrajectoryError(f"{where}: 'time' must start at >= 0 and increase strictly")
    check_sim_time(float(time[-1]), f"{where}: 'time'")
    norms = np.linalg.norm(base_poses[:, 3:], axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise TrajectoryError(f"{where}: 'base_poses' quaternions (columns 3:7, x y z w) must have unit norm "
                              f"(row {int(np.argmax(np.abs(norms - 1.0)))} has norm {norms.max():.4f})")
    clamped = np.clip(joint_targets, manipulator.lower, manipulator.upper)
    outside = np.any(np.abs(clamped - joint_targets) > 1e-9, axis=0)
    if outside.any():
        names = [manipulator.joint_names[d] for d in np.flatnonzero(outside)]
        warnings.warn(f"{where}: 'joint_targets' outside the limits of {manipulator.name} were clamped "
                      f"(joints: {', '.join(names)})", stacklevel=2)
    base_poses = base_poses.copy()
    base_poses[:, 3:] /= norms[:, None]
    return Trajectory(time, clamped, base_poses)


BASE_START_TOLERANCE = (0.05, np.deg2rad(20.0))  # m, rad: farther than this from the scene's base is warned


def check_base_start(trajectory: Trajectory, base0: np.ndarray, where: str) -> None:
    """Warn when the trajectory's first base pose is far from the scene's base pose ``base0 [7]``: the base
    drives pull the hand there in the first control tick, through whatever lies between."""
    distance = float(np.linalg.norm(trajectory.base_poses[0, :3] - base0[:3]))
    angle = float(2.0 * np.arccos(np.clip(abs(np.dot(trajectory.base_poses[0, 3:], base0[3:])), 0.0, 1.0)))
    if distance > BASE_START_TOLERANCE[0] or angle > BASE_START_TOLERANCE[1]:
        warnings.warn(f"{where}: 'base_poses' starts {distance:.3f} m and {np.rad2deg(angle):.0f} degrees from the "
                      "scene's base pose; the base drives will pull the hand there in the first control tick",
                      stacklevel=3)


def load_trajectory(path, manipulator: Manipulator, base0=None) -> Trajectory:
    """Read and validate a trajectory ``.npz`` for ``manipulator`` (and warn if it starts far from ``base0``)."""
    path = Path(path)
    if not path.is_file():
        raise TrajectoryError(f"{path}: no such trajectory file")
    try:
        data = np.load(path, allow_pickle=False)
        with data:
            missing = [f for f in FIELDS if f not in data.files]
            if missing:
                raise TrajectoryError(f"{path}: missing field(s) {', '.join(missing)} (expected {', '.join(FIELDS)})")
            fields = {f: data[f] for f in FIELDS}
    except TrajectoryError:
        raise
    except Exception as err:  # numpy raises OSError, ValueError, BadZipFile, EOFError on damaged files
        raise TrajectoryError(f"{path}: not a readable .npz ({type(err).__name__}: {err})") from err
    for name, value in fields.items():
        if not np.issubdtype(value.dtype, np.number):
            raise TrajectoryError(f"{path}: '{name}' must hold numbers, got {value.dtype}")
    trajectory = validate(manipulator, fields["time"], fields["joint_targets"], fields["base_poses"], where=str(path))
    if base0 is not None:
        check_base_start(trajectory, np.asarray(base0, dtype=np.float64), str(path))
    return trajectory


def euler_xyz(q: np.ndarray) -> np.ndarray:
    """Intrinsic X-Y-Z angles ``[..., 3]`` of quaternions ``[..., 4]``: R = Rx(a) Ry(b) Rz(c)."""
    r = quat_to_matrix(q)
    b = np.arcsin(np.clip(r[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-r[..., 1, 2], r[..., 2, 2])
    c = np.arctan2(-r[..., 0, 1], r[..., 0, 0])
    return np.stack([a, b, c], axis=-1)


def base_coordinates(base_poses: np.ndarray, base0: np.ndarray) -> np.ndarray:
    """Coordinates ``[..., 6]`` of the scene's base joint for world base poses ``[..., 7]``.

    The joint's frame 0 is the initial base pose ``base0 [7]``: translations along its axes, then rotations
    about X, Y, Z (intrinsic) of the relative rotation.
    """
    p0, r0 = base0[:3], base0[3:]
    inv = quat_conjugate(r0)
    trans = quat_rotate(np.broadcast_to(inv, base_poses[..., 3:].shape), base_poses[..., :3] - p0)
    rel = quat_multiply(np.broadcast_to(inv, base_poses[..., 3:].shape), base_poses[..., 3:])
    return np.concatenate([trans, euler_xyz(rel)], axis=-1)


def hold(manipulator: Manipulator, base_pose, q, duration: float) -> Trajectory:
    """A trajectory that holds one configuration ``q [dof]`` at one base pose ``[7]`` for ``duration`` seconds."""
    return validate(manipulator, [0.0, duration], np.stack([q, q]), np.stack([base_pose, base_pose]))
