"""USD writing helpers shared by every stage this project writes: the stage header, conversions, mass and
material writers, meshes and points, and manipulators posed by FK (optionally over time)."""

from __future__ import annotations

import newton_usd_schemas  # noqa: F401  registers NewtonMimicAPI & co. before any stage is opened
import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdPhysics, UsdShade, Vt

from pchands_warp.core.errors import FileFormatError
from pchands_warp.core.transforms import quat_from_matrix


def valid_identifier(name: str) -> str:
    """``name`` as a USD prim name."""
    return Tf.MakeValidIdentifier(name)


def gf_quatf(q) -> Gf.Quatf:
    """An (x, y, z, w) quaternion as USD's float quaternion (real part first)."""
    return Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def gf_quatd(q) -> Gf.Quatd:
    """An (x, y, z, w) quaternion as USD's double quaternion (real part first)."""
    return Gf.Quatd(float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def np_quat(q) -> np.ndarray:
    """A USD quaternion as (x, y, z, w)."""
    im = q.GetImaginary()
    return np.array([im[0], im[1], im[2], q.GetReal()], dtype=np.float64)


def gf_pose_matrix(p, q) -> Gf.Matrix4d:
    """The 4x4 USD matrix of a pose: position ``p [3]``, quaternion ``q [4]`` (x, y, z, w)."""
    m = Gf.Matrix4d(1.0)
    m.SetRotateOnly(gf_quatd(q))
    m.SetTranslateOnly(Gf.Vec3d(*map(float, p)))
    return m


def new_stage(physics: bool = True) -> Usd.Stage:
    """An in-memory stage in this project's units: z up, metres (and kilograms for physics stages)."""
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    if physics:
        UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    return stage


def open_stage(path) -> Usd.Stage:
    """The stage of a USD file; one USD cannot open is a ``FileFormatError`` naming it."""
    try:
        return Usd.Stage.Open(str(path))
    except Tf.ErrorException as err:
        raise FileFormatError(f"{path}: USD could not open it: {str(err).strip()}") from err


def set_time_range(stage: Usd.Stage, frames: int, fps: float) -> None:
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(max(frames - 1, 0))


def set_custom(prim, name: str, value, type_name=Sdf.ValueTypeNames.String) -> None:
    prim.CreateAttribute(name, type_name, custom=True).Set(value)


def write_mass(prim, mass: float, com, inertia) -> None:
    """PhysicsMassAPI from a mass, a centre of mass ``[3]`` and an inertia tensor ``[3, 3]`` about it."""
    api = UsdPhysics.MassAPI.Apply(prim)
    api.CreateMassAttr(float(mass))
    api.CreateCenterOfMassAttr(Gf.Vec3f(*map(float, com)))
    values, vectors = np.linalg.eigh(np.asarray(inertia, dtype=np.float64))
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] *= -1
    api.CreateDiagonalInertiaAttr(Gf.Vec3f(*map(float, np.maximum(values, 0.0))))
    api.CreatePrincipalAxesAttr(gf_quatf(quat_from_matrix(vectors)))


def friction_material(stage, path: Sdf.Path, friction: float) -> UsdShade.Material:
    """A UsdShade material with PhysicsMaterialAPI: static and dynamic friction, no restitution."""
    material = UsdShade.Material.Define(stage, path)
    api = UsdPhysics.MaterialAPI.Apply(material.GetPrim())
    api.CreateStaticFrictionAttr(float(friction))
    api.CreateDynamicFrictionAttr(float(friction))
    api.CreateRestitutionAttr(0.0)
    return material


def bind_physics_material(prim, material: UsdShade.Material) -> None:
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material, UsdShade.Tokens.weakerThanDescendants, "physics")


def define_mesh(stage, path, vertices, faces, purpose=None, color=None, vertex_colors=None) -> UsdGeom.Mesh:
    """A triangle mesh prim (with its extent), optionally one display colour ``[3]`` or per-vertex ``[V, 3]``."""
    vertices = np.asarray(vertices, dtype=np.float64)
    gprim = UsdGeom.Mesh.Define(stage, path)
    gprim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(vertices.astype(np.float32)))
    gprim.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(faces)))
    gprim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(faces, dtype=np.int32).ravel()))
    if len(vertices):
        gprim.CreateExtentAttr([Gf.Vec3f(*map(float, vertices.min(0))), Gf.Vec3f(*map(float, vertices.max(0)))])
    if purpose is not None:
        gprim.CreatePurposeAttr(purpose)
    if vertex_colors is not None:
        colors = gprim.CreateDisplayColorPrimvar(UsdGeom.Tokens.vertex)
        colors.Set(Vt.Vec3fArray.FromNumpy(np.asarray(vertex_colors, dtype=np.float32)))
    elif color is not None:
        gprim.CreateDisplayColorAttr([Gf.Vec3f(*map(float, color))])
    return gprim


def define_points(stage, path, points, width: float = 0.004, color=(1.0, 0.2, 0.1)) -> UsdGeom.Points:
    """A points prim (spheres of ``width`` metres in viewers) of one colour."""
    prim = UsdGeom.Points.Define(stage, path)
    prim.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(points, dtype=np.float32)))
    prim.CreateWidthsAttr(Vt.FloatArray([float(width)] * len(points)))
    prim.CreateDisplayColorAttr([Gf.Vec3f(*map(float, color))])
    return prim


def set_pose(prim, pos, quat) -> None:
    """Replace a prim's xform ops by one translate + orient (double precision)."""
    xf = UsdGeom.Xformable(prim)
    xf.ClearXformOpOrder()
    xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, pos)))
    xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(gf_quatd(quat))


def copy_default_prim(source_file: str, stage, dest: Sdf.Path, what: str) -> Sdf.Path:
    """Copy the default prim of a stage file (a manipulator or object stage) to ``dest`` in ``stage``."""
    source = Sdf.Layer.FindOrOpen(str(source_file))
    if source is None or not source.defaultPrim:
        raise FileFormatError(f"{source_file}: {what} is not a USD stage with a default prim")
    if not Sdf.CopySpec(source, Sdf.Path("/" + source.defaultPrim), stage.GetRootLayer(), dest):
        raise RuntimeError(f"{source_file}: could not copy its default prim into {dest}")
    return dest


def add_posed_manipulator(stage, dest: Sdf.Path, manipulator, body_pos, body_quat, base_pose=None) -> Sdf.Path:
    """A copy of ``manipulator``'s USD stage at ``dest`` with its bodies posed by FK: ``body_pos [B, 3]`` /
    ``body_quat [B, 4]`` in the root frame (or ``[T, B, ...]``: one time code per frame), the root at
    ``base_pose [7]`` (or ``[T, 7]``) in the world."""
    copy_default_prim(manipulator.source, stage, dest, f"manipulator '{manipulator.name}'")
    body_pos, body_quat = np.asarray(body_pos, dtype=np.float64), np.asarray(body_quat, dtype=np.float64)
    timed = body_pos.ndim == 3
    frames = len(body_pos) if timed else 1
    top = UsdGeom.Xformable(stage.GetPrimAtPath(dest))
    top.ClearXformOpOrder()
    top_op = top.AddTransformOp()
    base = np.tile([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], (frames, 1)) if base_pose is None else \
        np.asarray(base_pose, dtype=np.float64).reshape(-1, 7)
    for t in range(frames):
        code = Usd.TimeCode(t) if timed else Usd.TimeCode.Default()
        top_op.Set(gf_pose_matrix(base[min(t, len(base) - 1), :3], base[min(t, len(base) - 1), 3:]), code)
    for i, body in enumerate(manipulator.body_names):
        prim = stage.GetPrimAtPath(dest.AppendChild(valid_identifier(body)))
        if not prim:
            continue
        xf = UsdGeom.Xformable(prim)
        xf.ClearXformOpOrder()
        op = xf.AddTransformOp()
        for t in range(frames):
            p, q = (body_pos[t, i], body_quat[t, i]) if timed else (body_pos[i], body_quat[i])
            op.Set(gf_pose_matrix(p, q), Usd.TimeCode(t) if timed else Usd.TimeCode.Default())
    return dest
