"""Grasp synthesis: batched grasp optimisation over the kernel terms, ranking and execution plans."""

from pchands_warp.core.lazy import lazy_exports

_EXPORTS = {
    "GraspSet": "pchands_warp.grasp.synthesis",
    "synthesize": "pchands_warp.grasp.synthesis",
    "GraspObject": "pchands_warp.grasp.target",
    "GraspProblem": "pchands_warp.grasp.problem",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
