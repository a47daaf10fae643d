"""Registration of a template to a scan (Shen et al. 2026, volumetric registration): pose (base + joints) and intrinsic
volumetric offsets on the canonical tet mesh, deformed by LBS, fitted by Adam coarse to fine through
``pchands_warp.optim``.

Energy (each term a mean, in the units noted; weights in ``Weights``):

- ``target_to_surface``: robust rho(d_p) of every target point's distance to the posed surface (the signed
  distance kernel against the refitted template mesh, ``CollisionMesh.signed_distance(vertices=...)``);
- ``surface_to_target``: robust rho of each template vertex's residual to its nearest target point within the
  stage's radius (hash-grid kernel; point-to-plane where the target has normals and the normals agree);
- ``landmarks``: squared anchor-to-landmark distances (cm^2) where landmarks are given;
- ``limits`` (the joint-limit hinge), ``pose_prior`` (squared joint angles from the middle of their ranges,
  per range), ``self_penetration`` (link hulls against each other, ``SelfCollision``);
- on the offsets (canonical frame): ``arap_volume`` and ``neo_hookean`` (``TetModel``, per rest volume),
  ``arap_surface`` and ``laplacian`` (``SurfaceModel``, per rest area / squared edge length), ``offset_norm``
  (mm^2, fixes the gauge offsets share with the base pose);
- ``temporal``: squared change of q, base position (cm) and offsets (mm) from the previous frame (sequences).

rho is Geman-McClure, rho(r) = s^2 r^2 / (r^2 + s^2) / (1 mm)^2 with the stage's scale s: quadratic in mm^2
near zero, saturating at (s / 1 mm)^2 for outliers. Stages (``Stage``) run pose first, then pose and offsets
with smaller s and radius. Parameters are scaled so one Adam step size fits all: base position and offsets in
centimetres, the base rotation in the 6-D representation, joints in radians.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import torch

from pchands_warp.core.device import resolve_device
from pchands_warp.core.limits import check_steps_scale
from pchands_warp.optim import Objective, limit_hinge, minimize, rotation_from_6d, rotation_to_6d
from pchands_warp.physics.collision import CollisionMesh
from pchands_warp.physics.elastic import TetModel
from pchands_warp.physics.nearest import NearestPoints
from pchands_warp.physics.self_collision import SelfCollision
from pchands_warp.physics.surface import SurfaceModel
from pchands_warp.registration.parameters import PoseParameters
from pchands_warp.registration.search import initial_poses, restart_chains
from pchands_warp.registration.targets import Target, as_target
from pchands_warp.registration.template import Template

CM, MM = 0.01, 0.001
NORMAL_AGREEMENT = 0.3  # cos of the largest angle between matched template and target normals
NEO_HOOKEAN_LAMBDA = 10.0  # lambda / mu (Poisson ratio about 0.45, soft tissue); mu = 1 (the energy is per volume)


@dataclass(frozen=True)
class Stage:
    """One coarse-to-fine stage: Adam ``steps`` at ``lr`` (cosine decay to 10 %), whether the offsets move,
    the robust scale ``sigma`` (m), the correspondence ``radius`` (m) and how many target points it uses at
    most (0: all)."""

    name: str
    steps: int
    lr: float
    offsets: bool
    sigma: float
    radius: float
    max_points: int = 0


DEFAULT_STAGES = (Stage("pose", 150, 0.02, False, 0.008, 0.02, 1000),
                  Stage("shape", 250, 0.01, True, 0.002, 0.006),
                  Stage("fine", 150, 0.003, True, 0.001, 0.004))
SEQUENCE_STAGES = (Stage("track", 60, 0.005, True, 0.002, 0.006),
                   Stage("fine", 60, 0.002, True, 0.001, 0.004))


@dataclass(frozen=True)
class Weights:
    """Term weights; a zero weight drops the term (not evaluated)."""

    target_to_surface: float = 1.0
    surface_to_target: float = 1.0
    landmarks: float = 1.0
    limits: float = 100.0
    pose_prior: float = 0.01
    self_penetration: float = 1e5
    arap_volume: float = 10.0
    neo_hookean: float = 1.0
    arap_surface: float = 1.0
    laplacian: float = 10.0
    offset_norm: float = 1e-3
    temporal: float = 1.0


def default_weights(template: Template) -> Weights:
    """``Weights()``, without self-penetration for rigid templates: a robot's scan is of links that do not
    interpenetrate, and its many hull pairs would cost more than every other term together."""
    return Weights() if template.deformable else Weights(self_penetration=0.0)


def default_hypotheses(template: Template) -> int:
    """How many pre-alignments the first stage runs from: 5 for deformable templates, 10 for rigid ones, whose
    pose stage is cheaper (no tets) and whose closed, partial scans rank a flipped alignment first more often."""
    return 5 if template.deformable else 10


@dataclass
class Registration:
    """A registered frame: ``q [dof]``, base ``position [3]`` and ``rotation [3, 3]``, ``offsets [N, 3]`` (None
    for rigid templates), the registered surface ``vertices [V, 3]`` / ``faces``, each target point's distance
    to it ``target_distance [P]`` (m), the per-stage energy logs and the seconds it took."""

    template: Template
    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    offsets: np.ndarray | None
    vertices: np.ndarray
    faces: np.ndarray
    target: Target
    target_distance: np.ndarray
    history: list[dict] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def surface_error_mm(self) -> float:
        """Mean distance from the target points to the registered surface (mm)."""
        return float(1e3 * self.target_distance.mean())

    @property
    def joint_angles(self) -> dict[str, float]:
        return {name: float(v) for name, v in zip(self.template.joint_names, self.q)}

    def anchors(self) -> np.ndarray:
        """The registered anchors ``[22, 3]`` (world)."""
        return self.template.anchors(self.q, self.position, self.rotation)[0]


def geman_mcclure(r2: torch.Tensor, sigma: float) -> torch.Tensor:
    """rho of squared residuals (m^2): s^2 r^2 / (r^2 + s^2) / (1 mm)^2 (module docstring)."""
    s2 = sigma * sigma
    return s2 * r2 / (r2 + s2) / (MM * MM)


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Area-weighted unit vertex normals ``[..., V, 3]`` of triangle meshes ``[..., V, 3]`` sharing ``faces``
    (torch)."""
    a, b, c = (vertices[..., faces[:, k], :] for k in range(3))
    n = torch.cross(b - a, c - a, dim=-1)
    out = torch.zeros_like(vertices).index_add_(-2, faces.reshape(-1), n.repeat_interleave(3, -2))
    return torch.nn.functional.normalize(out, dim=-1)


class Problem:
    """The terms of one template against one target, built once and shared by the stages. Every term gives
    one energy per candidate: the parameters may hold a batch of candidate poses (``[B, ...]``, independent
    problems minimised together: the starts of the pose search), the offsets one candidate."""

    def __init__(self, template: Template, target: Target, weights: Weights, device: str,
                 previous: Registration | None = None):
        self.template, self.target, self.weights, self.device = template, target, weights, device
        self.previous = previous
        self.dtype = torch.float32
        m = template.manipulator

        def t(x, dtype=torch.float32):
            return torch.as_tensor(np.array(x), dtype=dtype, device=device)

        self.all_points = self.points = t(target.points)
        self.all_normals = self.normals = None if target.normals is None else t(target.normals)
        self.faces = t(template.faces, torch.long)
        self.meshes = []  # one refitted template mesh per candidate (``mesh``)
        self.lower, self.upper = t(m.lower), t(m.upper)
        self.prior_mean = 0.5 * (self.lower + self.upper)
        self.prior_span = torch.clamp(self.upper - self.lower, min=1e-3)
        if target.landmarks is not None and m.has_anchors:
            valid = ~np.isnan(target.landmarks).any(1)
            self.landmark_index = t(np.flatnonzero(valid), torch.long)
            self.landmarks = t(target.landmarks[valid])
        else:
            self.landmark_index = None
        self.self_collision = SelfCollision(m, device=device) if weights.self_penetration else None
        if template.deformable:
            self.tet_model = TetModel(template.nodes, template.tets, device=device)
            self.rest_volume = float(self.tet_model.volume.numpy().sum())
            self.arap_model = SurfaceModel(template.surface_nodes, template.faces, "cotangent", device=device)
            self.laplace_model = SurfaceModel(template.surface_nodes, template.faces, "uniform", device=device)
            import trimesh

            rest = trimesh.Trimesh(template.surface_nodes, template.faces, process=False)
            self.rest_area = float(rest.area)
            self.edge2 = float((rest.edges_unique_length ** 2).mean())
            self.nodes = t(template.nodes)
            self.neo_hookean_rest = 0.0
            rest = torch.zeros((1, template.n_nodes, 3), device=device)
            self.neo_hookean_rest = float(self.neo_hookean(PoseParameters(None, None, None, rest)))
        if previous is not None:  # on the device once: a term makes no host copy (CUDA-graph capturable)
            self.previous_tensors = (t(previous.q), t(previous.position),
                                     None if previous.offsets is None else t(previous.offsets))
        self.grid, self.fixed_offsets = None, None
        self._memo = (None, None)

    def begin(self, stage: Stage) -> None:
        """Correspondences and target points for ``stage`` (at most ``stage.max_points``, seeded)."""
        n = len(self.all_points)
        if stage.max_points and n > stage.max_points:
            keep = torch.as_tensor(np.sort(np.random.default_rng(0).choice(n, stage.max_points, replace=False)),
                                   device=self.device)
            self.points = self.all_points[keep]
            self.normals = None if self.all_normals is None else self.all_normals[keep]
        else:
            self.points, self.normals = self.all_points, self.all_normals
        self.grid = NearestPoints(self.points, stage.radius, device=self.device)

    # -- the posed template, computed once per parameter state --------------------------------------------------
    def pose(self, p: PoseParameters):
        key = tuple((v.data_ptr(), v._version) for v in p.tensors().values())
        if self._memo[0] != key:
            rotation = rotation_from_6d(p.rotation)
            offsets = p.offsets * CM if p.offsets is not None else self.fixed_offsets
            nodes = self.template.nodes_posed(p.q, offsets, p.position * CM, rotation)
            self._memo = (key, nodes)
        return self._memo[1]

    def surface(self, p: PoseParameters) -> torch.Tensor:
        """The posed template surface of every candidate ``[B, V, 3]``."""
        return self.pose(p)[:, : self.template.n_surface]

    def mesh(self, b: int) -> CollisionMesh:
        """Candidate ``b``'s template mesh (built at first use; refitted by every query)."""
        while len(self.meshes) <= b:
            self.meshes.append(CollisionMesh(self.template.surface_nodes, self.template.faces, device=self.device,
                                             name=self.template.name))
        return self.meshes[b]

    # -- data terms ----------------------------------------------------------------------------------------------
    def target_to_surface(self, p: PoseParameters, sigma: float) -> torch.Tensor:
        surfaces = self.surface(p)
        d = torch.stack([self.mesh(b).signed_distance(self.points, vertices=v.contiguous())
                         for b, v in enumerate(surfaces)])
        return geman_mcclure(d * d, sigma).mean(1)

    def surface_to_target(self, p: PoseParameters, sigma: float) -> torch.Tensor:
        v = self.surface(p)
        index, _ = self.grid.query(v.detach().reshape(-1, 3).contiguous())  # all candidates in one query
        index = index.long().reshape(v.shape[:2])
        matched = index >= 0
        nearest = self.points[index.clamp(min=0)]
        if self.normals is not None:
            n_target = self.normals[index.clamp(min=0)]
            agree = (vertex_normals(v.detach(), self.faces) * n_target).sum(-1) > NORMAL_AGREEMENT
            matched = matched & agree
            r = ((v - nearest) * n_target).sum(-1)
            r2 = r * r
        else:
            r2 = ((v - nearest) ** 2).sum(-1)
        return (geman_mcclure(r2, sigma) * matched).sum(1) / v.shape[1]

    def landmark_term(self, p: PoseParameters) -> torch.Tensor:
        a = self.template.anchors(p.q, p.position * CM, rotation_from_6d(p.rotation))
        return (((a[:, self.landmark_index] - self.landmarks) / CM) ** 2).sum(-1).mean(-1)

    # -- pose regularisers ---------------------------------------------------------------------------------------
    def pose_prior(self, p: PoseParameters) -> torch.Tensor:
        return (((p.q - self.prior_mean) / self.prior_span) ** 2).sum(1)

    def self_penetration(self, p: PoseParameters) -> torch.Tensor:
        return self.self_collision.penetration(p.q)[0]

    # -- offset regularisers (canonical frame) ------------------------------------------------------------------
    def deformed(self, p: PoseParameters) -> torch.Tensor:
        return (self.nodes + p.offsets[0] * CM).contiguous()

    def arap_volume(self, p: PoseParameters) -> torch.Tensor:
        return (self.tet_model.energy(self.deformed(p), "arap")[0].sum() / self.rest_volume).reshape(1)

    def neo_hookean(self, p: PoseParameters) -> torch.Tensor:
        energy = self.tet_model.energy(self.deformed(p), "neo_hookean", 1.0, NEO_HOOKEAN_LAMBDA)[0]
        return (energy.sum() / self.rest_volume - self.neo_hookean_rest).reshape(1)  # zero at rest

    def arap_surface(self, p: PoseParameters) -> torch.Tensor:
        x = self.deformed(p)[: self.template.n_surface].contiguous()
        return (self.arap_model.energy(x, "arap")[0].sum() / self.rest_area).reshape(1)

    def laplacian(self, p: PoseParameters) -> torch.Tensor:
        x = self.deformed(p)[: self.template.n_surface].contiguous()
        return (self.laplace_model.energy(x, "laplacian")[0].sum() / (self.edge2 * len(x))).reshape(1)

    def offset_norm(self, p: PoseParameters) -> torch.Tensor:
        return ((p.offsets * CM / MM) ** 2).sum(-1).mean().reshape(1)

    def temporal(self, p: PoseParameters) -> torch.Tensor:
        prev_q, prev_position, prev_offsets = self.previous_tensors
        term = ((p.q[0] - prev_q) ** 2).sum()
        term = term + ((p.position[0] * CM - prev_position) / CM).pow(2).sum()
        if p.offsets is not None and prev_offsets is not None:
            term = term + ((p.offsets[0] * CM - prev_offsets) / MM).pow(2).sum(-1).mean()
        return term.reshape(1)

    def objective(self, stage: Stage) -> Objective:
        w, deformable = self.weights, self.template.deformable and stage.offsets
        terms = {"target_to_surface": (w.target_to_surface, lambda p: self.target_to_surface(p, stage.sigma)),
                 "surface_to_target": (w.surface_to_target, lambda p: self.surface_to_target(p, stage.sigma)),
                 "limits": (w.limits, lambda p: limit_hinge(p.q, self.lower, self.upper)),
                 "pose_prior": (w.pose_prior, self.pose_prior)}
        if self.landmark_index is not None:
            terms["landmarks"] = (w.landmarks, self.landmark_term)
        if self.self_collision is not None and self.self_collision.pairs:
            terms["self_penetration"] = (w.self_penetration, self.self_penetration)
        if deformable:
            terms.update({"arap_volume": (w.arap_volume, self.arap_volume),
                          "neo_hookean": (w.neo_hookean, self.neo_hookean),
                          "arap_surface": (w.arap_surface, self.arap_surface),
                          "laplacian": (w.laplacian, self.laplacian),
                          "offset_norm": (w.offset_norm, self.offset_norm)})
        if self.previous is not None:
            terms["temporal"] = (w.temporal, self.temporal)
        return Objective({name: term for name, term in terms.items() if term[0] != 0.0})


def _cosine(steps: int):
    return lambda step: 0.1 + 0.45 * (1.0 + math.cos(math.pi * step / max(steps - 1, 1)))


def register(template: Template, target, landmarks=None, *, stages=DEFAULT_STAGES, weights: Weights | None = None,
             init: Registration | None = None, hypotheses: int | None = None, device: str | None = None,
             progress: bool = False) -> Registration:
    """Register ``template`` to ``target`` (a ``Target``, trimesh mesh or point cloud, array or file path).

    ``init`` warm-starts from an earlier registration (a previous frame: its pose and offsets, and the
    ``temporal`` term against it); otherwise the template is rigidly pre-aligned (``search.initial_poses``), the
    first stage runs from the ``hypotheses`` best alignments (``default_hypotheses``) at once, as one batch of
    candidates, each finger of the one of lowest energy is restarted (``search.restart_chains``, its closures
    again one batch), and every stage runs from there.
    ``stages`` run in order (module docstring). Returns a ``Registration`` (numpy).
    """
    start = time.perf_counter()
    device = resolve_device(device)
    target = as_target(target, landmarks)
    weights = weights or default_weights(template)
    problem = Problem(template, target, weights, device, previous=init)
    if init is not None:
        starts = [(init.position, init.rotation, init.q)]
        offset_values = np.zeros((template.n_nodes, 3)) if init.offsets is None else np.asarray(init.offsets)
    else:
        starts = initial_poses(template, target)[:hypotheses or default_hypotheses(template)]
        offset_values = np.zeros((template.n_nodes, 3))

    def leaf(x):
        return torch.tensor(np.asarray(x, dtype=np.float32), device=device).requires_grad_(True)

    def pose_params(poses) -> PoseParameters:
        """Leaves ``[B, ...]`` of candidate poses ``[(position, rotation, q), ...]``."""
        return PoseParameters(position=leaf([np.asarray(position) / CM for position, _, _ in poses]),
                              rotation=leaf([rotation_to_6d(rotation) for _, rotation, _ in poses]),
                              q=leaf([q for _, _, q in poses]))

    def run(stage: Stage, params: PoseParameters):
        """``stage`` from ``params`` (its leaves updated in place): (the parameters it ran on, with the offsets'
        leaves where it moves them, ``optim.Result``)."""
        deform = stage.offsets and template.deformable
        problem.fixed_offsets = None if not template.deformable else torch.as_tensor(
            offset_values[None], dtype=torch.float32, device=device)
        params = params.with_offsets(leaf((offset_values / CM)[None]) if deform else None)
        problem.begin(stage)
        return params, minimize(problem.objective(stage), params, steps=stage.steps, lr=stage.lr,
                                log_every=max(1, stage.steps // 50), lr_schedule=_cosine(stage.steps),
                                progress=progress)

    history = []
    params = pose_params(starts)
    if len(starts) > 1:  # the first stage from every start at once, the best kept
        params, result = run(stages[0], params)
        best = int(torch.argmin(result.total))
        params = params.candidate(best)
        history.append({"stage": asdict(replace(stages[0], name=f"{stages[0].name} (all starts, mean)")),
                        "history": result.history, "hypotheses": len(starts), "best": best})
    if init is None:
        restart = replace(stages[0], steps=max(1, stages[0].steps // 3))
        problem.begin(restart)
        objective = problem.objective(restart)

        def energy(p: PoseParameters) -> np.ndarray:
            with torch.no_grad():
                return objective.evaluate(p)[0].detach().double().cpu().numpy()

        params = restart_chains(template, params, lambda p: run(restart, p)[0], energy)
    for stage in stages:  # the best start's pose stage runs again: Adam restarted from its end
        params, result = run(stage, params)
        history.append({"stage": asdict(stage), "history": result.history})
        if stage.offsets and template.deformable:
            offset_values = result.params.offsets[0].cpu().double().numpy() * CM
    with torch.no_grad():
        rotation = rotation_from_6d(params.rotation)[0].cpu().double().numpy()
        position = params.position[0].cpu().double().numpy() * CM
        q = params.q[0].cpu().double().numpy()
    offsets = offset_values if template.deformable else None
    vertices, faces = template.surface(q, offsets, position, rotation)
    distance = np.abs(CollisionMesh(vertices, faces, device=device, name=template.name).signed_distance(
        target.points))
    return Registration(template, q, position, rotation, offsets, vertices, faces, target, distance, history,
                        time.perf_counter() - start)


def with_stages(stages, steps_scale: float) -> tuple[Stage, ...]:
    """The same stages with their step counts scaled (at least one step each)."""
    check_steps_scale(steps_scale, "steps_scale")
    return tuple(replace(s, steps=max(1, round(s.steps * steps_scale))) for s in stages)
