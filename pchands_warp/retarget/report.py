"""What a retargeting run writes: ``q.npy [T, dof]`` (joint_names order), ``base_pose.npy [T, 7]``, a
time-sampled USD stage (the human's nine points, the robot's fingertip targets, the robot and the object), a PNG
of the per-frame errors and ``metrics.json``; all renamed into place together (``io.files.save_all``)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from pxr import Sdf, Usd, UsdGeom, Vt

from pchands_warp.io.files import check_output, check_output_dir, save_all, write_png, write_stage
from pchands_warp.io.objects import object_stage_path
from pchands_warp.io.stage import (
    add_posed_manipulator,
    copy_default_prim,
    define_points,
    gf_pose_matrix,
    new_stage,
    set_time_range,
    valid_identifier,
)
from pchands_warp.kinematics.fk import fk
from pchands_warp.retarget.metrics import penetration_depth
from pchands_warp.retarget.pipeline import RetargetRun

OUTPUTS = ("q.npy", "base_pose.npy", "retarget.usda", "errors.png", "metrics.json")
WORLD = Sdf.Path("/World")


def timed_points(stage, path: Sdf.Path, points: np.ndarray, width: float, color) -> None:
    """A points prim with one time sample per frame of ``points [T, P, 3]``."""
    prim = define_points(stage, path, points[0], width, color)
    attr = prim.GetPointsAttr()
    for t, p in enumerate(points):
        attr.Set(Vt.Vec3fArray.FromNumpy(np.asarray(p, dtype=np.float32)), Usd.TimeCode(t))


def retarget_stage(result: RetargetRun) -> Usd.Stage:
    """The run as a time-sampled stage: /World/Human (nine points), /World/Targets (fingertip targets), the robot
    (final trajectory) and the object at its demonstrated pose."""
    motion, r = result.motion, result.final
    stage = new_stage(physics=False)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, WORLD).GetPrim())
    set_time_range(stage, len(motion), motion.fps)
    timed_points(stage, WORLD.AppendChild("Human"), motion.nine_points, 0.008, (0.95, 0.55, 0.1))
    timed_points(stage, WORLD.AppendChild("Targets"), r.targets, 0.006, (0.1, 0.6, 0.95))
    posed = fk(r.manipulator, r.q.astype(np.float32), device="cpu")
    add_posed_manipulator(stage, WORLD.AppendChild(valid_identifier(r.manipulator.name)), r.manipulator,
                          posed.body_pos, posed.body_quat, r.base_pose)
    if motion.object is not None:
        dest = copy_default_prim(object_stage_path(motion.object), stage, WORLD.AppendChild("Object"), "the object")
        xf = UsdGeom.Xformable(stage.GetPrimAtPath(dest))
        xf.ClearXformOpOrder()
        op = xf.AddTransformOp()
        for t, pose in enumerate(motion.object_pose):
            op.Set(gf_pose_matrix(pose[:3], pose[3:]), Usd.TimeCode(t))
    return stage


def error_figure(result: RetargetRun) -> Figure:
    """Per-frame fingertip error and (with an object) penetration depth of the kinematic and refined trajectories."""
    runs = {f"kinematic ({result.kinematic.method})": result.kinematic}
    if result.refinement is not None:
        runs["refined"] = result.refinement.retargeted
    panels = 2 if result.obj is not None else 1
    fig = Figure(figsize=(8, 3 * panels), layout="constrained")
    axes = fig.subplots(panels, 1, squeeze=False)[:, 0]
    t = result.motion.time
    for label, r in runs.items():
        axes[0].plot(t, 1e3 * r.error.mean(axis=1), label=label)
        if panels == 2:
            axes[1].plot(t, 1e3 * penetration_depth(r, result.obj), label=label)
    axes[0].set(title=f"{result.kinematic.manipulator.name}: fingertip distance from its target (mean of 5)",
                xlabel="time (s)", ylabel="error (mm)")
    if panels == 2:
        axes[1].set(title=f"deepest point of the collision shapes inside {result.motion.object}", xlabel="time (s)",
                    ylabel="penetration (mm)")
    for ax in axes:
        ax.legend()
        ax.grid(alpha=0.3)
    return fig


def _npy(array: np.ndarray):
    def write(file: str) -> None:
        with open(file, "wb") as handle:  # np.save would append '.npy' to the temporary's name
            np.save(handle, array)

    return write


def write_outputs(result: RetargetRun, out, overwrite: bool = False, inputs=()) -> list[Path]:
    """Write the outputs (module docstring) to the folder ``out``, whole or not at all."""
    out = check_output_dir(out, inputs, overwrite)
    for name in OUTPUTS:
        check_output(out / name, Path(name).suffix, inputs, overwrite)
    r = result.final
    fig = error_figure(result)
    stage = retarget_stage(result)
    text = json.dumps(result.metrics, indent=1) + "\n"
    return save_all({
        out / "q.npy": _npy(r.q),
        out / "base_pose.npy": _npy(r.base_pose),
        out / "retarget.usda": lambda tmp: write_stage(stage, tmp),
        out / "errors.png": lambda tmp: write_png(fig, tmp),
        out / "metrics.json": lambda tmp: Path(tmp).write_text(text),
    })

