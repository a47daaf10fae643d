"""The grasp optimisation problem: a batch of candidate grasps of one manipulator on one object, its energy terms
composed with ``optim.Objective``, and where candidates start.

Parameters (``GraspParameters``, torch leaves batched over candidates): ``position [B, 3]`` (the root body's world
position in units of ``POSITION_UNIT``), ``rotation [B, 6]`` (continuous 6-D rotation, ``optim.rotation_from_6d``)
and the hand's ``coordinates`` in a configuration *space*: joint angles normalised to their limits (``JointSpace``)
or a synergy model's latent (``grasp.synergy_space.SynergySpace``). One evaluation places the contact anchors and
the link-surface points with one FK launch, queries the object's parts once per part, and the self-collision kernel
once; the terms share it (``GraspProblem.state``).
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import InputError
from pchands_warp.grasp.energy import contact_distance, force_closure, penetration, sliding_normals
from pchands_warp.grasp.scripted import closing_configuration, grasps_as_hand, opening_configuration, palm_frame
from pchands_warp.grasp.target import GraspObject, Surface
from pchands_warp.kinematics.fk import fk
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.anchors import FINGER_BASES, FINGERTIPS, INDEX_TIP, PALM, THUMB_TIP
from pchands_warp.model.geometry import surface_samples
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.model.sampling import farthest_point_indices
from pchands_warp.optim import (
    Objective,
    PosedManipulator,
    below_plane,
    limit_hinge,
    rotation_from_6d,
    rotation_to_6d,
    tensors,
)
from pchands_warp.optim.pose import quat_from_rotation
from pchands_warp.physics.collision import FAR
from pchands_warp.physics.self_collision import SelfCollision

TERMS = ("contact", "closure", "penetration", "table", "self_collision", "limits")
POSITION_UNIT = 0.05  # m per unit of the position parameter (so one learning rate suits every parameter)
HULL_POINTS = 800  # link-surface points per candidate (farthest-point subset of 5 mm samples)
HULL_SPACING = 0.005  # m
PENETRATION_RADIUS = 0.03  # m: hull points farther than this from the object skip the exact query
SELF_COLLISION_VERTICES = 24  # hull vertices per link tested against the other links (farthest-point subset)
SELF_COLLISION_RADIUS = 0.01  # m: vertices farther than this from another link skip its query
PHALANX_WEIGHT = 0.3  # contact attraction of the non-tip finger anchors, against 1 for the tips
GRIPPER_INSERTION = 0.03  # m: open jaws start this far past the object's near surface (at most to its centre)
HAND_STANDOFF = 0.015  # m: a hand's palm starts this far from the object's surface
HAND_PRESHAPE = (0.0, 0.3)  # a hand starts this fraction of the way from open to closed (uniform per candidate)


@dataclass
class Weights:
    """Weights of the energy terms in the total (units: 1/m for contact, 1/m^2 for the squared depths)."""

    contact: float = 1.0
    closure: float = 0.05
    penetration: float = 3e3
    table: float = 3e3
    self_collision: float = 1e3
    limits: float = 10.0

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class Contacts:
    """The anchors that should touch the object: distinct points (grippers repeat anchors, Puang et al. 2025) of the
    fingers, with attraction weights (tips 1, phalanges ``PHALANX_WEIGHT``) and force weights for the closure
    term (tips only: the thumb 1, each other finger 1 / (fingers - 1), so the thumb opposes them together)."""

    anchors: np.ndarray  # [C] anchor indices
    attraction: np.ndarray  # [C]
    force: np.ndarray  # [C]


def contact_set(m: Manipulator) -> Contacts:
    """The ``Contacts`` of ``m`` (see the class)."""
    if not m.has_anchors:
        raise InputError(f"{m.name}: grasp synthesis needs the 22 anchors (links A_00 … A_21)")
    seen, anchors = set(), []
    for i in range(PALM[0]):
        frame, offset = m.rigid_point(int(m.anchor_frame[i]), m.anchor_offset[i])
        key = (frame, tuple(np.round(offset, 4)))
        if key not in seen:
            seen.add(key)
            anchors.append(i)
    anchors = np.array(anchors)
    tips = np.isin(anchors, FINGERTIPS)
    others = max(int(tips.sum()) - 1, 1)
    force = np.where(anchors == THUMB_TIP, 1.0, np.where(tips, 1.0 / others, 0.0))
    return Contacts(anchors, np.where(tips, 1.0, PHALANX_WEIGHT), force)


@dataclass(frozen=True)
class GraspParameters:
    """Leaves ``[B, ...]`` of ``B`` candidate grasps: the root body's ``position [B, 3]`` (``POSITION_UNIT``),
    ``rotation [B, 6]`` (6-D) and the hand's ``coordinates`` in the problem's space (``JointSpace``: ``q_unit
    [B, dof]``; ``SynergySpace``: the synergies ``s [B, k]``). ``optim.minimize`` takes it as is."""

    position: torch.Tensor
    rotation: torch.Tensor
    coordinates: torch.Tensor

    def tensors(self) -> dict[str, torch.Tensor]:
        """The leaves by field name."""
        return tensors(self)


class JointSpace:
    """Joint angles as parameters ``q_unit [B, dof]`` (``GraspParameters.coordinates``): q = lower + (upper - lower)
    q_unit."""

    name = "joint"

    def __init__(self, m: Manipulator, device: str | None = None):
        device = resolve_device(device)
        self.manipulator = m
        self.lower = torch.tensor(m.lower, dtype=torch.float32, device=device)
        self.span = torch.tensor(m.upper - m.lower, dtype=torch.float32, device=device)

    def leaf(self, q: np.ndarray) -> torch.Tensor:
        span = self.span.cpu().numpy()
        unit = (np.asarray(q, np.float64) - self.manipulator.lower) / np.where(span > 0, span, 1.0)
        return torch.tensor(unit, dtype=torch.float32, device=self.lower.device).requires_grad_(True)

    def configuration(self, params: GraspParameters) -> torch.Tensor:
        return self.lower + self.span * params.coordinates


@dataclass
class State:
    """One evaluation of a batch: configuration, world points and the object's surface at them."""

    q: torch.Tensor  # [B, dof]
    contacts: torch.Tensor  # [B, C, 3] world contact anchors
    hull: torch.Tensor  # [B, P, 3] world link-surface points
    contact_surface: Surface  # at the contact anchors (flattened B * C)
    hull_surface: Surface  # at the hull points (flattened B * P, within the problem's penetration radius)
    self_collision: torch.Tensor  # [B]


@dataclass
class GraspProblem:
    """Candidate grasps of ``manipulator`` on ``target`` in a configuration ``space`` (see the module docstring)."""

    manipulator: Manipulator
    target: GraspObject
    space: object = None  # JointSpace (default) or synergy_space.SynergySpace
    weights: Weights = field(default_factory=Weights)
    penetration_mode: str = "hinge"
    hull_points: int = HULL_POINTS
    penetration_radius: float = PENETRATION_RADIUS

    def __post_init__(self):
        m, device = self.manipulator, self.target.device
        self.device = device
        self.space = self.space or JointSpace(m, device)
        self.contacts = contact_set(m)
        frame, offset = surface_samples(m, HULL_SPACING)
        if len(frame) > self.hull_points:
            rest = fk(m, m.clipped_zero[None], points=PointSet(frame, offset), device="cpu").points[0]
            keep = np.sort(farthest_point_indices(rest, self.hull_points))
            frame, offset = frame[keep], offset[keep]
        self.n_hull = len(frame)
        c = self.contacts.anchors
        self.points = PointSet(np.concatenate([m.anchor_frame[c], frame]),
                               np.concatenate([m.anchor_offset[c], offset]))
        self.self_collision = SelfCollision(m, device=device, max_vertices=SELF_COLLISION_VERTICES,
                                            query_radius=SELF_COLLISION_RADIUS)
        self.posed = PosedManipulator(m, np.zeros((1, 3)), np.eye(3)[None], m.clipped_zero[None], device)
        self.lever_length = float(np.linalg.norm(self.target.vertices - self.target.centre, axis=1).max())
        # hands slide their contacts round the object to oppose (grasp.energy.sliding_normals); a gripper's jaws
        # oppose by construction, and on them sliding normals lost lifts (README: Grasp synthesis)
        self.curvature_radius = 0.5 * self.target.narrowest_width()[0] if grasps_as_hand(m) else None
        # the terms' constants on the device, made once (a term that copied them from the host each evaluation
        # could not be captured into a CUDA graph)
        tensor = lambda x: torch.tensor(np.asarray(x), dtype=torch.float32, device=device)  # noqa: E731
        self.constants = {"attraction": tensor(self.contacts.attraction), "force": tensor(self.contacts.force),
                          "centre": tensor(self.target.centre), "lower": tensor(m.lower), "upper": tensor(m.upper)}
        self._memo, self._approach = (None, None), None

    # --- evaluation ---------------------------------------------------------------------------------------
    def pose_params(self, params: GraspParameters) -> dict:
        """The ``PosedManipulator`` parameters (world position, 6-D rotation, q) of the optimisation leaves."""
        return {"position": POSITION_UNIT * params.position, "rotation": params.rotation,
                "q": self.space.configuration(params)}

    def state(self, params: GraspParameters, fresh: bool = False) -> State:
        """The shared evaluation of ``params``: computed by the objective's first term (``fresh``), reused by the
        others while the leaves are unchanged."""
        key = (torch.is_grad_enabled(), tuple((id(v), v._version) for v in params.tensors().values()))
        if self._memo[0] == key and not fresh:
            return self._memo[1]
        posed = self.pose_params(params)
        world = self.posed.points(posed, self.points)
        n_contacts = len(self.contacts.anchors)
        contacts, hull = world[:, :n_contacts], world[:, n_contacts:]
        q = posed["q"]
        loss, _ = self.self_collision.penetration(q.contiguous())
        state = State(q, contacts, hull, self.target.surface(contacts),
                      self.target.surface(hull, max_distance=self.penetration_radius), loss)
        self._memo = (key, state)
        return state

    def energies(self, params: GraspParameters) -> dict[str, torch.Tensor]:
        """Every term ``[B]`` (unweighted)."""
        return {name: fn(params) for name, (_, fn) in self.objective().terms.items()}

    def objective(self) -> Objective:
        """The weighted sum of the terms of ``TERMS`` (see ``grasp.energy``)."""
        b = lambda s: s.contacts.shape[0]  # noqa: E731
        c = self.constants

        def contact(p):  # the first term: evaluates the shared state
            s = self.state(p, fresh=True)
            return contact_distance(s.contact_surface.d.reshape(b(s), -1), c["attraction"])

        def closure(p):
            s = self.state(p)
            outward = s.contact_surface.n if self.curvature_radius is None else sliding_normals(
                s.contacts.reshape(-1, 3), s.contact_surface.c, s.contact_surface.n, self.curvature_radius)
            normals = -outward.reshape(b(s), -1, 3)
            return force_closure(s.contacts, normals, c["force"], c["centre"], self.lever_length)

        def pen(p):
            s = self.state(p)
            return penetration(s.hull_surface.d.reshape(b(s), -1), self.penetration_mode)

        w = self.weights
        return Objective({
            "contact": (w.contact, contact),
            "closure": (w.closure, closure),
            "penetration": (w.penetration, pen),
            "table": (w.table, lambda p: below_plane(self.state(p).hull, self.target.table_height)),
            "self_collision": (w.self_collision, lambda p: self.state(p).self_collision),
            "limits": (w.limits, lambda p: limit_hinge(self.state(p).q, c["lower"], c["upper"])),
        })

    def exact(self) -> GraspProblem:
        """The same problem in joint space with unbounded penetration queries (for evaluating final grasps: the
        optimisation's radius skips points deeper than it)."""
        return self.in_joint_space(FAR)

    def in_joint_space(self, penetration_radius: float | None = None) -> GraspProblem:
        """The same problem in joint space (evaluated with ``leaves_at``), sharing the hull points and the
        self-collision model."""
        other = copy.copy(self)
        other.space = JointSpace(self.manipulator, self.device)
        other.penetration_radius = self.penetration_radius if penetration_radius is None else penetration_radius
        other._memo = (None, None)
        return other

    def leaves_at(self, poses: np.ndarray, q: np.ndarray) -> GraspParameters:
        """Joint-space parameters (no gradients) at root poses ``[N, 7]`` and configurations ``[N, dof]``."""
        from pchands_warp.core.transforms import quat_to_matrix

        leaf = lambda x: torch.tensor(x, dtype=torch.float32, device=self.device)  # noqa: E731
        return GraspParameters(leaf(poses[:, :3] / POSITION_UNIT), leaf(rotation_to_6d(quat_to_matrix(poses[:, 3:]))),
                               JointSpace(self.manipulator, self.device).leaf(q).detach())

    def poses(self, params: GraspParameters) -> np.ndarray:
        """Root-body world poses ``[B, 7]`` (position, quaternion x, y, z, w)."""
        with torch.no_grad():
            rotation = quat_from_rotation(rotation_from_6d(params.rotation))
            return torch.cat([POSITION_UNIT * params.position, rotation], dim=-1).cpu().double().numpy()

    # --- where candidates start -----------------------------------------------------------------------------
    def approach_frame(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(approach [3], closing [3], palm point [3] in the end-effector frame, open q, closed q): the direction
        the hand moves onto the object (a gripper's palm towards its closed jaws; a hand's palm normal), the
        direction its fingers close across it, and the point placed in front of the object."""
        if self._approach is None:
            self._approach = self._approach_frame()
        return self._approach

    def _approach_frame(self):
        m = self.manipulator
        q_closed = closing_configuration(m)
        if not grasps_as_hand(m):  # grippers and the three-finger hand: jaws wide open, palm towards the closed tips
            q_open = opening_configuration(m)
            a = fk(m, np.stack([q_open, q_closed]).astype(np.float32), device="cpu").anchors.astype(np.float64)
            palm = a[0, list(PALM)].mean(axis=0)
            approach = a[1, list(FINGERTIPS)].mean(axis=0) - palm
            approach /= np.linalg.norm(approach)
            closing = a[0, INDEX_TIP] - a[0, THUMB_TIP]
            closing -= closing.dot(approach) * approach
            return approach, closing / np.linalg.norm(closing), palm, q_open, q_closed
        q_open = m.clipped_zero
        palm = palm_frame(m)
        a = fk(m, q_open[None].astype(np.float32), device="cpu").anchors[0].astype(np.float64)
        centre = a[list(PALM) + list(FINGER_BASES)].mean(axis=0)
        return palm.normal, palm.finger, centre, q_open, q_closed

    def initial(self, n: int, seed: int = 0, min_elevation: float = 0.0) -> GraspParameters:
        """``n`` candidates from a Fibonacci set of approach directions over the upper hemisphere (the hand on
        the side of each direction, elevation >= ``min_elevation`` rad), the hand's approach axis pointing at the
        object's centre, a random roll about it, the fingers open or slightly closed (random per candidate)."""
        rng = np.random.default_rng(seed)
        approach, closing, point, q_open, q_closed = self.approach_frame()
        sides = fibonacci_hemisphere(n, min_elevation)
        rotations = np.stack([_rotation_onto(approach, closing, -u, rng.uniform(0, 2 * np.pi)) for u in sides])
        t = self.target
        tips = fk(self.manipulator, q_open[None].astype(np.float32), device="cpu").anchors[0][list(FINGERTIPS)]
        reach = float((tips.mean(axis=0) - point) @ approach)
        depth = t.support(sides)
        if not grasps_as_hand(self.manipulator):
            gap = np.maximum(HAND_STANDOFF, reach - np.minimum(GRIPPER_INSERTION, depth))
        else:
            gap = np.full(n, HAND_STANDOFF)
        targets = t.centre + sides * (depth + gap)[:, None]
        positions = targets - np.einsum("bij,j->bi", rotations, point)
        closing_amount = rng.uniform(*HAND_PRESHAPE, (n, 1)) if grasps_as_hand(self.manipulator) else np.zeros((n, 1))
        q = q_open + closing_amount * (q_closed - q_open)
        q = np.clip(q + rng.normal(0.0, 0.03, q.shape) * (self.manipulator.upper - self.manipulator.lower),
                    self.manipulator.lower, self.manipulator.upper)
        leaf = lambda x: torch.tensor(x, dtype=torch.float32, device=self.device).requires_grad_(True)  # noqa: E731
        return GraspParameters(leaf(positions / POSITION_UNIT), leaf(rotation_to_6d(rotations)), self.space.leaf(q))


def fibonacci_hemisphere(n: int, min_elevation: float = 0.0) -> np.ndarray:
    """``n`` unit vectors spread evenly (golden-angle spiral) over the cap of elevation >= ``min_elevation``."""
    k = np.arange(n) + 0.5
    z_low = np.sin(min_elevation)
    z = 1.0 - k / n * (1.0 - z_low)
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def _rotation_onto(approach: np.ndarray, closing: np.ndarray, direction: np.ndarray, roll: float) -> np.ndarray:
    """The rotation taking the local ``approach`` axis onto the world ``direction`` and the local ``closing`` axis
    onto a world axis perpendicular to it, turned by ``roll`` about it."""
    a = approach / np.linalg.norm(approach)
    c = closing - closing.dot(a) * a
    c /= np.linalg.norm(c)
    local = np.stack([a, c, np.cross(a, c)], axis=1)
    d = direction / np.linalg.norm(direction)
    helper = np.array([0.0, 0.0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(d, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    w = np.cos(roll) * e1 + np.sin(roll) * e2
    world = np.stack([d, w, np.cross(d, w)], axis=1)
    return world @ local.T
