"""What ``pchands grasp`` writes beside ``grasps.npz``: a USD stage of the best grasps on the object (one copy of
object and hand per grasp, side by side) and a PNG of the optimisation (per-term energies over the steps, and the
ranked candidates' energies)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from pxr import Sdf, UsdGeom

from pchands_warp.grasp.options import GraspOutputOptions
from pchands_warp.io.objects import object_stage_path
from pchands_warp.io.stage import add_posed_manipulator, copy_default_prim, new_stage, set_pose
from pchands_warp.io.usd import USD_SUFFIXES, manipulator_stage
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.manipulator import Manipulator

SPACING = 0.35  # m between the copies in the stage


def grasp_stage(m: Manipulator, obj, grasps, count: int = GraspOutputOptions.show):
    """An in-memory stage: ``/Grasps/grasp_<rank>`` holds the object and the hand at that grasp, the copies
    ``SPACING`` apart along x."""
    stage = new_stage(physics=False)
    root = UsdGeom.Xform.Define(stage, "/Grasps")
    stage.SetDefaultPrim(root.GetPrim())
    with tempfile.TemporaryDirectory() as tmp:
        source = m
        if Path(m.source).suffix.lower() not in USD_SUFFIXES:  # a URDF or MJCF model: compose its stage
            path = Path(tmp) / "manipulator.usda"
            manipulator_stage(m).GetRootLayer().Export(str(path))
            source = _with_source(m, str(path))
        count = min(count, len(grasps))
        result = fk(m, np.asarray(grasps.q[:count], np.float32), device="cpu")
        for k in range(count):
            group = Sdf.Path(f"/Grasps/grasp_{k}")
            UsdGeom.Xform.Define(stage, group)
            set_pose(stage.GetPrimAtPath(group), (k * SPACING, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))
            copy_default_prim(object_stage_path(obj), stage, group.AppendChild("object"), "object")
            add_posed_manipulator(stage, group.AppendChild("hand"), source, result.body_pos[k], result.body_quat[k],
                                  grasps.poses[k])
    return stage


def _with_source(m: Manipulator, source: str) -> Manipulator:
    from dataclasses import replace

    return replace(m, source=source)


def grasp_figure(grasps, m: Manipulator):
    """Two panels: the batch-mean weighted energy of each term per logged step, and the ranked candidates' total
    energies (approach clear or not)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 4))
    left, right = fig.subplots(1, 2)
    steps = np.asarray(grasps.history.get("step", []))
    for term, weight in grasps.weights.items():
        values = weight * np.asarray(grasps.history.get(term, []))
        if len(values) and np.any(values > 0):
            left.semilogy(steps, np.maximum(values, 1e-12), label=f"{term} (x{weight:g})")
    left.set_xlabel("optimisation step")
    left.set_ylabel("weighted energy, batch mean")
    left.set_title(f"{m.name} on {grasps.object}: {len(grasps)} candidates ({grasps.space} space)")
    left.legend(fontsize=7)
    ranks = np.arange(len(grasps))
    clear = np.asarray(grasps.approach_clear, bool)
    right.semilogy(ranks[clear], grasps.total[clear], "o", ms=3, label="approach clear")
    right.semilogy(ranks[~clear], grasps.total[~clear], "x", ms=4, label="approach blocked")
    right.set_xlabel("rank")
    right.set_ylabel("total weighted energy")
    right.set_title("ranked candidates")
    right.legend(fontsize=7)
    fig.tight_layout()
    return fig
