"""`pchands profile sim`: environment-steps per second against the number of worlds, per device and solver.

Each row times the same model twice in one process: a bare Newton loop (``solver.step`` only, stepped as
``simulate`` steps, CUDA graphs included: the baseline) and ``simulate`` (targets from the trajectory, state
recorded, checked and contact forces exported once per control tick), and prints the project's overhead.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator

import numpy as np

from pchands_warp.profiling.options import SimProfile
from pchands_warp.sim.options import DEFAULT_SOLVER, SimOptions
from pchands_warp.sim.runner import SimulationDiverged, _Stepper, build_model, make_solver, simulate
from pchands_warp.tasks.carry import grasp_scene


def _bare_steps(sim, solver_name: str, steps: int, dt: float, control_every: int) -> float:
    """Seconds for ``steps`` bare solver steps, stepped as ``simulate`` steps them (graphs on CUDA)."""
    import newton
    import warp as wp

    solver, _ = make_solver(sim, solver_name)
    model = sim.model
    pipeline = None if solver_name.startswith("mujoco") else newton.CollisionPipeline(model)
    with wp.ScopedDevice(sim.device):
        stepper = _Stepper(sim, solver, model.state(), model.state(), model.control(), dt, control_every,
                           contacts=pipeline and pipeline.contacts(), pipeline=pipeline)
        wp.synchronize_device(sim.device)
        start = time.perf_counter()  # from the first tick, as ``simulate``'s loop_seconds
        for _ in range(steps // control_every):
            stepper.tick()
        wp.synchronize_device(sim.device)
    return time.perf_counter() - start


def profile_sim(worlds=SimProfile.worlds, device=None, solver: str = DEFAULT_SOLVER, steps: int = SimProfile.steps,
                dt: float = SimOptions.dt,
                control_every: int = 10,
                manipulator: str = "allegro_hand_right", obj: str = "mustard_bottle") -> Iterator[dict]:
    """Yields one row per world count as soon as it is measured: bare and project env-steps/s, and the overhead
    ratio."""
    scene, keys, _ = grasp_scene(manipulator, obj)
    for n in worlds:
        sim = build_model(scene, worlds=n, device=device)
        m = sim.scene.manipulator
        trajectory = keys.trajectory(m)  # its first keyframes hold the hand at the pre-grasp pose
        short = type(trajectory)(np.array([0.0, steps * dt]), trajectory.joint_targets[:2], trajectory.base_poses[:2])
        try:
            name = simulate(sim.scene, short, solver=solver, dt=dt, sim=sim,
                            control_every=control_every).solver  # warm-up
        except SimulationDiverged as err:
            yield {"manipulator": m.name, "worlds": n, "device": sim.device, "solver": solver,
                   "diverged": f"diverged at step {err.step} ({dt * 1e3:g} ms steps)"}
            continue
        bare = _bare_steps(sim, name, steps, dt, control_every)
        ours = simulate(sim.scene, short, solver=solver, dt=dt, sim=sim, control_every=control_every).loop_seconds
        yield {"manipulator": m.name, "worlds": n, "device": sim.device, "solver": name, "steps": steps,
               "bare_env_steps_per_s": n * steps / bare, "env_steps_per_s": n * steps / ours,
               "overhead": ours / bare - 1.0}


def format_sim_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield (f"{'manipulator':<20} {'device':<8} {'solver':<12} {'worlds':>6} {'bare steps/s':>13} "
           f"{'pchands steps/s':>15} {'overhead':>9}")
    for r in rows:
        if "diverged" in r:
            yield f"{r['manipulator']:<20} {r['device']:<8} {r['solver']:<12} {r['worlds']:>6}   {r['diverged']}"
            continue
        yield (f"{r['manipulator']:<20} {r['device']:<8} {r['solver']:<12} {r['worlds']:>6} "
               f"{r['bare_env_steps_per_s']:>13,.0f} {r['env_steps_per_s']:>15,.0f} {r['overhead']:>8.1%}")
