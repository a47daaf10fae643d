"""Reading a scene stage back: what it holds, what is wrong with it, and its manipulator as a ``Manipulator``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from pxr import Tf, Usd, UsdGeom, UsdPhysics

from pchands_warp.core.errors import FileFormatError
from pchands_warp.io.usd import manipulator_from_prim
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.scene import FORMAT, Scene, scene_stage_path


@dataclass
class SceneStage:
    """An opened scene: the stage, its manipulator (one ``Manipulator``), prim paths and the initial base pose."""

    stage: Usd.Stage
    source: str
    manipulator: Manipulator
    manipulator_path: str
    object_paths: list[str]
    base0: np.ndarray  # [7] initial world pose of the root body (frame 0 of the base joint)

    @property
    def base_joint_path(self) -> str:
        return self.manipulator_path + "/base_joint"


def open_scene(scene) -> SceneStage:
    """Open a ``Scene``, an ``SceneStage``, a ``Usd.Stage`` or a scene file (or bundled scene name)."""
    if isinstance(scene, SceneStage):
        return scene
    if isinstance(scene, Scene):
        stage, source = scene.stage(), f"<scene of {scene.manipulator}>"
    elif isinstance(scene, Usd.Stage):
        stage, source = scene, scene.GetRootLayer().identifier
    else:
        path = scene_stage_path(scene)
        try:
            stage = Usd.Stage.Open(str(path))
        except Tf.ErrorException as err:
            raise FileFormatError(f"{path}: USD could not open it: {str(err).strip()}") from err
        source = str(path)
    world = stage.GetDefaultPrim()
    if not world or world.GetAttribute("pchands:format").Get() != FORMAT:
        raise FileFormatError(f"{source}: not a scene stage (default prim without pchands:format = '{FORMAT}')")
    manip_path = world.GetAttribute("pchands:manipulator").Get()
    manip_prim = stage.GetPrimAtPath(manip_path) if manip_path else None
    if not manip_prim:
        raise FileFormatError(f"{source}: pchands:manipulator on {world.GetPath()} names no prim ('{manip_path}')")
    manipulator = manipulator_from_prim(stage, source, manip_prim)
    joint = UsdPhysics.Joint(stage.GetPrimAtPath(manip_path + "/base_joint"))
    if not joint:
        raise FileFormatError(f"{source}: {manip_path}/base_joint: missing (the manipulator's 6-DoF base)")
    p0, r0 = joint.GetLocalPos0Attr().Get(), joint.GetLocalRot0Attr().Get()
    im = r0.GetImaginary()
    base0 = np.array([*p0, im[0], im[1], im[2], r0.GetReal()], dtype=np.float64)
    objects = list(world.GetAttribute("pchands:objects").Get() or [])
    for p in objects:
        if not stage.GetPrimAtPath(p):
            raise FileFormatError(f"{source}: pchands:objects names {p}, which is not in the stage")
    return SceneStage(stage, source, manipulator, manip_path, objects, base0)


def _collision_prims(prim):
    return [p for p in Usd.PrimRange(prim) if p.HasAPI(UsdPhysics.CollisionAPI)]


def validate_stage(stage: Usd.Stage) -> list[str]:
    """Problems that would make a physics stage simulate wrongly, one message per problem naming the prim."""
    problems = []
    welded = {t for p in stage.Traverse() if p.IsA(UsdPhysics.FixedJoint)  # anchor and frame links, merged into
              for t in UsdPhysics.Joint(p).GetBody1Rel().GetTargets()}     # their parent: no mass or collider needed
    jointed = {t for p in stage.Traverse() if p.IsA(UsdPhysics.Joint)
               for t in (*UsdPhysics.Joint(p).GetBody0Rel().GetTargets(),
                         *UsdPhysics.Joint(p).GetBody1Rel().GetTargets())}
    if not any(p.IsA(UsdPhysics.Scene) for p in stage.Traverse()):
        problems.append("stage: no UsdPhysics.Scene prim (gravity and units are undefined)")
    for prim in stage.Traverse():
        if prim.HasAPI(UsdPhysics.RigidBodyAPI) and prim.GetPath() not in welded:
            mass = UsdPhysics.MassAPI(prim).GetMassAttr().Get() if prim.HasAPI(UsdPhysics.MassAPI) else None
            if mass is None or not np.isfinite(mass) or mass <= 0:
                problems.append(f"{prim.GetPath()}: rigid body without a positive mass (PhysicsMassAPI physics:mass "
                                f"= {mass})")
            if not _collision_prims(prim) and prim.GetPath() not in jointed:
                problems.append(f"{prim.GetPath()}: free rigid body without a collision shape "
                                "(it falls through everything)")
        if prim.HasAPI(UsdPhysics.CollisionAPI) and prim.IsA(UsdGeom.Mesh):
            approximation = (UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get()
                             if prim.HasAPI(UsdPhysics.MeshCollisionAPI) else "none")
            mesh = UsdGeom.Mesh(prim)
            points, indices = mesh.GetPointsAttr().Get(), mesh.GetFaceVertexIndicesAttr().Get()
            if not points or not indices:
                problems.append(f"{prim.GetPath()}: collision mesh without points or faces")
            elif approximation in (None, "none", UsdPhysics.Tokens.none):
                counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
                if np.all(counts == 3) and not trimesh.Trimesh(np.asarray(points), np.asarray(indices).reshape(-1, 3),
                                                               process=True).is_watertight:
                    problems.append(f"{prim.GetPath()}: non-watertight mesh used as a solid collider "
                                    "(set physics:approximation = convexHull or convexDecomposition)")
        if prim.IsA(UsdGeom.Xformable) and not _finite_transform(prim):
            problems.append(f"{prim.GetPath()}: its transform holds NaN or infinite numbers")
        if prim.IsA(UsdPhysics.Joint):
            problems.extend(_joint_problems(stage, prim))
    return problems


def _finite_transform(prim) -> bool:
    matrix = np.array(UsdGeom.Xformable(prim).GetLocalTransformation(Usd.TimeCode.Default()), dtype=np.float64)
    return bool(np.all(np.isfinite(matrix)))


def _joint_problems(stage, prim) -> list[str]:
    """Dangling body targets, non-finite or non-unit joint frames, and NaN limits."""
    problems = []
    joint = UsdPhysics.Joint(prim)
    for rel in (joint.GetBody0Rel(), joint.GetBody1Rel()):
        for target in rel.GetTargets():
            if not stage.GetPrimAtPath(target):
                problems.append(f"{prim.GetPath()}: {rel.GetName()} targets {target}, which does not exist")
    for name in ("physics:localPos0", "physics:localPos1", "physics:lowerLimit", "physics:upperLimit"):
        value = prim.GetAttribute(name).Get() if prim.GetAttribute(name) else None
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=np.float64))):
            problems.append(f"{prim.GetPath()}: {name} = {value} is not finite")
    for name in ("physics:localRot0", "physics:localRot1"):
        value = prim.GetAttribute(name).Get() if prim.GetAttribute(name) else None
        if value is not None:
            q = np.array([value.GetReal(), *value.GetImaginary()], dtype=np.float64)
            if not np.all(np.isfinite(q)) or abs(np.linalg.norm(q) - 1.0) > 1e-3:
                problems.append(f"{prim.GetPath()}: {name} = {q.tolist()} is not a unit quaternion")
    return problems


def describe_stage(stage: Usd.Stage) -> str:
    """A short listing of the physics content of a stage: bodies, colliders, joints, articulations, drives."""
    bodies = [p for p in stage.Traverse() if p.HasAPI(UsdPhysics.RigidBodyAPI)]
    colliders = [p for p in stage.Traverse() if p.HasAPI(UsdPhysics.CollisionAPI)]
    joints = [p for p in stage.Traverse() if p.IsA(UsdPhysics.Joint)]
    drives = [p for p in joints if any(s.startswith("PhysicsDriveAPI") for s in p.GetAppliedSchemas())]
    roots = [p for p in stage.Traverse() if p.HasAPI(UsdPhysics.ArticulationRootAPI)]
    static = [p for p in colliders if not any(a.HasAPI(UsdPhysics.RigidBodyAPI) for a in _ancestors(p))]
    lines = [f"rigid bodies: {len(bodies)}   colliders: {len(colliders)} ({len(static)} static)   "
             f"joints: {len(joints)} ({len(drives)} driven)   articulations: {len(roots)}"]
    for root in roots:
        name = root.GetAttribute("pchands:name").Get() or root.GetName()
        lines.append(f"  articulation {root.GetPath()} ({name})")
    world = stage.GetDefaultPrim()
    for path in (world.GetAttribute("pchands:objects").Get() or []) if world else []:
        prim = stage.GetPrimAtPath(path)
        mass = UsdPhysics.MassAPI(prim).GetMassAttr().Get() if prim.HasAPI(UsdPhysics.MassAPI) else None
        pos = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()).ExtractTranslation()
        weight = f"{mass:.3f} kg" if mass is not None else "no mass"
        lines.append(f"  object {path}: {weight} at ({pos[0]:.3f}, {pos[1]:.3f}, {pos[2]:.3f}) m, "
                     f"{len(_collision_prims(prim))} collision parts")
    for prim in static:
        lines.append(f"  static collider {prim.GetPath()}")
    return "\n".join(lines)


def _ancestors(prim):
    while prim and prim.GetPath() != prim.GetPath().absoluteRootPath:
        yield prim
        prim = prim.GetParent()
