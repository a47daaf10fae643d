"""Scenes: a table, objects and a manipulator on a 6-DoF base, composed into one UsdPhysics stage.

Layout of a scene stage (``pchands:format`` on ``/World`` marks it)::

    /World                       Xform; pchands:manipulator (prim path), pchands:objects (prim paths)
    /World/PhysicsScene          UsdPhysics.Scene, gravity -z 9.81 m/s²
    /World/Table, /World/Floor   static box colliders (no rigid body) with a friction material
    /World/Objects/<name>        copies of object stages (see ``objects.py``), posed by their xform
    /World/<manipulator>         copy of a manipulator stage, posed at the base pose; every independent joint has a
                                 PhysicsDriveAPI (PD position drive) and newton:armature
    /World/<manipulator>/base_joint
                                 generic PhysicsJoint from the world to the root body: 3 translations then 3 rotations
                                 (X, Y, Z), each with a drive; its frame 0 is the initial base pose, so coordinates
                                 are the base pose relative to it (``trajectory.base_coordinates``)

Stages are self-contained copies (no references), so a scene opens anywhere and Newton's importer reads it alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.io.files import check_output, save_stage_atomically
from pchands_warp.io.library import as_manipulator, bundled_names, bundled_or_path
from pchands_warp.io.objects import DEFAULT_FRICTION, object_stage_path
from pchands_warp.io.stage import (
    bind_physics_material,
    friction_material,
    gf_quatf,
    new_stage,
    set_custom,
    set_pose,
    valid_identifier,
)
from pchands_warp.io.usd import USD_SUFFIXES, manipulator_stage
from pchands_warp.kernels.fk import JOINT_PRISMATIC
from pchands_warp.model.manipulator import Manipulator

FORMAT = "pchands_warp.scene/1"
WORLD = Sdf.Path("/World")
BASE_AXES = ("transX", "transY", "transZ", "rotX", "rotY", "rotZ")
RAD = np.pi / 180.0  # USD angular drives are per degree


@dataclass
class Gains:
    """PD drive gains, SI: N/m and N·s/m for prismatic joints, N·m/rad and N·m·s/rad for revolute joints."""

    finger_revolute: tuple[float, float] = (5.0, 0.2)
    finger_prismatic: tuple[float, float] = (2000.0, 40.0)
    finger_force_limit: float = 50.0  # N or N·m per finger joint
    base_linear: tuple[float, float] = (20000.0, 600.0)
    base_angular: tuple[float, float] = (2000.0, 60.0)
    armature_revolute: float = 1e-3  # kg·m², added to every finger joint (stability with light links)
    armature_prismatic: float = 1e-2  # kg


@dataclass
class PlacedObject:
    """An object (bundled name or object-stage path) at a pose: ``pos [3]`` of its bottom centre, ``quat [4]`` xyzw."""

    object: str
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def _check_pose(pos, quat) -> tuple[tuple, tuple]:
    pos, quat = np.asarray(pos, dtype=np.float64), np.asarray(quat, dtype=np.float64)
    if pos.shape != (3,) or not np.all(np.isfinite(pos)):
        raise InputError(f"base_pos: expected 3 finite numbers (m), got {pos.tolist()}")
    norm = np.linalg.norm(quat) if quat.shape == (4,) and np.all(np.isfinite(quat)) else 0.0
    if abs(norm - 1.0) > 1e-3:
        raise InputError(f"base_quat: expected a unit quaternion x, y, z, w, got {quat.tolist()} (norm {norm:.4g})")
    return tuple(pos), tuple(quat / norm)


@dataclass
class Scene:
    """What a scene holds; ``stage()`` composes it, ``write(path)`` saves it, ``open_scene`` reads one back.

    ``manipulator`` is a loaded ``Manipulator`` (a bundled name or a file is loaded once, here).
    """

    manipulator: Manipulator | str
    base_pos: tuple[float, float, float] = (0.0, 0.0, 0.3)
    base_quat: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    objects: list[PlacedObject] = field(default_factory=list)
    table_size: tuple[float, float, float] | None = (0.8, 0.8, 0.04)  # full extents; None for no table
    table_height: float = 0.0  # z of the table top
    friction: float = DEFAULT_FRICTION
    gains: Gains = field(default_factory=Gains)
    q0: np.ndarray | None = None  # initial finger configuration [dof]; zeros clipped to the limits by default

    def __post_init__(self):
        self.manipulator = as_manipulator(self.manipulator)
        self.base_pos, self.base_quat = _check_pose(self.base_pos, self.base_quat)
        for placed in self.objects:
            _check_pose(placed.pos, placed.quat)

    def stage(self) -> Usd.Stage:
        """The composed scene as an in-memory stage (layout in the module docstring)."""
        stage = new_stage()
        world = UsdGeom.Xform.Define(stage, WORLD).GetPrim()
        stage.SetDefaultPrim(world)
        set_custom(world, "pchands:format", FORMAT)
        physics = UsdPhysics.Scene.Define(stage, WORLD.AppendChild("PhysicsScene"))
        physics.CreateGravityDirectionAttr(Gf.Vec3f(0.0, 0.0, -1.0))
        physics.CreateGravityMagnitudeAttr(9.81)
        material = friction_material(stage, WORLD.AppendChild("SurfaceMaterial"), self.friction)
        if self.table_size is not None:
            sx, sy, sz = self.table_size
            _static_box(stage, WORLD.AppendChild("Table"), (0.0, 0.0, self.table_height - sz / 2), (sx, sy, sz),
                        material)
        _static_box(stage, WORLD.AppendChild("Floor"), (0.0, 0.0, min(self.table_height, 0.0) - 1.0 - 0.05),
                    (20.0, 20.0, 0.1), material)
        UsdGeom.Scope.Define(stage, WORLD.AppendChild("Objects"))
        object_paths = [str(_copy_object(stage, placed)) for placed in self.objects]
        set_custom(world, "pchands:objects", object_paths, Sdf.ValueTypeNames.StringArray)
        set_custom(world, "pchands:manipulator", str(self._copy_manipulator(stage)))
        return stage

    def write(self, path, overwrite: bool = False) -> Path:
        """Write the scene to ``path`` (.usda), whole or not at all; an existing file needs ``overwrite=True``."""
        path = check_output(path, ".usda", inputs=[self.manipulator.source], overwrite=overwrite)
        return save_stage_atomically(self.stage(), path)

    def _copy_manipulator(self, stage) -> Sdf.Path:
        m = self.manipulator
        source = Sdf.Layer.FindOrOpen(m.source) if Path(m.source).suffix.lower() in USD_SUFFIXES else None
        if source is None:  # a URDF or MJCF model: its stage is composed here
            source = manipulator_stage(m).GetRootLayer()
        top = Sdf.Path("/" + source.defaultPrim)
        dest = WORLD.AppendChild(top.name)
        if not Sdf.CopySpec(source, top, stage.GetRootLayer(), dest):
            raise RuntimeError(f"{m.source}: could not copy {top} into the scene")
        prim = stage.GetPrimAtPath(dest)
        set_pose(prim, self.base_pos, self.base_quat)
        q0 = np.clip(np.zeros(m.dof) if self.q0 is None else np.asarray(self.q0, float), m.lower, m.upper)
        self._add_drives(stage, prim, m, q0)
        self._add_base_joint(stage, prim, m)
        return dest

    def _add_drives(self, stage, prim, m: Manipulator, q0: np.ndarray) -> None:
        g = self.gains
        joints = prim.GetChild("joints")
        for d, name in enumerate(m.joint_names):
            joint = joints.GetChild(valid_identifier(name))
            if not joint:
                raise FileFormatError(f"{m.source}: joint '{name}' has no prim under {joints.GetPath()}")
            prismatic = m.joint_type[m.dof_frame[d]] == JOINT_PRISMATIC
            ke, kd = g.finger_prismatic if prismatic else g.finger_revolute
            unit = 1.0 if prismatic else RAD
            drive = UsdPhysics.DriveAPI.Apply(joint, "linear" if prismatic else "angular")
            drive.CreateTypeAttr(UsdPhysics.Tokens.force)
            drive.CreateStiffnessAttr(float(ke * unit))
            drive.CreateDampingAttr(float(kd * unit))
            drive.CreateMaxForceAttr(float(g.finger_force_limit))
            drive.CreateTargetPositionAttr(float(q0[d] / unit))
            joint.CreateAttribute("newton:armature", Sdf.ValueTypeNames.Float, custom=False).Set(
                float(g.armature_prismatic if prismatic else g.armature_revolute))

    def _add_base_joint(self, stage, prim, m: Manipulator) -> None:
        root_body = prim.GetChild(valid_identifier(m.body_names[0]))
        joint = UsdPhysics.Joint.Define(stage, prim.GetPath().AppendChild("base_joint"))
        joint.CreateBody1Rel().SetTargets([root_body.GetPath()])
        joint.CreateLocalPos0Attr(Gf.Vec3f(*map(float, self.base_pos)))
        joint.CreateLocalRot0Attr(gf_quatf(self.base_quat))
        joint.CreateLocalPos1Attr(Gf.Vec3f(0.0, 0.0, 0.0))
        joint.CreateLocalRot1Attr(Gf.Quatf(1.0))
        joint.CreateExcludeFromArticulationAttr(False)
        g = self.gains
        for axis in BASE_AXES:
            linear = axis.startswith("trans")
            limit = UsdPhysics.LimitAPI.Apply(joint.GetPrim(), axis)
            limit.CreateLowAttr(-10.0 if linear else -179.0)
            limit.CreateHighAttr(10.0 if linear else 179.0)
            ke, kd = g.base_linear if linear else g.base_angular
            unit = 1.0 if linear else RAD
            drive = UsdPhysics.DriveAPI.Apply(joint.GetPrim(), axis)
            drive.CreateTypeAttr(UsdPhysics.Tokens.force)
            drive.CreateStiffnessAttr(float(ke * unit))
            drive.CreateDampingAttr(float(kd * unit))
            drive.CreateTargetPositionAttr(0.0)
        set_custom(joint.GetPrim(), "pchands:axes", list(BASE_AXES), Sdf.ValueTypeNames.TokenArray)


def _static_box(stage, path: Sdf.Path, centre, size, material) -> None:
    cube = UsdGeom.Cube.Define(stage, path)
    cube.CreateSizeAttr(1.0)
    cube.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, centre)))
    cube.AddScaleOp().Set(Gf.Vec3f(*map(float, size)))
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    bind_physics_material(cube.GetPrim(), material)


def _copy_object(stage, placed: PlacedObject) -> Sdf.Path:
    source = Sdf.Layer.FindOrOpen(str(object_stage_path(placed.object)))
    top = Sdf.Path("/" + source.defaultPrim)
    name, k = top.name, 1
    while stage.GetPrimAtPath(WORLD.AppendPath(f"Objects/{name}")):
        name, k = f"{top.name}_{k}", k + 1
    dest = WORLD.AppendPath(f"Objects/{name}")
    if not Sdf.CopySpec(source, top, stage.GetRootLayer(), dest):
        raise RuntimeError(f"{placed.object}: could not copy {top} into the scene")
    set_pose(stage.GetPrimAtPath(dest), placed.pos, placed.quat)
    return dest


def bundled_scenes() -> list[str]:
    """Names of the example scenes under ``stages_usd/scenes``."""
    return bundled_names("scenes")


def scene_stage_path(name_or_path) -> Path:
    """A bundled scene by name, or a given scene stage path."""
    return bundled_or_path(name_or_path, "scenes", "scene")
