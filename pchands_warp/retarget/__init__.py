"""Human demonstrations to robot trajectories: point space (Zero-shot dexterity report §0.2) or IK, refinement against
the object (RoboEdit supp. §A.2), replay in Newton."""

from pchands_warp.core.lazy import lazy_exports

_EXPORTS = {
    "HandMotion": "pchands_warp.retarget.motion",
    "MotionError": "pchands_warp.retarget.motion",
    "load_motion": "pchands_warp.retarget.motion",
    "RetargetRun": "pchands_warp.retarget.pipeline",
    "run": "pchands_warp.retarget.pipeline",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
