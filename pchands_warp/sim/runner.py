"""Newton contact simulation of a scene stage: one path from USD to ``newton.ModelBuilder``, PD-driven joints.

``simulate(scene, trajectory)`` imports the stage once with ``ModelBuilder.add_usd`` (fixed joints collapsed, so anchor
links merge into their parents), replicates it into ``worlds`` worlds with a seeded object-pose jitter each, drives the
base joint and the finger joints with PD position targets from the trajectory, steps the chosen Newton solver and
records body poses, joint coordinates and per-link contact forces (``SimRecord``).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace
from itertools import product

import numpy as np
import warp as wp

from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.core.limits import check_records, check_sim_time, check_worlds
from pchands_warp.core.transforms import quat_from_axis_angle, quat_multiply
from pchands_warp.io.stage import valid_identifier
from pchands_warp.sim.history import DeviceHistory
from pchands_warp.sim.options import DEFAULT_SOLVER, SimOptions, check_solver
from pchands_warp.sim.record import SimRecord
from pchands_warp.sim.stage import SceneStage, open_scene
from pchands_warp.sim.trajectory import Trajectory, base_coordinates

MAX_LINEAR_SPEED = 50.0  # m/s; faster than this is a divergence, not a motion
MAX_ANGULAR_SPEED = 500.0  # rad/s
MJW_NCONMAX = 300  # contacts per world at least; constraint rows are 3 per contact (elliptic cones, impratio)
CONTACTS_PER_SHAPE = 8  # contact capacity per collision shape of a world: multi-point contacts of touching parts


class SimulationDiverged(RuntimeError):
    """The state became NaN or exploded; ``record`` holds what was recorded up to ``step``."""

    def __init__(self, message: str, step: int, body: str, world: int, record: SimRecord):
        super().__init__(message)
        self.step, self.body, self.world, self.record = step, body, world, record


def _draws(rng, xy: float, yaw: float, n: int) -> np.ndarray:
    """``n`` uniform offsets ``[n, 3]`` (dx, dy, yaw) in ±xy, ±yaw, drawn in that order from ``rng``."""
    return np.array([(*rng.uniform(-xy, xy, 2), rng.uniform(-yaw, yaw)) for _ in range(n)]).reshape(n, 3)


@dataclass
class Jitter:
    """Per-world uniform randomisation of every object's pose: ±xy metres in x and y, ±yaw radians about z.
    ``offsets`` ``[n, 3]`` (dx, dy, yaw) fixes them instead: world w takes row w mod n, every object alike (groups
    of worlds trying different grasps then meet the same poses)."""

    xy: float = 0.005
    yaw: float = 0.25
    offsets: np.ndarray | None = None

    def __post_init__(self):
        if self.offsets is not None:
            self.offsets = np.asarray(self.offsets, dtype=np.float64)
            if self.offsets.ndim != 2 or self.offsets.shape[1:] != (3,) or not len(self.offsets) \
                    or not np.all(np.isfinite(self.offsets)):
                raise InputError("jitter.offsets: expected finite [n >= 1, 3] rows (dx, dy, yaw), got shape "
                                 f"{self.offsets.shape}")

    def repeating(self, n: int, seed: int) -> Jitter:
        """``n`` offsets drawn with ``seed`` as the first ``n`` worlds' would be, repeated every ``n`` worlds."""
        return replace(self, offsets=_draws(np.random.default_rng(seed), self.xy, self.yaw, n))

    def corners(self) -> Jitter:
        """The 8 corners of the box (±xy, ±xy, ±yaw), repeated every 8 worlds: its extreme poses."""
        return replace(self, offsets=np.array(list(product((-self.xy, self.xy), (-self.xy, self.xy),
                                                             (-self.yaw, self.yaw)))))


@dataclass
class SimModel:
    """A finalised Newton model of a scene with the index maps the driver needs."""

    scene: SceneStage
    model: object  # newton.Model
    worlds: int
    base_coords: np.ndarray  # [6] coordinate indices of the base joint in world 0
    finger_coords: np.ndarray  # [dof] coordinate index of each manipulator joint (joint_names order) in world 0
    coords_per_world: int
    bodies_per_world: int
    body_labels: list[str]  # world-0 body labels (prim paths)
    link_bodies: np.ndarray  # [n_links] world-0 body indices of the manipulator's moving links
    object_bodies: np.ndarray  # [n_objects] world-0 body indices of the objects
    device: str
    initial_object_poses: np.ndarray = field(default=None)  # [worlds, n_objects, 7]

    @property
    def link_labels(self) -> list[str]:
        return [self.body_labels[b] for b in self.link_bodies]


def _import_template(scene: SceneStage):
    import newton

    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    builder.add_usd(scene.stage, collapse_fixed_joints=True, enable_self_collisions=False)
    return builder


def build_model(scene, worlds: int = 1, seed: int = 0, jitter: Jitter | None = None,
                device: str | None = None) -> SimModel:
    """Import the scene stage once and replicate it into ``worlds`` worlds, objects jittered per world (seeded)."""
    import newton

    init_warp()
    if worlds < 1:
        raise InputError(f"must be >= 1, got {worlds}", parameter="worlds")
    device = resolve_device(device)
    scene = open_scene(scene)
    template = _import_template(scene)
    check_worlds(worlds, template.body_count, device, f"{scene.source}: worlds", "worlds")
    labels = list(template.body_label)
    joint_labels = list(template.joint_label)
    coord_start = list(template.joint_q_start)

    def joint_coord(prim_path: str) -> int:
        if prim_path not in joint_labels:
            raise FileFormatError(f"{scene.source}: Newton's import has no joint {prim_path}")
        return coord_start[joint_labels.index(prim_path)]

    base = joint_coord(scene.base_joint_path)
    m = scene.manipulator
    fingers = np.array([joint_coord(f"{scene.manipulator_path}/joints/{valid_identifier(n)}") for n in m.joint_names],
                       dtype=np.int64)
    links = np.array([i for i, lab in enumerate(labels) if lab.startswith(scene.manipulator_path + "/")],
                     dtype=np.int64)
    objects = np.array([labels.index(p) for p in scene.object_paths], dtype=np.int64)
    for c in fingers:  # the fingers start where their drives hold them (the scene's q0), not at zero
        template.joint_q[c] = template.joint_target_q[c]

    builder = newton.ModelBuilder()
    newton.solvers.SolverMuJoCo.register_custom_attributes(builder)
    builder.replicate(template, worlds)
    model = builder.finalize(device=device)
    sim = SimModel(scene, model, worlds, np.arange(base, base + 6), fingers, template.joint_coord_count,
                   template.body_count, labels, links, objects, device)
    sim.initial_object_poses = _jitter_objects(sim, template, seed, jitter or Jitter())
    return sim


def _jitter_objects(sim: SimModel, template, seed: int, jitter: Jitter) -> np.ndarray:
    """Move each object's free joint by a seeded uniform offset per world; returns the poses ``[W, n_obj, 7]``."""
    import newton

    rng = np.random.default_rng(seed)
    q = sim.model.joint_q.numpy()
    child = list(template.joint_child)
    poses = np.zeros((sim.worlds, len(sim.object_bodies), 7))
    for k, body in enumerate(sim.object_bodies):
        start = template.joint_q_start[child.index(int(body))]
        offsets = jitter.offsets if jitter.offsets is not None else _draws(rng, jitter.xy, jitter.yaw, sim.worlds)
        for w in range(sim.worlds):
            c = w * sim.coords_per_world + start
            dx, dy, yaw = offsets[w % len(offsets)]
            q[c:c + 2] += (dx, dy)
            q[c + 3:c + 7] = quat_multiply(quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), np.array(yaw)),
                                           q[c + 3:c + 7])
            poses[w, k] = q[c:c + 7]
    sim.model.joint_q.assign(q)
    newton.eval_fk(sim.model, sim.model.joint_q, sim.model.joint_qd, sim.model)
    return poses


def make_solver(sim: SimModel, solver: str = DEFAULT_SOLVER):
    """The Newton solver for ``sim``: "mujoco" picks MuJoCo C for one world on the CPU, MuJoCo Warp otherwise."""
    import newton

    check_solver(solver)
    if solver == "mujoco":
        solver = "mujoco-c" if sim.worlds == 1 and sim.device == "cpu" else "mujoco-warp"
    if solver == "mujoco-c" and sim.worlds > 1:
        raise InputError(f"'mujoco-c' (MuJoCo C) simulates one world, not {sim.worlds}; use 'mujoco-warp' for more",
                         parameter="solver")
    if solver.startswith("mujoco"):  # elliptic cones, impratio and multi-point contacts hold grasps without creep
        nconmax = max(MJW_NCONMAX, CONTACTS_PER_SHAPE * sim.model.shape_count // sim.worlds)
        capacity = {"nconmax": nconmax} if solver == "mujoco-c" else {"njmax": 3 * nconmax, "nconmax": nconmax}
        return newton.solvers.SolverMuJoCo(sim.model, use_mujoco_cpu=solver == "mujoco-c", cone="elliptic",
                                           impratio=10.0, enable_multiccd=True, **capacity), solver
    cls = {"featherstone": newton.solvers.SolverFeatherstone, "xpbd": newton.solvers.SolverXPBD,
           "semi-implicit": newton.solvers.SolverSemiImplicit}[solver]
    return cls(sim.model), solver


def tick_targets(sim: SimModel, trajectories: list[Trajectory], times: np.ndarray) -> np.ndarray:
    """Joint targets ``[ticks, worlds, coords_per_world]`` sampled at each control tick: one trajectory for every
    world, or one per world; coordinates the trajectory does not drive keep the model's initial values."""
    initial = sim.model.joint_q.numpy().reshape(sim.worlds, sim.coords_per_world)
    targets = np.broadcast_to(initial, (len(times), *initial.shape)).copy()
    for w, trajectory in enumerate(trajectories):
        rows = slice(None) if len(trajectories) == 1 else w
        for k, t in enumerate(times):
            q, pose = trajectory.at(t)
            tick = targets[k]  # [worlds, coords]: one advanced index per assignment keeps numpy's axes in order
            tick[rows, sim.base_coords] = base_coordinates(pose, sim.scene.base0)
            tick[rows, sim.finger_coords] = q
    return targets


def _diverged(sim: SimModel, record: SimRecord, history: DeviceHistory, tick: int, control_every: int):
    """The ``SimulationDiverged`` of the first bad body at ``tick``, with the record up to it."""
    i = int(history.first_bad[tick:tick + 1].numpy()[0])
    world, body = divmod(i, sim.bodies_per_world)
    name = sim.body_labels[body]
    pose = record.body_q[-1][world, body]
    step = tick * control_every
    return SimulationDiverged(f"simulation diverged at step {step}: body {name} in world {world} has a NaN or "
                              f"exploding state (pose {pose.round(3).tolist()})", step, name, world, record)


class _Stepper:
    """Advances ``steps_per_tick`` solver steps per call, exporting contact forces on the last one.

    On CUDA the tick is captured once as a graph and replayed (an even number of steps, so the state buffers end
    where they started); on the CPU the steps run one by one.
    """

    def __init__(self, sim: SimModel, solver, state0, state1, control, dt: float, steps_per_tick: int,
                 contacts=None, observables=None, pipeline=None, before=None, after=None):
        self.args = (solver, state0, state1, control, dt, steps_per_tick, contacts, observables, pipeline)
        self.before, self.after = before, after  # device work around the steps: targets in, the record out
        self.graph = None
        if wp.get_device(sim.device).is_cuda and pipeline is None and steps_per_tick % 2 == 0:
            with wp.ScopedCapture(device=sim.device) as capture:
                self._run()
            self.graph = capture.graph

    def _run(self) -> None:
        solver, s0, s1, control, dt, n, contacts, observables, pipeline = self.args
        if self.before is not None:
            self.before()
        for k in range(n):
            if pipeline is not None:  # solvers without their own collision detection
                pipeline.collide(s0, contacts)
                solver.step(s0, s1, control, contacts, dt)
            elif k == n - 1 and observables is not None:
                solver.step(s0, s1, control, contacts, dt, observables=observables)
            else:
                solver.step(s0, s1, control, None, dt)
            s0, s1 = s1, s0
        self.args = (solver, s0, s1, control, dt, n, contacts, observables, pipeline)
        if self.after is not None:
            self.after(s0)

    @property
    def state(self):
        return self.args[1]

    def tick(self) -> None:
        if self.graph is not None:
            wp.capture_launch(self.graph)
        else:
            self._run()


@dataclass
class ContactExport:
    """How contacts reach the record: MuJoCo's contact export summed per link by Newton's ``SensorContact``, or,
    for solvers without one, a collision pipeline and no forces."""

    contacts: object
    sensor: object = None
    observables: object = None
    pipeline: object = None
    links: int = 0

    def forces(self, state) -> wp.array | None:
        """Total contact force ``[links]`` (vec3, N, world frame) on each manipulator link, updated on the device;
        None without a sensor."""
        if self.sensor is None:
            return None
        self.sensor.update(state, self.contacts, observables=self.observables)
        return self.sensor.total_force


def contact_export(sim: SimModel, solver, solver_name: str) -> ContactExport:
    import newton
    from newton.sensors import SensorContact

    links = [int(w * sim.bodies_per_world + b) for w in range(sim.worlds) for b in sim.link_bodies]
    if solver_name.startswith("mujoco"):
        sensor = SensorContact(sim.model, sensing_bodies=links, request_contact_attributes=False)
        contacts = newton.CollisionPipeline(sim.model, rigid_contact_max=solver.get_max_contact_count(),
                                            soft_contact_max=0).contacts()
        observables = solver.observables(kinds=sensor.solver_observable_kinds, contacts=contacts)
        return ContactExport(contacts, sensor, observables, links=len(links))
    warnings.warn(f"solver {solver_name}: contact forces are not exported by this solver; the record holds "
                  "poses only (contact_force is NaN)", stacklevel=3)
    pipeline = newton.CollisionPipeline(sim.model)
    return ContactExport(pipeline.contacts(), pipeline=pipeline, links=len(links))


DIVERGENCE_CHECK_TICKS = 25  # read the divergence flags every half second of simulated time


def _control_loop(stepper: _Stepper, history: DeviceHistory, ticks: int, bar, control_every: int) -> int | None:
    """Run ``ticks`` control ticks (each: targets in, steps, record out, all on the device); returns the first
    diverged tick, or None."""
    for tick in range(ticks):
        if tick % DIVERGENCE_CHECK_TICKS == 0 and (bad := history.first_diverged(tick)) is not None:
            return bad
        stepper.tick()
        bar.update(control_every)
    return history.first_diverged(ticks)


def _record(sim: SimModel, solver_name: str, history: DeviceHistory, times: np.ndarray, upto: int,
            has_forces: bool, loop_seconds: float) -> SimRecord:
    """The host record of ticks 0 … ``upto`` (one copy of each history)."""
    frames = upto + 1
    body_q = history.body_q[:frames].numpy().reshape(frames, sim.worlds, sim.bodies_per_world, 7)
    coords = history.joint_q[:frames].numpy().reshape(frames, sim.worlds, sim.coords_per_world)
    forces = history.force[:frames].numpy().reshape(frames, sim.worlds, len(sim.link_bodies), 3) if has_forces \
        else np.full((frames, sim.worlds, len(sim.link_bodies), 3), np.nan)
    return SimRecord(sim, solver_name, float(times[1] - times[0]) if len(times) > 1 else 0.0, times[:frames],
                     body_q, coords, forces, loop_seconds)


def _start_at_trajectories(sim: SimModel, trajectories: list[Trajectory]) -> None:
    """Place every world's base and fingers at its own trajectory's first sample (instead of the scene's pose)."""
    import newton

    sim.model.joint_q.assign(tick_targets(sim, trajectories, np.zeros(1))[0].ravel())
    newton.eval_fk(sim.model, sim.model.joint_q, sim.model.joint_qd, sim.model)


def simulate(scene, trajectory: Trajectory | list[Trajectory], solver: str = SimOptions.solver,
             worlds: int = SimOptions.worlds, seed: int = SimOptions.seed, jitter: Jitter | None = None,
             dt: float = SimOptions.dt, control_every: int = 10, device: str | None = None,
             progress: bool = False, sim: SimModel | None = None, start_at_trajectory: bool = False) -> SimRecord:
    """Simulate ``scene`` following ``trajectory`` for its duration; returns the ``SimRecord``.

    ``trajectory`` drives every world, or a list holds one trajectory per world (all of one duration);
    ``start_at_trajectory`` starts each world's base and fingers at its trajectory's first sample rather than at
    the scene's pose (worlds trying different grasps each start at their own pre-grasp pose).

    Control runs at ``1 / (control_every * dt)`` Hz (50 Hz by default): each tick samples the trajectory's targets
    (held between ticks), advances ``control_every`` physics steps, then records and checks the state. NaN or
    speeds over 50 m/s (500 rad/s) raise ``SimulationDiverged`` carrying the record so far. ``sim`` reuses a model
    from ``build_model``.
    """
    from tqdm import tqdm

    if not (dt > 0 and np.isfinite(dt)) or control_every < 1:
        raise InputError(f"dt must be > 0 and control_every >= 1, got dt={dt}, control_every={control_every}")
    trajectories = [trajectory] if isinstance(trajectory, Trajectory) else list(trajectory)
    if not trajectories or len({t.duration for t in trajectories}) != 1:
        raise InputError(f"expected one trajectory or one per world, all of one duration; got {len(trajectories)} "
                         f"lasting {sorted({t.duration for t in trajectories})} s")
    check_sim_time(trajectories[0].duration, "trajectory")
    sim = sim or build_model(scene, worlds, seed, jitter, device)
    if len(trajectories) not in (1, sim.worlds):
        raise InputError(f"expected one trajectory or one per world ({sim.worlds}), got {len(trajectories)}")
    if start_at_trajectory:
        _start_at_trajectories(sim, trajectories)
    newton_solver, solver_name = make_solver(sim, solver)
    export = contact_export(sim, newton_solver, solver_name)
    ticks = int(round(trajectories[0].duration / (dt * control_every)))
    check_records(sim.worlds, ticks, 2 * (7 * sim.model.body_count + 2 * sim.model.joint_coord_count) // sim.worlds,
                  sim.device, f"{sim.worlds} world(s) x {ticks} control ticks")
    times = np.arange(ticks + 1) * control_every * dt
    state0, state1, control = sim.model.state(), sim.model.state(), sim.model.control()
    with wp.ScopedDevice(sim.device):
        history = DeviceHistory.allocate(tick_targets(sim, trajectories, times[:-1]), sim.model.body_count,
                                         sim.model.joint_coord_count, export.links if export.sensor else 0,
                                         sim.device)

        def record(state):
            history.record(state, export.forces(state), MAX_LINEAR_SPEED, MAX_ANGULAR_SPEED)

        record(state0)  # tick 0: the initial state
        stepper = _Stepper(sim, newton_solver, state0, state1, control, dt, control_every, export.contacts,
                           export.observables, export.pipeline, before=lambda: history.load_targets(control),
                           after=record)
        bar = tqdm(total=ticks * control_every, desc=f"sim {solver_name} x{sim.worlds}", unit="step",
                   disable=None if progress else True)  # None: no bar when stderr is not a terminal
        start = time.perf_counter()  # the control loop alone: the CUDA graph is captured above
        with warnings.catch_warnings():  # a contact export that overflows is said once per run, not every step
            warnings.filterwarnings("once", message="MuJoCo contact count")
            bad = _control_loop(stepper, history, ticks, bar, control_every)
        wp.synchronize_device(sim.device)
        seconds = time.perf_counter() - start
        bar.close()
    record = _record(sim, solver_name, history, times, ticks if bad is None else bad, export.sensor is not None,
                     seconds)
    if bad is not None:
        raise _diverged(sim, record, history, bad, control_every)
    return record


