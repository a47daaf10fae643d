"""Device models of kinematic trees, built once per manipulator and device and cached on the (immutable)
``Manipulator``: the packed arrays the FK kernels read, and point sets attached to frames."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import warp as wp

from pchands_warp.core.device import init_warp
from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import transform_multiply
from pchands_warp.kernels.fk import JOINT_FIXED
from pchands_warp.model.manipulator import Manipulator

BATCH_UNBOUNDED = np.iinfo(np.int32).max  # segment end of a one-manipulator model: every configuration is in it


def _f32(x, dtype, device: str) -> wp.array:
    return wp.array(np.asarray(x, np.float32), dtype=dtype, device=device)


def _i32(x, device: str) -> wp.array:
    return wp.array(np.asarray(x, np.int32), dtype=wp.int32, device=device)


@dataclass(frozen=True, eq=False)
class KinematicsModel:
    """The static arrays of one or more manipulators, concatenated and resident on one device.

    Frame arrays are ``[F]`` over all manipulators' frames (parent indices local to each manipulator);
    ``model_frame_start``/``model_point_start`` ``[M + 1]`` delimit them. Points are each manipulator's 22
    anchors then 9 keypoints (none without anchors).
    """

    manipulators: tuple[Manipulator, ...]
    device: str
    # Model:
    model_frame_start: wp.array  # [M + 1] int
    model_point_start: wp.array  # [M + 1] int
    frame_parent: wp.array  # [F] int
    frame_origin: wp.array  # [F] transform
    joint_type: wp.array  # [F] int
    joint_axis: wp.array  # [F] vec3
    joint_pivot: wp.array  # [F] vec3
    joint_dof: wp.array  # [F] int
    joint_scale: wp.array  # [F] float
    joint_offset: wp.array  # [F] float
    point_frame: wp.array  # [P] int
    point_offset: wp.array  # [P] vec3
    body_frame: tuple[wp.array, ...]  # per manipulator [n_bodies] int
    max_frames: int
    max_points: int
    max_dof: int
    # one segment covering any batch, for one-manipulator launches (no per-call upload):
    whole_batch: tuple[wp.array, wp.array] = field(default=None)

    def inputs(self) -> list[wp.array]:
        return [self.model_frame_start, self.model_point_start, self.frame_parent, self.frame_origin, self.joint_type,
                self.joint_axis, self.joint_pivot, self.joint_dof, self.joint_scale, self.joint_offset,
                self.point_frame, self.point_offset]

    def joint_arrays(self, s: int = 0) -> list[wp.array]:
        """Frame parent and joint arrays of manipulator ``s`` (local indices), as the Jacobian walks read them."""
        m = self.manipulators[s]
        start = sum(x.n_frames for x in self.manipulators[:s])
        sl = slice(start, start + m.n_frames)
        return [self.frame_parent[sl], self.joint_type[sl], self.joint_axis[sl], self.joint_pivot[sl],
                self.joint_dof[sl], self.joint_scale[sl]]


def model_points(m: Manipulator) -> tuple[np.ndarray, np.ndarray]:
    """The FK point list of a manipulator: 22 anchors then 9 keypoints (empty without anchors)."""
    if not m.has_anchors:
        return np.zeros(0, np.int32), np.zeros((0, 3))
    return np.concatenate([m.anchor_frame, m.keypoint_frame]), np.concatenate([m.anchor_offset, m.keypoint_offset])


def _pack(manipulators: tuple[Manipulator, ...], device: str) -> KinematicsModel:
    init_warp()
    frames = np.cumsum([0] + [m.n_frames for m in manipulators])
    points = [model_points(m) for m in manipulators]
    point_start = np.cumsum([0] + [len(p[0]) for p in points])

    def cat(attr):
        return np.concatenate([getattr(m, attr) for m in manipulators])

    origin = np.concatenate([cat("frame_origin_pos"), cat("frame_origin_quat")], axis=1)
    whole = (_i32([0, BATCH_UNBOUNDED], device), _i32([0], device)) if len(manipulators) == 1 else None
    return KinematicsModel(
        manipulators, device,
        model_frame_start=_i32(frames, device), model_point_start=_i32(point_start, device),
        frame_parent=_i32(cat("frame_parent"), device), frame_origin=_f32(origin, wp.transform, device),
        joint_type=_i32(cat("joint_type"), device), joint_axis=_f32(cat("joint_axis"), wp.vec3, device),
        joint_pivot=_f32(cat("joint_pivot"), wp.vec3, device), joint_dof=_i32(cat("joint_dof"), device),
        joint_scale=_f32(cat("joint_scale"), wp.float32, device),
        joint_offset=_f32(cat("joint_offset"), wp.float32, device),
        point_frame=_i32(np.concatenate([p[0] for p in points]), device),
        point_offset=_f32(np.concatenate([p[1] for p in points]).reshape(-1, 3), wp.vec3, device),
        body_frame=tuple(_i32(m.body_frame, device) for m in manipulators),
        max_frames=int(max(m.n_frames for m in manipulators)), max_points=int(np.diff(point_start).max(initial=0)),
        max_dof=int(max(m.dof for m in manipulators)), whole_batch=whole)


def kinematics_model(m: Manipulator, device: str) -> KinematicsModel:
    """The device model of one manipulator (built once per device, cached on the manipulator)."""
    return m.cached(("kinematics", device), lambda: _pack((m,), device))


def combined_model(manipulators: tuple[Manipulator, ...], device: str) -> KinematicsModel:
    """One device model for several manipulators sharing a launch (``fk_many``), cached on the first of them."""
    return manipulators[0].cached(("kinematics", device, manipulators[1:]), lambda: _pack(manipulators, device))


@dataclass
class _MovingTree:
    """The tree of a manipulator's moving joints: for every frame f its nearest moving frame at or above it
    (``anchor_of``, -1 for the root's fixed part) and the fixed transform from there to f (``tail``); for every
    moving frame j the fixed transform from the moving frame above it to j's joint (``pre``) and that frame
    (``above``)."""

    anchor_of: np.ndarray
    tail: list
    pre: list
    above: list
    targets: list  # (frame, offset): every frame, then the FK points


def _moving_tree(m: Manipulator) -> _MovingTree:
    identity = (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    moving = m.joint_type != JOINT_FIXED
    anchor_of = np.full(m.n_frames, -1)
    tail = [identity] * m.n_frames
    pre = [identity] * m.n_frames
    for f in range(m.n_frames):
        parent = m.frame_parent[f]
        up_pos, up_quat = tail[parent] if parent >= 0 else identity
        up_anchor = anchor_of[parent] if parent >= 0 else -1
        step = transform_multiply(up_pos, up_quat, m.frame_origin_pos[f], m.frame_origin_quat[f])
        if moving[f]:
            pre[f], anchor_of[f], tail[f] = step, f, identity
        else:
            anchor_of[f], tail[f] = up_anchor, step
    above = [anchor_of[m.frame_parent[f]] if m.frame_parent[f] >= 0 else -1 for f in range(m.n_frames)]
    point_frame, point_offset = model_points(m)
    targets = [(f, np.zeros(3)) for f in range(m.n_frames)] + list(zip(point_frame, point_offset))
    return _MovingTree(anchor_of, tail, pre, above, targets)


def _target_tail(tree: _MovingTree, frame: int, offset) -> np.ndarray:
    return np.concatenate(transform_multiply(*tree.tail[frame], np.asarray(offset, float), [0.0, 0.0, 0.0, 1.0]))


def _joint_arrays(m: Manipulator, tree: _MovingTree, device: str) -> list:
    return [_f32([np.concatenate(p) for p in tree.pre], wp.transform, device), _i32(m.joint_type, device),
            _f32(m.joint_axis, wp.vec3, device), _f32(m.joint_pivot, wp.vec3, device), _i32(m.joint_dof, device),
            _f32(m.joint_scale, wp.float32, device), _f32(m.joint_offset, wp.float32, device)]


@dataclass(frozen=True, eq=False)
class TwoPassModel:
    """A manipulator's FK in two passes (``forward_kinematics_moving``, ``forward_kinematics_attached``): its
    moving frames, each with the moving frames on its root path, then every other target (fixed frames, FK
    points) with its moving frame and constant tail."""

    moving_frame: wp.array  # [moving] int
    chain_start: wp.array  # [moving + 1] int
    chain_frame: wp.array  # [chain entries] int, top-down
    joint_arrays: list  # joint_pre, type, axis, pivot, dof, scale, offset ([F] each)
    target_id: wp.array  # [attached] int: a frame (< n_frames) or n_frames + point
    target_anchor: wp.array  # [attached] int
    target_tail: wp.array  # [attached] transform
    n_frames: int

    @property
    def n_moving(self) -> int:
        return self.moving_frame.shape[0]

    @property
    def n_attached(self) -> int:
        return self.target_id.shape[0]

    def moving_inputs(self) -> list:
        return [self.moving_frame, self.chain_start, self.chain_frame, *self.joint_arrays]

    def attached_inputs(self) -> list:
        return [self.target_id, self.target_anchor, self.target_tail, self.n_frames]


def _build_two_pass(m: Manipulator, device: str) -> TwoPassModel:
    tree = _moving_tree(m)
    moving = [f for f in range(m.n_frames) if m.joint_type[f] != JOINT_FIXED]
    starts, chains = [0], []
    for f in moving:
        path, j = [], f
        while j >= 0:
            path.append(j)
            j = tree.above[j]
        chains.extend(reversed(path))
        starts.append(len(chains))
    attached = [(t, int(tree.anchor_of[f]), _target_tail(tree, f, offset)) for t, (f, offset) in enumerate(tree.targets)
                if t >= m.n_frames or m.joint_type[f] == JOINT_FIXED]
    ids, anchors, tails = zip(*attached) if attached else ((), (), ())
    return TwoPassModel(_i32(moving, device), _i32(starts, device), _i32(chains if chains else [0], device),
                        _joint_arrays(m, tree, device), _i32(ids, device), _i32(anchors, device),
                        _f32(np.reshape(tails, (-1, 7)), wp.transform, device), m.n_frames)


def two_pass_model(m: Manipulator, device: str) -> TwoPassModel:
    return m.cached(("two-pass", device), lambda: _build_two_pass(m, device))


@dataclass(frozen=True, eq=False)
class PointSet:
    """Points fixed in a manipulator's frames: ``frame [P]`` (frame indices) and ``offset [P, 3]`` (metres, in
    that frame). FK places them with the bodies (``fk(m, q, points=...)``)."""

    frame: np.ndarray
    offset: np.ndarray
    _device: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        frame = np.ascontiguousarray(self.frame, dtype=np.int32).reshape(-1)
        offset = np.ascontiguousarray(self.offset, dtype=np.float64).reshape(-1, 3)
        if len(frame) != len(offset):
            raise InputError(f"PointSet: frame [{len(frame)}] and offset [{len(offset)}, 3] must have the same length")
        for name, value in (("frame", frame), ("offset", offset)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    def __len__(self) -> int:
        return len(self.frame)

    def on(self, device: str) -> tuple[wp.array, wp.array]:
        """(frame, offset) Warp arrays on ``device`` (uploaded once)."""
        if device not in self._device:
            self._device[device] = (_i32(self.frame, device), _f32(self.offset, wp.vec3, device))
        return self._device[device]

    @classmethod
    def named(cls, m: Manipulator, points: str) -> PointSet:
        """A named point set of ``m``: "anchors", "keypoints" or "bodies" (cached on the manipulator)."""
        def build():
            if points == "bodies":
                return cls(m.body_frame, np.zeros((m.n_bodies, 3)))
            if not m.has_anchors:
                raise InputError(f"manipulator '{m.name}' has no anchors, so no {points}")
            return cls(m.anchor_frame, m.anchor_offset) if points == "anchors" else cls(m.keypoint_frame,
                                                                                          m.keypoint_offset)

        if points not in ("anchors", "keypoints", "bodies"):
            raise InputError(f"points must be 'anchors', 'keypoints' or 'bodies', got '{points}'")
        return m.cached(("points", points), build)

