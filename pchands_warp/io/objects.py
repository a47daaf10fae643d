"""Rigid objects as USD stages: a visual mesh, convex collision parts, mass properties and friction.

Layout of an object stage (``pchands:format`` on the default prim marks it)::

    /<name>                 Xform, PhysicsRigidBodyAPI + PhysicsMassAPI; origin at the bottom centre of the parts
    /<name>/visual          Mesh, render purpose, no collision
    /<name>/collision_<k>   Mesh, guide purpose, PhysicsCollisionAPI + MeshCollisionAPI (convexHull), bound material
    /<name>/material        Material with PhysicsMaterialAPI (friction, restitution, density unused)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from pxr import Usd, UsdGeom, UsdPhysics

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.io.convex import convex_parts, read_mesh
from pchands_warp.io.files import check_output, save_stage_atomically
from pchands_warp.io.library import bundled_names, bundled_or_path
from pchands_warp.io.stage import (
    bind_physics_material,
    define_mesh,
    friction_material,
    new_stage,
    open_stage,
    set_custom,
    valid_identifier,
    write_mass,
)

FORMAT = "pchands_warp.object/1"
MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".off")
DEFAULT_FRICTION = 0.8


@dataclass
class ObjectInfo:
    """What the scene and the tasks need to know of an object stage: its name, file, height and radius."""

    name: str
    path: Path
    mass: float
    height: float  # metres from the object origin (bottom centre) to its top
    radius: float  # largest horizontal distance of a collision vertex from the vertical axis through the origin


def bundled_objects() -> list[str]:
    """Names of the objects bundled under ``stages_usd/objects``."""
    return bundled_names("objects")


def mass_properties(parts: list[trimesh.Trimesh], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass ``[3]`` and inertia ``[3, 3]`` about it of the union of convex ``parts`` at uniform density."""
    volumes = np.array([p.volume for p in parts])
    if np.any(volumes <= 0):
        raise InputError("a convex collision part has no volume (is it closed and outward-facing?)")
    density = mass / volumes.sum()
    com = sum(p.center_mass * v for p, v in zip(parts, volumes)) / volumes.sum()
    inertia = np.zeros((3, 3))
    for p, v in zip(parts, volumes):
        d = p.center_mass - com
        inertia += p.moment_inertia * density + density * v * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def _check_material(name: str, mass: float, friction: float) -> None:
    if not (np.isfinite(mass) and mass > 0):
        raise InputError(f"{name}: mass must be a positive number of kilograms, got {mass}")
    if not (np.isfinite(friction) and friction >= 0):
        raise InputError(f"{name}: friction must be a non-negative number, got {friction}")


def write_object_stage(path, name: str, visual: trimesh.Trimesh, parts: list[trimesh.Trimesh], mass: float,
                       friction: float = DEFAULT_FRICTION, source: str = "", overwrite: bool = False) -> Path:
    """Write an object stage (layout in the module docstring); meshes are moved so the origin is the bottom centre."""
    _check_material(name, mass, friction)
    if not parts:
        raise InputError(f"{name}: an object needs at least one convex collision part")
    path = check_output(path, ".usda", overwrite=overwrite)
    lo, hi = np.min([p.bounds[0] for p in parts], axis=0), np.max([p.bounds[1] for p in parts], axis=0)
    shift = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    parts = [p.copy().apply_translation(shift) for p in parts]
    visual = visual.copy().apply_translation(shift)
    com, inertia = mass_properties(parts, mass)

    stage = new_stage()
    root = UsdGeom.Xform.Define(stage, "/" + valid_identifier(name))
    stage.SetDefaultPrim(root.GetPrim())
    prim = root.GetPrim()
    for attr, value in (("format", FORMAT), ("name", name), ("source", source)):
        set_custom(prim, f"pchands:{attr}", value)
    UsdPhysics.RigidBodyAPI.Apply(prim)
    write_mass(prim, mass, com, inertia)
    material = friction_material(stage, root.GetPath().AppendChild("material"), friction)
    define_mesh(stage, root.GetPath().AppendChild("visual"), visual.vertices, visual.faces, UsdGeom.Tokens.render)
    for k, part in enumerate(parts):
        gprim = define_mesh(stage, root.GetPath().AppendChild(f"collision_{k}"), part.vertices, part.faces,
                            UsdGeom.Tokens.guide)
        UsdPhysics.CollisionAPI.Apply(gprim.GetPrim())
        UsdPhysics.MeshCollisionAPI.Apply(gprim.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.convexHull)
        bind_physics_material(gprim.GetPrim(), material)
    return save_stage_atomically(stage, path)


def import_mesh_object(mesh_path, out_dir, mass: float, name: str | None = None,
                       friction: float = DEFAULT_FRICTION, overwrite: bool = False) -> Path:
    """Turn a mesh file (OBJ/STL/PLY/GLB/OFF, metres, z up) into an object stage ``<out_dir>/<name>.usda``.

    Convex parts: the hull, or CoACD parts where it overfills the mesh (``io.convex``), cached next to the stage
    (``out_dir/.coacd``). An existing stage is replaced only with ``overwrite``.
    """
    mesh_path = Path(mesh_path)
    _check_material(name or mesh_path.stem, mass, friction)
    if mesh_path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"{mesh_path}: unsupported mesh format (expected one of {', '.join(MESH_SUFFIXES)})")
    if not mesh_path.is_file():
        raise FileNotFoundError(f"{mesh_path}: no such mesh file")
    mesh = read_mesh(mesh_path, "the object mesh")
    name = name or mesh_path.stem
    out = check_output(Path(out_dir) / f"{valid_identifier(name)}.usda", ".usda", inputs=[mesh_path],
                       overwrite=overwrite)
    parts = [trimesh.Trimesh(v, f) for v, f in convex_parts(mesh.vertices, mesh.faces, Path(out_dir) / ".coacd")]
    return write_object_stage(out, name, mesh, parts, mass, friction, source=str(mesh_path), overwrite=overwrite)


def object_stage_path(name_or_path) -> Path:
    """The stage of a bundled object by name, or a given object stage path."""
    return bundled_or_path(name_or_path, "objects", "object")


def _object_stage(path: Path) -> Usd.Stage:
    stage = open_stage(path)
    prim = stage.GetDefaultPrim()
    if not prim or prim.GetAttribute("pchands:format").Get() != FORMAT:
        raise FileFormatError(f"{path}: not an object stage written by pchands_warp (no pchands:format = {FORMAT})")
    return stage


def collision_parts(name_or_path) -> list[tuple[np.ndarray, np.ndarray]]:
    """The convex collision parts of an object stage as ``(vertices [V, 3], faces [F, 3])`` in the object's frame
    (origin at the bottom centre), the geometry the simulation collides with."""
    path = object_stage_path(name_or_path)
    stage = _object_stage(path)
    prim = stage.GetDefaultPrim()
    parts = []
    for child in prim.GetChildren():
        if not child.HasAPI(UsdPhysics.CollisionAPI):
            continue
        counts = np.asarray(child.GetAttribute("faceVertexCounts").Get())
        if np.any(counts != 3):
            raise FileFormatError(f"{path}: {child.GetPath()} has faces that are not triangles")
        parts.append((np.asarray(child.GetAttribute("points").Get(), dtype=np.float64),
                      np.asarray(child.GetAttribute("faceVertexIndices").Get(), dtype=np.int64).reshape(-1, 3)))
    if not parts:
        raise FileFormatError(f"{path}: {prim.GetPath()} has no collision shape")
    return parts


def object_info(name_or_path) -> ObjectInfo:
    """Name, mass, height and radius of an object stage, read from its collision parts."""
    path = object_stage_path(name_or_path)
    stage = _object_stage(path)
    prim = stage.GetDefaultPrim()
    pts = np.concatenate([v for v, _ in collision_parts(path)])
    return ObjectInfo(name=prim.GetAttribute("pchands:name").Get(), path=path,
                      mass=float(UsdPhysics.MassAPI(prim).GetMassAttr().Get()), height=float(pts[:, 2].max()),
                      radius=float(np.linalg.norm(pts[:, :2], axis=1).max()))


def object_visual_mesh(name_or_path) -> trimesh.Trimesh:
    """The visual mesh of an object stage in the object's frame (origin at the bottom centre, z up)."""
    path = object_stage_path(name_or_path)
    stage = open_stage(path)
    prim = stage.GetDefaultPrim()
    visual = prim.GetChild("visual") if prim else None
    if not visual or not visual.IsA(UsdGeom.Mesh):
        raise FileFormatError(f"{path}: no visual mesh under the default prim (not an object stage written by "
                              "pchands_warp)")
    mesh = UsdGeom.Mesh(visual)
    faces = np.array(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(np.array(mesh.GetPointsAttr().Get(), dtype=np.float64), faces, process=False)
