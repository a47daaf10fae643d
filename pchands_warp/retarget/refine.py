"""Physics-guided refinement of a kinematic trajectory over its whole window (RoboEdit supp. §A.2).

Starting from the kinematic trajectory (q^IK, base pose), the composition module (``pchands_warp.optim``, Adam,
all frames one batch) minimises

    w_track L_track + w_geo L_geo + w_contact L_contact + w_temp L_temp + w_limits L_limits

over joint offsets and base pose offsets (position, and a rotation vector applied in the world frame):

- L_track = sum_t ||q_t - q_t^IK||^2 + ||(p_t - p_t^IK) / ℓ||^2 + ||R_t - R_t^IK||_F^2 / 2 (the base terms are
  ours: RoboEdit's hands are posed by their joints alone; ℓ = 0.1 m makes 1 cm cost what 0.1 rad costs);
- L_geo = sum_t sum_c [-d_{t,c}]_+^2 + β_geo sum_t sum_u [δ - s_{t,u}]_+^2: points on the robot's collision
  shapes (``model.geometry.surface_samples``) against the object's convex collision parts (penetration), and the
  same points against its visual surface with the clearance δ = 5 mm (the bundled hands carry their collision
  hulls, not separate visual meshes); the table top of the replay's scene is a collision pair too (points below
  it penetrate, ``optim.below_plane``);
- L_contact = sum_t sum_{k in C_t} w_{t,k} ||p_k(q_t) - a_{t,k}||^2 (``contacts``);
- L_temp = sum_{t>=2} ||q_t - q_{t-1}||^2 + ||(p_t - p_{t-1}) / ℓ||^2 + ||R_t - R_{t-1}||_F^2 / 2;
- L_limits = the joint-limit hinge (``optim.joint_limits``); after every step q is also clipped to the limits.

Every term is an energy per frame ``[T]`` (L_temp's pair (t-1, t) counted at t).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from pchands_warp.core.device import resolve_device
from pchands_warp.kinematics.fk import fk
from pchands_warp.kinematics.model import PointSet
from pchands_warp.model.geometry import surface_samples
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.optim.objective import Objective, minimize
from pchands_warp.optim.pose import quat_from_rotation
from pchands_warp.optim.terms import below_plane, joint_limits
from pchands_warp.physics.collision import DEFAULT_CLEARANCE
from pchands_warp.retarget.contacts import Contacts
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.retarget.options import RetargetOptions
from pchands_warp.retarget.solve import Retargeted, fingertips_world

BASE_LENGTH = 0.1  # m: ℓ, the length that makes base offsets commensurate with joint angles
POSITION_UNIT = 0.1  # m per unit of the position parameter (Adam steps all parameters by about lr)
GEO_SPACING = 0.005  # m between the surface samples the refinement uses (at 1 cm, 1.5 mm deep between them)
TERMS = ("track", "geo", "contact", "temp", "limits")


@dataclass
class RefineWeights:
    track: float = 1.0
    geo: float = 1.0e5
    clearance: float = 0.05  # β_geo
    contact: float = 2.0e3
    temp: float = 20.0
    limits: float = 1.0e2


@dataclass
class Refinement:
    """The refined trajectory, each term (unweighted, summed over frames) before and after, and the time taken."""

    retargeted: Retargeted
    before: dict[str, float]
    after: dict[str, float]
    seconds: float
    steps: int
    weights: RefineWeights = field(default_factory=RefineWeights)

    def summary(self) -> dict:
        return {"steps": self.steps, "seconds": self.seconds, "weights": asdict(self.weights),
                "terms_before": self.before, "terms_after": self.after}


def skew(v: torch.Tensor) -> torch.Tensor:
    """``[..., 3, 3]`` cross-product matrices of ``[..., 3]`` vectors."""
    zero = torch.zeros_like(v[..., 0])
    return torch.stack([torch.stack([zero, -v[..., 2], v[..., 1]], -1), torch.stack([v[..., 2], zero, -v[..., 0]], -1),
                        torch.stack([-v[..., 1], v[..., 0], zero], -1)], -2)


def tracking(q, q_ref, position, position_ref, rotation, rotation_ref) -> torch.Tensor:
    """L_track per frame ``[T]`` (module docstring): q ``[T, dof]``, position ``[T, 3]``, rotation ``[T, 3, 3]``."""
    return (((q - q_ref) ** 2).sum(-1) + (((position - position_ref) / BASE_LENGTH) ** 2).sum(-1)
            + 0.5 * ((rotation - rotation_ref) ** 2).sum((-2, -1)))


def smoothness(q, position, rotation) -> torch.Tensor:
    """L_temp per frame ``[T]`` (0 at the first frame)."""
    step = (((q[1:] - q[:-1]) ** 2).sum(-1) + (((position[1:] - position[:-1]) / BASE_LENGTH) ** 2).sum(-1)
            + 0.5 * ((rotation[1:] - rotation[:-1]) ** 2).sum((-2, -1)))
    return torch.cat([torch.zeros(1, dtype=q.dtype, device=q.device), step])


def contact_attraction(tips, targets, weights) -> torch.Tensor:
    """L_contact per frame ``[T]``: sum_k w_{t,k} ||tip_{t,k} - a_{t,k}||^2 over ``[T, K, 3]`` points."""
    return (weights * ((tips - targets) ** 2).sum(-1)).sum(-1)


def geometry(obj: ObjectGeometry, local, clearance_weight: float, delta: float = DEFAULT_CLEARANCE) -> torch.Tensor:
    """L_geo per frame ``[T]`` of object-frame points ``[T, P, 3]``."""
    penetration, clearance = obj.penalties(local, delta)
    return penetration + clearance_weight * clearance


def spaced_samples(m: Manipulator, spacing: float) -> PointSet:
    """Surface samples of the collision shapes with at most one point per ``spacing`` cube of each frame
    (``surface_samples`` keeps every hull vertex: thousands on a detailed hull)."""
    frames, offsets = surface_samples(m, spacing)
    cells = np.concatenate([frames[:, None], np.floor(offsets / spacing).astype(np.int64)], axis=1)
    keep = np.sort(np.unique(cells, axis=0, return_index=True)[1])
    return PointSet(frames[keep], offsets[keep])


class TrajectoryParameters:
    """A trajectory as offsets from a reference: ``dq [T, dof]``, ``dp [T, 3]`` (units of ``POSITION_UNIT``) and
    ``dr [T, 3]`` (a rotation vector, world frame) as torch leaves; ``state(params)`` gives q, position, rotation."""

    def __init__(self, m: Manipulator, q, base_pose, device: str | None = None, dtype=torch.float32):
        device = resolve_device(device)
        from pchands_warp.core.transforms import quat_to_matrix

        base_pose = np.asarray(base_pose, dtype=np.float64)

        def const(x):
            return torch.tensor(np.asarray(x), dtype=dtype, device=device)

        self.m = m
        self.q_ref, self.p_ref, self.r_ref = const(q), const(base_pose[:, :3]), const(quat_to_matrix(base_pose[:, 3:]))
        self.lower, self.upper = const(m.lower), const(m.upper)
        t = len(self.q_ref)
        self.params = {name: torch.zeros(shape, dtype=dtype, device=device, requires_grad=True)
                       for name, shape in (("dq", (t, m.dof)), ("dp", (t, 3)), ("dr", (t, 3)))}

    def state(self, params: dict):
        rotation = torch.linalg.matrix_exp(skew(params["dr"])) @ self.r_ref
        return self.q_ref + params["dq"], self.p_ref + POSITION_UNIT * params["dp"], rotation

    def clip(self, params: dict) -> None:
        """Keep q inside the joint limits (a projection after each step)."""
        params["dq"].copy_(torch.maximum(torch.minimum(params["dq"], self.upper - self.q_ref), self.lower - self.q_ref))

    def poses(self, params: dict) -> np.ndarray:
        """Base poses ``[T, 7]`` (position, quaternion x, y, z, w)."""
        with torch.no_grad():
            _, position, rotation = self.state(params)
            return torch.cat([position, quat_from_rotation(rotation)], -1).double().cpu().numpy()


def refine(kinematic: Retargeted, obj: ObjectGeometry, contacts: Contacts, weights: RefineWeights | None = None,
           steps: int = RetargetOptions.steps, lr: float = 5e-3, spacing: float = GEO_SPACING,
           delta: float = DEFAULT_CLEARANCE, table_height: float | None = 0.0, device: str | None = None,
           progress: bool = False) -> Refinement:
    """Refine ``kinematic`` against ``obj`` and the demonstration's ``contacts`` (module docstring); with
    ``table_height`` the points below the table top (a plane, world z) count as penetrating too."""
    device = resolve_device(device)
    weights = weights or RefineWeights()
    m = kinematic.manipulator
    start = time.perf_counter()
    hull = spaced_samples(m, spacing)
    traj = TrajectoryParameters(m, kinematic.q, kinematic.base_pose, device)
    q_ref, p_ref, r_ref = traj.q_ref, traj.p_ref, traj.r_ref
    targets = torch.tensor(contacts.points, dtype=torch.float32, device=device)
    w_contact = torch.tensor(contacts.weight, dtype=torch.float32, device=device)
    cache = {}

    def posed(params):
        """World fingertips [T, 5, 3] and object-frame hull points [T, P, 3], one FK per parameter state."""
        key = (torch.is_grad_enabled(), *(id(v) for v in params.values()), *(v._version for v in params.values()))
        if cache.get("key") != key:
            q, position, rotation = traj.state(params)
            out = fk(m, q, points=hull)

            def world(local):
                return torch.einsum("tij,tpj->tpi", rotation, local) + position[:, None]

            points = world(out.points)
            cache.update(key=key, q=q, position=position, rotation=rotation, tips=world(out.keypoints[:, :5]),
                         points=points, local=obj.to_local(points))
        return cache

    terms = {
        "track": (weights.track, lambda p: tracking(posed(p)["q"], q_ref, posed(p)["position"], p_ref,
                                                    posed(p)["rotation"], r_ref)),
        "geo": (weights.geo, lambda p: geometry(obj, posed(p)["local"], weights.clearance, delta)
                + (0.0 if table_height is None else below_plane(posed(p)["points"], table_height))),
        "contact": (weights.contact, lambda p: contact_attraction(posed(p)["tips"], targets, w_contact)),
        "temp": (weights.temp, lambda p: smoothness(posed(p)["q"], posed(p)["position"], posed(p)["rotation"])),
        "limits": (weights.limits, lambda p: joint_limits(m, posed(p)["q"])),
    }
    objective = Objective(terms)
    with torch.no_grad():
        before = {k: float(v.sum()) for k, v in objective.evaluate(traj.params)[1].items()}
    result = minimize(objective, traj.params, steps=steps, lr=lr, log_every=max(1, steps // 10),
                      callback=lambda step, p: traj.clip(p), progress=progress)
    after = {k: float(v.sum()) for k, v in result.energies.items()}
    q = (q_ref + result.params["dq"]).double().cpu().numpy()
    base = traj.poses(result.params)
    tips = fingertips_world(m, q, base)
    error = np.linalg.norm(tips - kinematic.targets, axis=-1)
    refined = Retargeted(m, kinematic.method, q, base, kinematic.targets, error, kinematic.maps,
                         kinematic.seconds)
    return Refinement(refined, before, after, time.perf_counter() - start, steps, weights)
