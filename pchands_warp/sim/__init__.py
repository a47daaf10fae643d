"""Scenes (USD), Newton simulation of many worlds, trajectories and records."""

from pchands_warp.core.lazy import lazy_exports

_EXPORTS = {
    "Gains": "pchands_warp.sim.scene",
    "PlacedObject": "pchands_warp.sim.scene",
    "Scene": "pchands_warp.sim.scene",
    "bundled_scenes": "pchands_warp.sim.scene",
    "SceneStage": "pchands_warp.sim.stage",
    "open_scene": "pchands_warp.sim.stage",
    "Trajectory": "pchands_warp.sim.trajectory",
    "hold": "pchands_warp.sim.trajectory",
    "load_trajectory": "pchands_warp.sim.trajectory",
    "validate": "pchands_warp.sim.trajectory",
    "SimRecord": "pchands_warp.sim.record",
    "Jitter": "pchands_warp.sim.runner",
    "SimulationDiverged": "pchands_warp.sim.runner",
    "build_model": "pchands_warp.sim.runner",
    "simulate": "pchands_warp.sim.runner",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
