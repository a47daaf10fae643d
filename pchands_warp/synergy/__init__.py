"""PCHands postural synergies (Puang et al. 2025): anchors, CVAE, PCA, end-effector alignment, reports."""

from pchands_warp.core.lazy import lazy_exports

_EXPORTS = {
    "SynergyModel": "pchands_warp.synergy.model",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
