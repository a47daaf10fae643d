"""`pchands profile sim`: environment-steps per second against the number of worlds, per device and solver.

Each row times the same model twice in one process: a bare Newton loop (``solver.step`` only, the baseline) and
``simulate`` (targets from the trajectory every step, state recorded and checked every ``record_every`` steps), and
prints the project's overhead as a ratio.
"""

from __future__ import annotations

import time

import numpy as np

from .sim import build_model, make_solver, simulate
from .tasks import grasp_scene

DEFAULT_WORLDS = (1, 16)


def _bare_steps(sim, solver_name: str, steps: int, dt: float) -> float:
    import warp as wp

    solver, _ = make_solver(sim, solver_name)
    model = sim.model
    s0, s1, control = model.state(), model.state(), model.control()
    for _ in range(5):  # warm-up (kernel loads, first MuJoCo data transfer)
        solver.step(s0, s1, control, None, dt)
        s0, s1 = s1, s0
    wp.synchronize_device(sim.device)
    start = time.perf_counter()
    for _ in range(steps):
        solver.step(s0, s1, control, None, dt)
        s0, s1 = s1, s0
    wp.synchronize_device(sim.device)
    return time.perf_counter() - start


def profile_sim(worlds=DEFAULT_WORLDS, device=None, solver: str = "mujoco", steps: int = 200, dt: float = 0.002,
                manipulator: str = "allegro_hand_right", obj: str = "mustard_bottle") -> list[dict]:
    """One row per world count: bare and project env-steps/s, and the overhead ratio."""
    scene, keys, _ = grasp_scene(manipulator, obj)
    rows = []
    for n in worlds:
        sim = build_model(scene, worlds=n, device=device)
        m = sim.scene.manipulator
        trajectory = keys.trajectory(m)
        warm = simulate(sim.scene, trajectory, solver=solver, dt=dt, sim=sim)
        name = warm.solver
        bare = _bare_steps(sim, name, steps, dt)
        short = type(trajectory)(np.array([0.0, steps * dt]), trajectory.joint_targets[:2], trajectory.base_poses[:2])
        ours = simulate(sim.scene, short, solver=solver, dt=dt, sim=sim).loop_seconds
        rows.append({"manipulator": m.name, "worlds": n, "device": sim.device, "solver": name, "steps": steps,
                     "bare_env_steps_per_s": n * steps / bare, "env_steps_per_s": n * steps / ours,
                     "overhead": ours / bare - 1.0})
    return rows


def format_sim_rows(rows: list[dict]) -> str:
    lines = [f"{'manipulator':<20} {'device':<8} {'solver':<12} {'worlds':>6} {'bare steps/s':>13} "
             f"{'pchands steps/s':>15} {'overhead':>9}"]
    for r in rows:
        lines.append(f"{r['manipulator']:<20} {r['device']:<8} {r['solver']:<12} {r['worlds']:>6} "
                     f"{r['bare_env_steps_per_s']:>13,.0f} {r['env_steps_per_s']:>15,.0f} {r['overhead']:>8.1%}")
    return "\n".join(lines)
