"""Rigid objects as USD stages: a visual mesh, convex collision parts, mass properties and friction.

Layout of an object stage (``pchands:format`` on the default prim marks it)::

    /<name>                 Xform, PhysicsRigidBodyAPI + PhysicsMassAPI; origin at the bottom centre of the parts
    /<name>/visual          Mesh, render purpose, no collision
    /<name>/collision_<k>   Mesh, guide purpose, PhysicsCollisionAPI + MeshCollisionAPI (convexHull), bound material
    /<name>/material        Material with PhysicsMaterialAPI (friction, restitution, density unused)
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdShade

from pchands_warp.io.library import bundled_names, bundled_or_path
from pchands_warp.io.files import gf_quatf, save_stage_atomically, valid_identifier
from pchands_warp.core.transforms import quat_from_matrix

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
        raise ValueError("a convex collision part has no volume (is it closed and outward-facing?)")
    density = mass / volumes.sum()
    com = sum(p.center_mass * v for p, v in zip(parts, volumes)) / volumes.sum()
    inertia = np.zeros((3, 3))
    for p, v in zip(parts, volumes):
        d = p.center_mass - com
        inertia += p.moment_inertia * density + density * v * (d @ d * np.eye(3) - np.outer(d, d))
    return com, inertia


def _define_mesh(stage, path: Sdf.Path, mesh: trimesh.Trimesh, purpose) -> UsdGeom.Mesh:
    gprim = UsdGeom.Mesh.Define(stage, path)
    gprim.CreatePointsAttr([Gf.Vec3f(*map(float, v)) for v in mesh.vertices])
    gprim.CreateFaceVertexCountsAttr([3] * len(mesh.faces))
    gprim.CreateFaceVertexIndicesAttr([int(i) for i in mesh.faces.ravel()])
    gprim.CreatePurposeAttr(purpose)
    gprim.CreateExtentAttr([Gf.Vec3f(*map(float, b)) for b in mesh.bounds])
    return gprim


def write_object_stage(path, name: str, visual: trimesh.Trimesh, parts: list[trimesh.Trimesh], mass: float,
                       friction: float = DEFAULT_FRICTION, source: str = "") -> Path:
    """Write an object stage (layout in the module docstring); meshes are moved so the origin is the bottom centre."""
    if mass <= 0:
        raise ValueError(f"{name}: mass must be positive, got {mass}")
    if not parts:
        raise ValueError(f"{name}: an object needs at least one convex collision part")
    lo, hi = np.min([p.bounds[0] for p in parts], axis=0), np.max([p.bounds[1] for p in parts], axis=0)
    shift = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    parts = [p.copy().apply_translation(shift) for p in parts]
    visual = visual.copy().apply_translation(shift)
    com, inertia = mass_properties(parts, mass)

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/" + valid_identifier(name))
    stage.SetDefaultPrim(root.GetPrim())
    prim = root.GetPrim()
    prim.CreateAttribute("pchands:format", Sdf.ValueTypeNames.String, custom=True).Set(FORMAT)
    prim.CreateAttribute("pchands:name", Sdf.ValueTypeNames.String, custom=True).Set(name)
    prim.CreateAttribute("pchands:source", Sdf.ValueTypeNames.String, custom=True).Set(source)
    UsdPhysics.RigidBodyAPI.Apply(prim)
    mass_api = UsdPhysics.MassAPI.Apply(prim)
    mass_api.CreateMassAttr(float(mass))
    mass_api.CreateCenterOfMassAttr(Gf.Vec3f(*map(float, com)))
    values, vectors = np.linalg.eigh(inertia)
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] *= -1
    q = quat_from_matrix(vectors)
    mass_api.CreateDiagonalInertiaAttr(Gf.Vec3f(*map(float, values)))
    mass_api.CreatePrincipalAxesAttr(gf_quatf(q))

    material = UsdShade.Material.Define(stage, root.GetPath().AppendChild("material"))
    physics_material = UsdPhysics.MaterialAPI.Apply(material.GetPrim())
    physics_material.CreateStaticFrictionAttr(float(friction))
    physics_material.CreateDynamicFrictionAttr(float(friction))
    physics_material.CreateRestitutionAttr(0.0)
    _define_mesh(stage, root.GetPath().AppendChild("visual"), visual, UsdGeom.Tokens.render)
    for k, part in enumerate(parts):
        gprim = _define_mesh(stage, root.GetPath().AppendChild(f"collision_{k}"), part, UsdGeom.Tokens.guide)
        UsdPhysics.CollisionAPI.Apply(gprim.GetPrim())
        UsdPhysics.MeshCollisionAPI.Apply(gprim.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.convexHull)
        UsdShade.MaterialBindingAPI.Apply(gprim.GetPrim()).Bind(
            material, UsdShade.Tokens.weakerThanDescendants, "physics")
    return save_stage_atomically(stage, path)


def convex_parts(mesh: trimesh.Trimesh, cache_dir: Path, threshold: float = 0.05) -> list[trimesh.Trimesh]:
    """CoACD convex parts of ``mesh``, cached in ``cache_dir`` under the hash of the mesh and the threshold."""
    import coacd

    key = hashlib.sha256(mesh.vertices.tobytes() + mesh.faces.tobytes() + repr(threshold).encode()).hexdigest()[:16]
    cache = Path(cache_dir) / f"coacd_{key}.npz"
    if cache.exists():
        with np.load(cache) as data:
            return [trimesh.Trimesh(data[f"v{k}"], data[f"f{k}"]) for k in range(int(data["count"]))]
    coacd.set_log_level("error")
    result = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=threshold, seed=0)
    parts = [trimesh.Trimesh(v, f).convex_hull for v, f in result]
    cache.parent.mkdir(parents=True, exist_ok=True)
    tmp = cache.with_suffix(".tmp.npz")
    np.savez(tmp, count=len(parts), **{f"v{k}": p.vertices for k, p in enumerate(parts)},
             **{f"f{k}": p.faces for k, p in enumerate(parts)})
    tmp.replace(cache)
    return parts


def import_mesh_object(mesh_path, out_dir, mass: float, name: str | None = None,
                       friction: float = DEFAULT_FRICTION) -> Path:
    """Turn a mesh file (OBJ/STL/PLY/GLB/OFF, metres, z up) into an object stage in ``out_dir``.

    Convex parts come from CoACD and are cached next to the stage (``out_dir/.coacd``).
    """
    mesh_path = Path(mesh_path)
    if mesh_path.suffix.lower() not in MESH_SUFFIXES:
        raise ValueError(f"{mesh_path}: unsupported mesh format (expected one of {', '.join(MESH_SUFFIXES)})")
    mesh = trimesh.load(mesh_path, force="mesh")
    if len(mesh.faces) == 0:
        raise ValueError(f"{mesh_path}: the file holds no triangles")
    name = name or mesh_path.stem
    out = Path(out_dir) / f"{valid_identifier(name)}.usda"
    parts = convex_parts(mesh, Path(out_dir) / ".coacd")
    return write_object_stage(out, name, mesh, parts, mass, friction, source=str(mesh_path))


def object_stage_path(name_or_path) -> Path:
    """The stage of a bundled object by name, or a given object stage path."""
    return bundled_or_path(name_or_path, "objects", "object")


def object_info(name_or_path) -> ObjectInfo:
    """Name, mass, height and radius of an object stage, read from its collision parts."""
    path = object_stage_path(name_or_path)
    stage = Usd.Stage.Open(str(path))
    prim = stage.GetDefaultPrim()
    if not prim or prim.GetAttribute("pchands:format").Get() != FORMAT:
        raise ValueError(f"{path}: not an object stage written by pchands_warp (no pchands:format = {FORMAT})")
    points = [np.array(p.GetAttribute("points").Get()) for p in prim.GetChildren()
              if p.HasAPI(UsdPhysics.CollisionAPI)]
    if not points:
        raise ValueError(f"{path}: {prim.GetPath()} has no collision shape")
    pts = np.concatenate(points)
    return ObjectInfo(name=prim.GetAttribute("pchands:name").Get(), path=path,
                      mass=float(UsdPhysics.MassAPI(prim).GetMassAttr().Get()), height=float(pts[:, 2].max()),
                      radius=float(np.linalg.norm(pts[:, :2], axis=1).max()))
