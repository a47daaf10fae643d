"""The lift task with the fingers closing along a synergy model's PC1 (Puang et al. 2025: one synergy drives every
manipulator)."""

from __future__ import annotations

from pchands_warp.synergy.model import SynergyModel
from pchands_warp.synergy.options import SynergyReportOptions
from pchands_warp.tasks.carry import lift
from pchands_warp.tasks.result import TaskResult

LIFT_SPAN = 3.0


def lift_along_pc1(model: SynergyModel, names: list[str], obj: str = SynergyReportOptions.object,
                   span: float = LIFT_SPAN, worlds: int = SynergyReportOptions.lift_worlds, seed: int = 0,
                   device: str | None = None) -> dict[str, TaskResult]:
    """The lift task with the fingers closing along PC1, from −span σ to +span σ, decoded by IK.

    The default span, ±3σ, covers the data's s₁ (1st to 99th percentile about −2.2σ … +2.9σ on the hands): at
    ±1.5σ a hand's decoded open pose is still half flexed and its fingers strike the object on the approach.
    Returns each manipulator's lift result, by name.
    """
    ends = model.pc1_sweep(2, span)
    results = {}
    for name in names:
        q_open, q_closed = model.decode(name, ends)
        results[name] = lift(manipulator=model.manipulators[model.index(name)], obj=obj, worlds=worlds, seed=seed,
                             device=device,
                             closing=(q_open, q_closed))
    return results
