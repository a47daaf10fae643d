"""What a registration writes, whole or not at all (``io/files.py``): ``registered.ply`` (the registered
surface), ``registered.usda`` (template at rest, target, and the result colour-coded by error), ``params.npz``
(q by joint name, base pose, offsets) and ``energies.png`` (every term per iteration)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pchands_warp.registration.register import Registration

OUTPUT_NAMES = ("registered.ply", "registered.usda", "params.npz", "energies.png")
ERROR_SCALE = 0.002  # m: the colour scale's top (red)
UNMATCHED = (0.6, 0.6, 0.6)  # template vertices with no target point near them


def error_colors(distance: np.ndarray, scale: float = ERROR_SCALE) -> np.ndarray:
    """RGB ``[N, 3]`` in [0, 1] of distances: green at 0 through yellow to red at ``scale`` and beyond."""
    t = np.clip(np.asarray(distance, dtype=np.float64) / scale, 0.0, 1.0)[:, None]
    return np.where(t < 0.5, np.array([0.1, 0.8, 0.2]) + 2 * t * np.array([0.85, 0.1, -0.1]),
                    np.array([0.95, 0.9, 0.1]) + (2 * t - 1) * np.array([0.0, -0.8, 0.0]))


def vertex_errors(reg: Registration, radius: float = 2 * ERROR_SCALE) -> np.ndarray:
    """Each registered vertex's distance to its nearest target point, NaN beyond ``radius`` (unseen)."""
    from pchands_warp.physics.nearest import NearestPoints

    index, distance = NearestPoints(reg.target.points, radius, device="cpu").query(reg.vertices)
    return np.where(index >= 0, distance, np.nan)


def result_stage(reg: Registration):
    """A stage with ``/World/Template`` (the canonical surface, grey), ``/World/Target`` (the points coloured by
    their distance to the result) and ``/World/Registered`` (coloured by each vertex's distance to the target;
    grey where no target point is near)."""
    from pxr import UsdGeom, Vt

    from pchands_warp.io.stage import define_mesh, new_stage

    stage = new_stage(physics=False)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    template = reg.template
    define_mesh(stage, "/World/Template", template.surface_nodes, template.faces, color=(0.7, 0.7, 0.75))
    errors = vertex_errors(reg)
    colors = np.where(np.isnan(errors)[:, None], np.array(UNMATCHED), error_colors(np.nan_to_num(errors)))
    define_mesh(stage, "/World/Registered", reg.vertices, reg.faces, vertex_colors=colors)
    points = UsdGeom.Points.Define(stage, "/World/Target")
    points.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(reg.target.points.astype(np.float32)))
    points.CreateWidthsAttr(Vt.FloatArray([0.001] * len(reg.target.points)))
    primvar = points.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
    primvar.Set(Vt.Vec3fArray.FromNumpy(error_colors(reg.target_distance).astype(np.float32)))
    world.GetPrim().SetCustomDataByKey("pchands:errorScaleMetres", ERROR_SCALE)
    return stage


def energies_figure(reg: Registration):
    """Every term's energy per iteration across the stages (log scale), stages marked."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.5))
    ax = fig.add_subplot()
    offset, colours = 0, {}
    for entry in reg.history:
        h = entry["history"]
        steps = np.asarray(h["step"]) + offset
        for name, values in h.items():
            if name in ("step", "total"):
                continue
            label = None if name in colours else name
            colours.setdefault(name, f"C{len(colours) % 10}")
            values = np.asarray(values)
            ax.plot(steps, np.where(values > 0, values, np.nan), color=colours[name], label=label)
        ax.axvline(offset, color="0.8", lw=0.8)
        ax.text(offset, 1.0, f" {entry['stage']['name']}", transform=ax.get_xaxis_transform(), va="top", fontsize=7)
        offset += entry["stage"]["steps"]
    ax.set_yscale("log")
    ax.set_xlabel("iteration (all stages)")
    ax.set_ylabel("energy (term units, unweighted)")
    ax.set_title(f"Registration of {reg.template.name}: energy per term")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def params_arrays(reg: Registration) -> dict:
    """``params.npz`` arrays: ``joint_names``, ``q``, ``position``, ``rotation [3, 3]``, ``quaternion`` (x, y, z,
    w), ``offsets [N, 3]`` (empty for rigid templates), ``surface_error_mm``, ``seconds``, ``template``."""
    from pchands_warp.core.transforms import quat_from_matrix

    return {"joint_names": np.array(reg.template.joint_names), "q": reg.q, "position": reg.position,
            "rotation": reg.rotation, "quaternion": quat_from_matrix(reg.rotation),
            "offsets": reg.offsets if reg.offsets is not None else np.zeros((0, 3)),
            "surface_error_mm": np.float64(reg.surface_error_mm), "seconds": np.float64(reg.seconds),
            "template": np.array(reg.template.name)}


@dataclass(frozen=True)
class RegistrationSummary:
    """One registration in brief: the template's name, the target's source, the joint angles by name, the mean
    surface error (mm), the seconds it took and the files written."""

    template: str
    target: str | None
    joint_angles: dict[str, float]
    surface_error_mm: float
    seconds: float
    outputs: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"template": self.template, "target": self.target, "joint_angles": dict(self.joint_angles),
                "surface_error_mm": self.surface_error_mm, "seconds": self.seconds, "outputs": list(self.outputs)}


def summary(reg: Registration, outputs=()) -> RegistrationSummary:
    """The summary of one registration (``to_json()``: what ``pchands register --json`` prints)."""
    return RegistrationSummary(reg.template.name, reg.target.source, reg.joint_angles, reg.surface_error_mm,
                               reg.seconds, tuple(str(p) for p in outputs))


def save_registration(reg: Registration, out_dir, overwrite: bool = False, inputs=()) -> list[Path]:
    """Write the four outputs into ``out_dir`` together (all renamed into place once every one is written)."""
    import trimesh

    from pchands_warp.io.files import check_output, check_output_dir, save_all, write_npz, write_png, write_stage

    out_dir = check_output_dir(out_dir, inputs, overwrite)
    paths = {name: check_output(out_dir / name, Path(name).suffix, inputs, overwrite) for name in OUTPUT_NAMES}
    errors = vertex_errors(reg)
    mesh = trimesh.Trimesh(reg.vertices, reg.faces, process=False)
    mesh.visual.vertex_colors = np.round(255 * np.where(np.isnan(errors)[:, None], np.array(UNMATCHED), error_colors(
        np.nan_to_num(errors)))).astype(np.uint8)
    stage, fig = result_stage(reg), energies_figure(reg)
    return save_all({
        paths["registered.ply"]: lambda tmp: mesh.export(tmp, file_type="ply"),
        paths["registered.usda"]: lambda tmp: write_stage(stage, tmp),
        paths["params.npz"]: lambda tmp: write_npz(tmp, params_arrays(reg)),
        paths["energies.png"]: lambda tmp: write_png(fig, tmp),
    })


def summary_json(data: dict) -> str:
    """``data`` (a result's ``to_json()``) as indented JSON."""
    return json.dumps(data, indent=2, sort_keys=False)
