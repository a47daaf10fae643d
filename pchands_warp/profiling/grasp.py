"""`pchands profile grasp`: candidate grasps optimised per second, batched against one candidate at a time, and
the time to a lift-ready grasp (optimisation, exact energies, pre-grasp and squeeze plans) for one pair."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator

from pchands_warp.core.device import resolve_device
from pchands_warp.grasp.problem import GraspProblem
from pchands_warp.grasp.synthesis import synthesize
from pchands_warp.grasp.target import GraspObject
from pchands_warp.io.library import as_manipulator
from pchands_warp.optim import minimize
from pchands_warp.profiling.options import GraspProfile

BASELINE_STEPS = 20  # steps timed for the one-candidate baseline (scaled to the full run)


def _optimise_seconds(m, obj: GraspObject, candidates: int, steps: int, cuda_graph: bool = False) -> float:
    problem = GraspProblem(m, obj)
    params = problem.initial(candidates, seed=0)
    return minimize(problem.objective(), params, steps=steps, lr=0.02, log_every=max(steps, 1),
                    cuda_graph=cuda_graph).seconds


def profile_grasp(manipulator=GraspProfile.manipulator, obj=GraspProfile.object, candidates=GraspProfile.candidates,
                  steps: int = GraspProfile.steps, device=None) -> Iterator[dict]:
    """Yields, each as soon as it is measured, one row per batch size: optimisation seconds as ``synthesize``
    runs it (on CUDA one captured step replayed, its capture included), candidates/s, the ratio against
    optimising the same candidates one at a time (its per-step time from ``BASELINE_STEPS`` eager steps of one
    candidate) and, on CUDA, against the same batch run eagerly; then one row with the time to a lift-ready grasp
    set (``synthesize``, 64 candidates)."""
    device = resolve_device(device)
    graph = device.startswith("cuda")
    m = as_manipulator(manipulator)
    target = GraspObject(obj, device)
    _optimise_seconds(m, target, 2, 2)  # compile and warm every kernel
    one = _optimise_seconds(m, target, 1, BASELINE_STEPS) / BASELINE_STEPS
    for n in candidates:
        seconds = _optimise_seconds(m, target, n, steps, cuda_graph=graph)
        row = {"manipulator": m.name, "object": target.name, "device": device, "candidates": n, "steps": steps,
               "seconds": seconds, "candidates_per_s": n / seconds, "vs_one_at_a_time": n * one * steps / seconds}
        if graph:
            row["vs_eager"] = _optimise_seconds(m, target, n, steps) / seconds
        yield row
    start = time.perf_counter()
    grasps = synthesize(m, obj, candidates=64, steps=steps, device=device)
    yield {"manipulator": m.name, "object": target.name, "device": device, "candidates": 64, "steps": steps,
           "lift_ready_seconds": time.perf_counter() - start, "best_energy": float(grasps.total[0])}


def format_grasp_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield (f"{'manipulator':>20} {'object':>16} {'device':>7} {'cand.':>6} {'steps':>5} {'seconds':>8} "
           f"{'cand./s':>8} {'vs one at a time':>16} {'graph vs eager':>14}")
    for r in rows:
        if "lift_ready_seconds" in r:
            yield (f"{r['manipulator']:>20} {r['object']:>16} {r['device']:>7} {r['candidates']:>6} "
                   f"{r['steps']:>5} lift-ready grasp set in {r['lift_ready_seconds']:.1f} s "
                   f"(best energy {r['best_energy']:.4g})")
            continue
        yield (f"{r['manipulator']:>20} {r['object']:>16} {r['device']:>7} {r['candidates']:>6} "
               f"{r['steps']:>5} {r['seconds']:8.2f} {r['candidates_per_s']:8.1f} "
               f"{r['vs_one_at_a_time']:15.1f}x" + (f" {r['vs_eager']:13.1f}x" if "vs_eager" in r else ""))
