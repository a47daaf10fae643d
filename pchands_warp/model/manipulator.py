"""The manipulator data model: one kinematic tree, loaded once, taken by FK, export and everything after.

A ``Manipulator`` is immutable (its arrays are read-only, a change makes a new object through
``dataclasses.replace``), so device models cached on it can never go stale.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from pchands_warp.core.errors import InputError, ManipulatorFileError
from pchands_warp.core.transforms import quat_rotate
from pchands_warp.kernels.fk import JOINT_FIXED, JOINT_PRISMATIC, JOINT_REVOLUTE
from pchands_warp.model import sampling
from pchands_warp.model.anchors import ANCHOR_NAMES, FINGERTIPS, WRIST_AXIS_LENGTH
from pchands_warp.model.options import SampleOptions

JOINT_TYPES = {"revolute": JOINT_REVOLUTE, "prismatic": JOINT_PRISMATIC}
IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


def _frozen(value):
    """A read-only copy of an array field, a tuple of a list field; other values as they are."""
    if isinstance(value, np.ndarray):
        value = value.copy()
        value.setflags(write=False)
        return value
    if isinstance(value, list):
        return tuple(value)
    return value


class _Immutable:
    """Frozen dataclass base: array fields become read-only copies and list fields tuples."""

    def __post_init__(self):
        for f in fields(self):
            if not f.name.startswith("_"):
                object.__setattr__(self, f.name, _frozen(getattr(self, f.name)))


@dataclass(frozen=True, eq=False)
class CollisionShape(_Immutable):
    """Collision geometry of one body, posed in that body's frame.

    ``kind`` is "mesh" (``vertices [V, 3]``, ``faces [F, 3]``, or a ``mesh_path`` not yet read),
    "box" (``size`` = full extents), "sphere" (``size[0]`` = radius) or "cylinder" (radius, length along z).
    """

    body: str
    kind: str
    pos: np.ndarray
    quat: np.ndarray
    size: np.ndarray = field(default_factory=lambda: np.ones(3))
    mesh_path: str | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


@dataclass
class Motion:
    """One single-DoF joint motion, in the coordinates of the frame it moves (a loader's intermediate)."""

    name: str
    kind: str  # "revolute" | "prismatic"
    axis: np.ndarray
    pivot: np.ndarray
    lower: float
    upper: float
    mimic: tuple[str, float, float] | None = None  # (leader joint, multiplier, offset)
    offset: float = 0.0  # joint coordinate = q + offset for a leader (MJCF: -ref)


@dataclass
class Link:
    """A body as a file describes it: its pose relative to its parent at q = 0 and the motions between them."""

    name: str
    parent: str | None
    joint_name: str
    origin_pos: np.ndarray
    origin_quat: np.ndarray
    motions: list[Motion] = field(default_factory=list)
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass(frozen=True, eq=False)
class Manipulator(_Immutable):
    """A kinematic tree of frames in topological order, with its bodies, joints, anchors and keypoints.

    Frame ``f`` at configuration ``q [dof]`` is ``X_parent * origin_f * J_f(scale_f * q[dof_f] + offset_f)``
    (see ``kernels/fk.py``). Every body is one frame; an MJCF body with k > 1 joints owns k frames.
    Anchors and keypoints are points fixed in frames: ``anchor_frame [22]``, ``anchor_offset [22, 3]``.
    """

    name: str
    source: str
    frame_names: tuple[str, ...]
    frame_parent: np.ndarray
    frame_origin_pos: np.ndarray
    frame_origin_quat: np.ndarray
    frame_joint_name: tuple[str, ...]
    joint_type: np.ndarray
    joint_axis: np.ndarray
    joint_pivot: np.ndarray
    joint_dof: np.ndarray
    joint_scale: np.ndarray
    joint_offset: np.ndarray
    body_names: tuple[str, ...]
    body_frame: np.ndarray
    body_mass: np.ndarray
    body_com: np.ndarray
    body_inertia: np.ndarray
    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    eef_body: str
    anchor_frame: np.ndarray | None = None
    anchor_offset: np.ndarray | None = None
    collision_shapes: tuple[CollisionShape, ...] = ()
    _device_models: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # a copy starts empty

    def cached(self, key, build):
        """``build()`` once per ``key`` (device models of this manipulator: safe, as it never changes)."""
        if key not in self._device_models:
            self._device_models[key] = build()
        return self._device_models[key]

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def n_bodies(self) -> int:
        return len(self.body_names)

    @property
    def n_frames(self) -> int:
        return len(self.frame_names)

    @property
    def has_anchors(self) -> bool:
        return self.anchor_frame is not None

    def body_index(self, name: str) -> int:
        try:
            return self.body_names.index(name)
        except ValueError:
            raise KeyError(f"manipulator '{self.name}' has no body '{name}'") from None

    @property
    def dof_frame(self) -> np.ndarray:
        """For each independent joint, the frame it moves directly (its leader, not a mimic follower)."""
        names = np.asarray(self.frame_joint_name)
        return np.array([int(np.flatnonzero(names == j)[0]) for j in self.joint_names], dtype=np.int32)

    @property
    def keypoint_frame(self) -> np.ndarray | None:
        """9 keypoints: the 5 fingertip anchors, then the wrist origin and one point on each wrist axis."""
        if not self.has_anchors:
            return None
        wrist = self.body_frame[self.body_index(self.eef_body)]
        return np.concatenate([self.anchor_frame[list(FINGERTIPS)], np.full(4, wrist)]).astype(np.int32)

    @property
    def keypoint_offset(self) -> np.ndarray | None:
        if not self.has_anchors:
            return None
        wrist = np.vstack([np.zeros(3), WRIST_AXIS_LENGTH * np.eye(3)])
        return np.concatenate([self.anchor_offset[list(FINGERTIPS)], wrist])

    def rigid_point(self, frame: int, offset: np.ndarray) -> tuple[int, np.ndarray]:
        """The same point expressed in the nearest frame at or above ``frame`` that a joint moves (or the root)."""
        offset = np.asarray(offset, dtype=np.float64)
        while self.joint_type[frame] == JOINT_FIXED and self.frame_parent[frame] >= 0:
            offset = self.frame_origin_pos[frame] + quat_rotate(self.frame_origin_quat[frame], offset)
            frame = int(self.frame_parent[frame])
        return int(frame), offset

    @property
    def n_fingers(self) -> int:
        """Distinct fingertips: grippers repeat anchors across merged fingers (Puang et al. 2025, anchor schema)."""
        if not self.has_anchors:
            return 0
        tips = set()
        for i in FINGERTIPS:
            frame, offset = self.rigid_point(int(self.anchor_frame[i]), self.anchor_offset[i])
            tips.add((frame, tuple(np.round(offset, 4))))
        return len(tips)

    @property
    def clipped_zero(self) -> np.ndarray:
        """q = 0 clipped to the joint limits (the rest pose stages are written at)."""
        return np.clip(np.zeros(self.dof), self.lower, self.upper)

    def with_anchors(self, anchors: dict[str, tuple[str, np.ndarray]]) -> Manipulator:
        """A copy whose 22 anchors are ``{"A_00": (body name, offset [3] in that body's frame), …}``."""
        missing = [a for a in ANCHOR_NAMES if a not in anchors]
        if missing:
            raise InputError(f"with_anchors: missing {missing} (a manipulator has all 22 anchors or none)")
        frames = []
        for a in ANCHOR_NAMES:
            body, offset = anchors[a]
            offset = np.asarray(offset, dtype=np.float64)
            if offset.shape != (3,) or not np.all(np.isfinite(offset)):
                raise InputError(f"with_anchors: {a} offset must be 3 finite numbers, got {offset.tolist()}")
            frames.append(self.body_frame[self.body_index(body)])
        offsets = np.array([np.asarray(anchors[a][1], dtype=np.float64) for a in ANCHOR_NAMES])
        return replace(self, anchor_frame=np.array(frames, dtype=np.int32), anchor_offset=offsets)

    def sample(self, n: int, seed: int = SampleOptions.seed, method: str = SampleOptions.method,
               oversample: int = 4) -> np.ndarray:
        """Configurations ``[n, dof]`` within the joint limits.

        ``method="uniform"`` draws uniformly; ``method="fps"`` draws ``oversample * n`` uniform candidates
        and keeps ``n`` of them by farthest-point sampling in limit-normalised joint space (PCHands data).
        """
        if not isinstance(n, (int, np.integer)) or n < 0:
            raise InputError(f"sample: n must be a non-negative integer, got {n!r}")
        span = self.upper - self.lower
        unbounded = [self.joint_names[i] for i in np.flatnonzero(~np.isfinite(span))]
        if unbounded:
            raise InputError(f"manipulator '{self.name}': joints {unbounded} have no finite limits to sample within")
        rng = np.random.default_rng(seed)
        if method == "uniform":
            return self.lower + rng.random((n, self.dof)) * span
        if method == "fps":
            unit = rng.random((max(n, oversample * n), self.dof))
            keep = sampling.farthest_point_indices(unit, n, start=int(rng.integers(len(unit))) if len(unit) else 0)
            return self.lower + unit[keep] * span
        raise InputError(f"sample: method must be 'uniform' or 'fps', got '{method}'")


def _link_index(source: str, links: list[Link]) -> tuple[dict[str, Link], dict[str | None, list[Link]]]:
    """Links by name and children by parent name; duplicate links and dangling parents are errors."""
    by_name: dict[str, Link] = {}
    for link in links:
        if link.name in by_name:
            raise ManipulatorFileError(source, f"link '{link.name}'", "defined twice")
        by_name[link.name] = link
    children: dict[str | None, list[Link]] = {}
    for link in links:
        if link.parent is not None and link.parent not in by_name:
            raise ManipulatorFileError(source, f"joint '{link.joint_name}'",
                                       f"parent link '{link.parent}' does not exist")
        children.setdefault(link.parent, []).append(link)
    return by_name, children


def _topological_order(source: str, by_name, children, root: str | None) -> list[Link]:
    """The subtree of ``root`` (default: the one parentless link, which must then reach every link), parents
    before children."""
    whole_file = root is None
    if root is None:
        roots = children.get(None, [])
        if len(roots) != 1:
            raise ManipulatorFileError(source, "kinematic tree",
                                       f"needs exactly one root link, found {[r.name for r in roots]}")
        root = roots[0].name
    elif root not in by_name:
        raise ManipulatorFileError(source, f"root link '{root}'", "does not exist")
    order: list[Link] = []
    stack = [by_name[root]]
    seen: set[str] = set()
    while stack:
        link = stack.pop()
        if link.name in seen:
            raise ManipulatorFileError(source, f"link '{link.name}'", "is part of a cycle")
        seen.add(link.name)
        order.append(link)
        stack.extend(reversed(children.get(link.name, [])))
    unreached = [name for name in by_name if name not in seen]
    if whole_file and unreached:
        raise ManipulatorFileError(source, "kinematic tree", f"links {unreached[:8]} are not connected to the root "
                                   f"'{root}' (a cycle of joints?)")
    return order


class _MimicResolver:
    """Maps each motion to (independent dof, scale, offset), following mimic chains to their leader."""

    def __init__(self, source: str, order: list[Link], joint_order: list[str]):
        self.source = source
        self.motions = {m.name: m for link in order[1:] for m in link.motions}
        self.independent = [j for j in joint_order if j in self.motions and self.motions[j].mimic is None]
        self.dof_of = {j: i for i, j in enumerate(self.independent)}

    def __call__(self, motion: Motion) -> tuple[int, float, float]:
        scale, offset, hops = 1.0, 0.0, 0
        while motion.mimic is not None:
            leader, mult, off = motion.mimic
            if leader not in self.motions:
                raise ManipulatorFileError(self.source, f"joint '{motion.name}'",
                                           f"mimics '{leader}', which is not a moving joint of this tree")
            scale, offset = scale * mult, scale * off + offset
            motion, hops = self.motions[leader], hops + 1
            if hops > len(self.motions):
                raise ManipulatorFileError(self.source, f"joint '{motion.name}'", "mimic chain is circular")
        return self.dof_of[motion.name], scale, offset + scale * motion.offset


@dataclass
class _FrameTable:
    """Per-frame columns of the tree as ``build_manipulator`` fills them."""

    names: list = field(default_factory=list)
    parent: list = field(default_factory=list)
    origin_pos: list = field(default_factory=list)
    origin_quat: list = field(default_factory=list)
    joint_name: list = field(default_factory=list)
    joint_type: list = field(default_factory=list)
    axis: list = field(default_factory=list)
    pivot: list = field(default_factory=list)
    dof: list = field(default_factory=list)
    scale: list = field(default_factory=list)
    offset: list = field(default_factory=list)

    def add(self, name, parent, pos, quat, joint_name, joint_type, axis, pivot, dof, scale, offset) -> None:
        for column, value in zip((self.names, self.parent, self.origin_pos, self.origin_quat, self.joint_name,
                                  self.joint_type, self.axis, self.pivot, self.dof, self.scale, self.offset),
                                 (name, parent, pos, quat, joint_name, joint_type, axis, pivot, dof, scale, offset)):
            column.append(value)


def _frames(source: str, order: list[Link], resolve: _MimicResolver) -> tuple[_FrameTable, dict[str, int]]:
    """One frame per fixed link, one per motion of a moving link (its last frame is the body's)."""
    table, body_frame = _FrameTable(), {}
    root = order[0].name
    for link in order:
        is_root = link.name == root
        steps = [None] if is_root or not link.motions else link.motions
        for k, motion in enumerate(steps):
            first = k == 0 and not is_root
            parent = body_frame[link.parent] if first else (len(table.names) - 1 if k > 0 else -1)
            pos, quat = (link.origin_pos, link.origin_quat) if first else (np.zeros(3), np.array(IDENTITY_QUAT))
            name = link.name if k == len(steps) - 1 else f"{link.name}/{motion.name}"
            if motion is None:
                table.add(name, parent, pos, quat, "" if is_root else link.joint_name, JOINT_FIXED,
                          np.array([1.0, 0.0, 0.0]), np.zeros(3), -1, 0.0, 0.0)
                continue
            axis = np.asarray(motion.axis, dtype=np.float64)
            norm = np.linalg.norm(axis)
            if not norm > 0.0:
                raise ManipulatorFileError(source, f"joint '{motion.name}'", f"axis {axis.tolist()} has no direction")
            d, s, o = resolve(motion)
            table.add(name, parent, pos, quat, motion.name, JOINT_TYPES[motion.kind], axis / norm,
                      np.asarray(motion.pivot, float), d, s, o)
        body_frame[link.name] = len(table.names) - 1
    return table, body_frame


def _anchor_arrays(source: str, anchors, body_frame: dict[str, int]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(anchor_frame [22], anchor_offset [22, 3]) from {anchor name: (body, offset)}; links A_00 … A_21 by default."""
    if anchors is None and all(a in body_frame for a in ANCHOR_NAMES):
        anchors = {a: (a, np.zeros(3)) for a in ANCHOR_NAMES}
    if not anchors:
        return None, None
    missing = [a for a in ANCHOR_NAMES if a not in anchors]
    if missing:
        raise ManipulatorFileError(source, "anchors", f"missing {missing} (a manipulator has all 22 anchors or none)")
    for a in ANCHOR_NAMES:
        if anchors[a][0] not in body_frame:
            raise ManipulatorFileError(source, f"anchor '{a}'", f"body '{anchors[a][0]}' is not in the tree")
    return (np.array([body_frame[anchors[a][0]] for a in ANCHOR_NAMES], dtype=np.int32),
            np.array([np.asarray(anchors[a][1], float) for a in ANCHOR_NAMES]))


def build_manipulator(
    name: str,
    source: str,
    links: list[Link],
    joint_order: list[str],
    root: str | None = None,
    eef_body: str | None = None,
    anchors: dict[str, tuple[str, np.ndarray]] | None = None,
    collision_shapes: list[CollisionShape] | None = None,
) -> Manipulator:
    """Assemble a Manipulator from a file's links.

    ``joint_order`` lists the moving joints in file order (the order of ``joint_names``). ``root`` keeps only
    the subtree of that link. ``anchors`` maps anchor names to (body, offset); by default links named
    ``A_00`` … ``A_21`` are the anchors.
    """
    by_name, children = _link_index(source, links)
    order = _topological_order(source, by_name, children, root)
    resolve = _MimicResolver(source, order, joint_order)
    table, body_frame = _frames(source, order, resolve)
    anchor_frame, anchor_offset = _anchor_arrays(source, anchors, body_frame)
    body_names = [link.name for link in order]
    eef = eef_body if eef_body in body_frame else ("eef_link" if "eef_link" in body_frame else order[0].name)
    leaders = [resolve.motions[j] for j in resolve.independent]
    return Manipulator(
        name=name,
        source=str(source),
        frame_names=table.names,
        frame_parent=np.array(table.parent, dtype=np.int32),
        frame_origin_pos=np.array(table.origin_pos, dtype=np.float64).reshape(-1, 3),
        frame_origin_quat=np.array(table.origin_quat, dtype=np.float64).reshape(-1, 4),
        frame_joint_name=table.joint_name,
        joint_type=np.array(table.joint_type, dtype=np.int32),
        joint_axis=np.array(table.axis, dtype=np.float64).reshape(-1, 3),
        joint_pivot=np.array(table.pivot, dtype=np.float64).reshape(-1, 3),
        joint_dof=np.array(table.dof, dtype=np.int32),
        joint_scale=np.array(table.scale, dtype=np.float64),
        joint_offset=np.array(table.offset, dtype=np.float64),
        body_names=body_names,
        body_frame=np.array([body_frame[n] for n in body_names], dtype=np.int32),
        body_mass=np.array([link.mass for link in order], dtype=np.float64),
        body_com=np.array([link.com for link in order], dtype=np.float64).reshape(-1, 3),
        body_inertia=np.array([link.inertia for link in order], dtype=np.float64).reshape(-1, 3, 3),
        joint_names=resolve.independent,
        lower=np.array([m.lower for m in leaders], dtype=np.float64),
        upper=np.array([m.upper for m in leaders], dtype=np.float64),
        eef_body=eef,
        anchor_frame=anchor_frame,
        anchor_offset=anchor_offset,
        collision_shapes=[s for s in (collision_shapes or []) if s.body in body_frame],
    )

