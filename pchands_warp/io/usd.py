"""Manipulators as USD stages: UsdPhysics bodies and joints, NewtonMimicAPI mimics, pchands anchors.

Layout of a stage written here (``pchands:format`` on the default prim marks it)::

    /<name>                 Xform, PhysicsArticulationRootAPI; pchands:rootBody, eefBody, anchorBodies, anchorOffsets
    /<name>/<body>          Xform at its q = 0 pose, PhysicsRigidBodyAPI (+ MassAPI), collision shapes as children
    /<name>/joints/<joint>  Physics{Revolute,Prismatic,Fixed}Joint, axis X of its joint frames, limits, drives later
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Tf, Usd, UsdGeom, UsdPhysics

from pchands_warp.core.errors import InputError, ManipulatorFileError
from pchands_warp.core.transforms import (
    quat_between,
    quat_from_matrix,
    quat_rotate,
    quat_to_matrix,
    transform_inverse,
    transform_multiply,
)
from pchands_warp.io.convex import with_convex_collision
from pchands_warp.io.files import check_output, save_stage_atomically
from pchands_warp.io.stage import gf_quatd, gf_quatf, new_stage, np_quat, set_custom, valid_identifier, write_mass
from pchands_warp.kernels.fk import JOINT_FIXED, JOINT_PRISMATIC
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.manipulator import CollisionShape, Link, Manipulator, Motion, build_manipulator

FORMAT = "pchands_warp.manipulator/1"
USD_SUFFIXES = (".usda", ".usd", ".usdc")
X_AXIS = np.array([1.0, 0.0, 0.0])
DEGREES = 180.0 / np.pi


# ---- writing ---------------------------------------------------------------------------------------------

def _rest_poses(m: Manipulator) -> tuple[np.ndarray, np.ndarray]:
    """Body poses at q = 0 clipped to the limits (the pose the stage is authored at)."""
    result = fk(m, m.clipped_zero[None], device="cpu")
    return result.body_pos[0].astype(np.float64), result.body_quat[0].astype(np.float64)


def _write_shape(stage, path: Sdf.Path, shape: CollisionShape) -> None:
    if shape.kind == "mesh":
        gprim = UsdGeom.Mesh.Define(stage, path)
        gprim.CreatePointsAttr([Gf.Vec3f(*map(float, v)) for v in shape.vertices])
        gprim.CreateFaceVertexCountsAttr([3] * len(shape.faces))
        gprim.CreateFaceVertexIndicesAttr([int(i) for i in np.asarray(shape.faces).ravel()])
        UsdPhysics.MeshCollisionAPI.Apply(gprim.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.convexHull)
    elif shape.kind == "box":
        gprim = UsdGeom.Cube.Define(stage, path)
        gprim.CreateSizeAttr(1.0)
    elif shape.kind == "sphere":
        gprim = UsdGeom.Sphere.Define(stage, path)
        gprim.CreateRadiusAttr(float(shape.size[0]))
    elif shape.kind == "cylinder":
        gprim = UsdGeom.Cylinder.Define(stage, path)
        gprim.CreateRadiusAttr(float(shape.size[0]))
        gprim.CreateHeightAttr(float(shape.size[1]))
        gprim.CreateAxisAttr(UsdGeom.Tokens.z)
    else:
        raise InputError(f"collision shape of body '{shape.body}': unknown kind '{shape.kind}'")
    gprim.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, shape.pos)))
    gprim.AddOrientOp(UsdGeom.XformOp.PrecisionFloat).Set(gf_quatf(shape.quat))
    if shape.kind == "box":
        gprim.AddScaleOp().Set(Gf.Vec3f(*map(float, shape.size)))
    UsdPhysics.CollisionAPI.Apply(gprim.GetPrim())


def _write_root(stage, m: Manipulator):
    root = UsdGeom.Xform.Define(stage, "/" + valid_identifier(m.name))
    stage.SetDefaultPrim(root.GetPrim())
    UsdPhysics.ArticulationRootAPI.Apply(root.GetPrim())
    rp = root.GetPrim()
    for attr, value in (("format", FORMAT), ("name", m.name), ("rootBody", m.body_names[0]), ("eefBody", m.eef_body)):
        set_custom(rp, f"pchands:{attr}", value)
    if m.has_anchors:
        frame_body = {int(f): name for f, name in zip(m.body_frame, m.body_names)}
        set_custom(rp, "pchands:anchorBodies", [frame_body[int(f)] for f in m.anchor_frame],
                   Sdf.ValueTypeNames.StringArray)
        set_custom(rp, "pchands:anchorOffsets", [Gf.Vec3d(*map(float, o)) for o in m.anchor_offset],
                   Sdf.ValueTypeNames.Double3Array)
    return root


def _unique_paths(m: Manipulator, names, parent: Sdf.Path, what: str) -> dict[str, Sdf.Path]:
    """Prim paths of ``names`` below ``parent``; names that become the same USD identifier are an error."""
    paths: dict[str, Sdf.Path] = {}
    seen: dict[Sdf.Path, str] = {}
    for name in names:
        path = parent.AppendChild(valid_identifier(name))
        if path in seen:
            raise InputError(f"{m.source}: {what} '{seen[path]}' and '{name}' both become the USD name '{path.name}'")
        seen[path], paths[name] = name, path
    return paths


def _write_bodies(stage, root, m: Manipulator) -> dict[str, Sdf.Path]:
    pos, quat = _rest_poses(m)
    body_path = _unique_paths(m, m.body_names, root.GetPath(), "bodies")
    for i, name in enumerate(m.body_names):
        xf = UsdGeom.Xform.Define(stage, body_path[name])
        xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, pos[i])))
        xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(gf_quatd(quat[i]))
        prim = xf.GetPrim()
        if valid_identifier(name) != name:
            set_custom(prim, "pchands:name", name)
        UsdPhysics.RigidBodyAPI.Apply(prim)
        if m.body_mass[i] > 0:
            write_mass(prim, m.body_mass[i], m.body_com[i], m.body_inertia[i])
    for k, shape in enumerate(m.collision_shapes):
        _write_shape(stage, body_path[shape.body].AppendChild(f"collision_{k}"), shape)
    return body_path


def _define_joint(stage, path: Sdf.Path, kind: int):
    if kind == JOINT_FIXED:
        return UsdPhysics.FixedJoint.Define(stage, path)
    if kind == JOINT_PRISMATIC:
        return UsdPhysics.PrismaticJoint.Define(stage, path)
    return UsdPhysics.RevoluteJoint.Define(stage, path)


def _write_limits_and_mimic(joint, m: Manipulator, f: int, name: str, joint_path: dict[int, Sdf.Path]) -> None:
    joint.CreateAxisAttr(UsdPhysics.Tokens.x)
    d = int(m.joint_dof[f])
    unit = 1.0 if m.joint_type[f] == JOINT_PRISMATIC else DEGREES
    bounds = sorted([m.joint_scale[f] * m.lower[d] + m.joint_offset[f],
                     m.joint_scale[f] * m.upper[d] + m.joint_offset[f]])
    joint.CreateLowerLimitAttr(float(bounds[0] * unit))
    joint.CreateUpperLimitAttr(float(bounds[1] * unit))
    leader = m.dof_frame[d]
    if leader == f:
        if m.joint_offset[f] != 0.0:
            raise InputError(f"{m.source}: joint '{name}' has an offset of its own (MJCF ref), which a USD stage "
                             "cannot hold")
        return
    prim = joint.GetPrim()
    prim.AddAppliedSchema("NewtonMimicAPI")
    prim.CreateRelationship("newton:mimicJoint", custom=False).SetTargets([joint_path[leader]])
    prim.CreateAttribute("newton:mimicCoef0", Sdf.ValueTypeNames.Float,
                         custom=False).Set(float(m.joint_offset[f] * unit))
    prim.CreateAttribute("newton:mimicCoef1", Sdf.ValueTypeNames.Float, custom=False).Set(float(m.joint_scale[f]))


def _write_joints(stage, root, m: Manipulator, body_path: dict[str, Sdf.Path]) -> None:
    joints = UsdGeom.Scope.Define(stage, root.GetPath().AppendChild("joints"))
    frame_body = {int(f): name for f, name in zip(m.body_frame, m.body_names)}
    names = {m.body_frame[i]: m.frame_joint_name[m.body_frame[i]] or f"{m.body_names[i]}_joint"
             for i in range(1, m.n_bodies)}
    paths = _unique_paths(m, list(names.values()), joints.GetPath(), "joints")
    joint_path = {f: paths[n] for f, n in names.items()}
    for i in range(1, m.n_bodies):
        f = int(m.body_frame[i])
        name, kind = names[f], int(m.joint_type[f])
        align = np.array([0.0, 0.0, 0.0, 1.0]) if kind == JOINT_FIXED else quat_between(X_AXIS, m.joint_axis[f])
        pivot = m.joint_pivot[f]
        joint = _define_joint(stage, joint_path[f], kind)
        p0, q0 = transform_multiply(m.frame_origin_pos[f], m.frame_origin_quat[f], pivot, align)
        joint.CreateBody0Rel().SetTargets([body_path[frame_body[int(m.frame_parent[f])]]])
        joint.CreateBody1Rel().SetTargets([body_path[m.body_names[i]]])
        joint.CreateLocalPos0Attr(Gf.Vec3f(*map(float, p0)))
        joint.CreateLocalRot0Attr(gf_quatf(q0))
        joint.CreateLocalPos1Attr(Gf.Vec3f(*map(float, pivot)))
        joint.CreateLocalRot1Attr(gf_quatf(align))
        if valid_identifier(name) != name:
            set_custom(joint.GetPrim(), "pchands:name", name)
        if kind != JOINT_FIXED:
            _write_limits_and_mimic(joint, m, f, name, joint_path)


def _several_joint_bodies(m: Manipulator) -> list[str]:
    return [m.body_names[i] for i in range(1, m.n_bodies) if m.frame_parent[m.body_frame[i]] == m.body_frame[i] - 1
            and m.frame_names[m.body_frame[i] - 1].startswith(m.body_names[i] + "/")]


def manipulator_stage(m: Manipulator) -> Usd.Stage:
    """``m`` as an in-memory USD stage (layout in the module docstring); unread collision meshes are read from
    the paths the model gives and replaced by convex parts."""
    multi = _several_joint_bodies(m)
    if multi:
        raise InputError(f"{m.source}: bodies {multi} have several joints; a USD stage holds one joint per body")
    m = with_convex_collision(m)
    stage = new_stage()
    root = _write_root(stage, m)
    body_path = _write_bodies(stage, root, m)
    _write_joints(stage, root, m, body_path)
    return stage


def write_manipulator(m: Manipulator, path, overwrite: bool = False) -> Path:
    """Write ``m`` as a USD stage at ``path`` (whole or not at all; an existing file only with ``overwrite``,
    never the file ``m`` was loaded from)."""
    path = check_output(path, USD_SUFFIXES, inputs=[m.source], overwrite=overwrite)
    return save_stage_atomically(manipulator_stage(m), path)


# ---- reading ---------------------------------------------------------------------------------------------

def _prim_name(prim) -> str:
    attr = prim.GetAttribute("pchands:name")
    return attr.Get() if attr and attr.HasAuthoredValue() else prim.GetName()


def _local_pose(prim) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translation, rotation and scale of a prim's own xformOps."""
    matrix = np.array(UsdGeom.Xformable(prim).GetLocalTransformation(), dtype=np.float64).T
    linear = matrix[:3, :3]
    scale = np.linalg.norm(linear, axis=0)
    return matrix[:3, 3], quat_from_matrix(linear / scale), scale


def _read_shape(path, body: str, prim) -> CollisionShape | None:
    if not prim.HasAPI(UsdPhysics.CollisionAPI):
        return None
    pos, quat, scale = _local_pose(prim)
    if prim.IsA(UsdGeom.Mesh):
        mesh = UsdGeom.Mesh(prim)
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
        if counts.size and np.any(counts != 3):
            raise ManipulatorFileError(path, str(prim.GetPath()), "collision meshes must be triangulated")
        vertices = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64) * scale
        faces = np.asarray(mesh.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
        return CollisionShape(body, "mesh", pos, quat, np.ones(3), vertices=vertices, faces=faces)
    if prim.IsA(UsdGeom.Cube):
        return CollisionShape(body, "box", pos, quat, scale * UsdGeom.Cube(prim).GetSizeAttr().Get())
    if prim.IsA(UsdGeom.Sphere):
        r = UsdGeom.Sphere(prim).GetRadiusAttr().Get() * scale[0]
        return CollisionShape(body, "sphere", pos, quat, np.array([r, r, r]))
    if prim.IsA(UsdGeom.Cylinder):
        c = UsdGeom.Cylinder(prim)
        return CollisionShape(body, "cylinder", pos, quat, np.array([c.GetRadiusAttr().Get(), c.GetHeightAttr().Get(),
                                                                     0.0]))
    raise ManipulatorFileError(path, str(prim.GetPath()), f"unsupported collision prim type '{prim.GetTypeName()}'")


def _read_bodies(path, top) -> tuple[dict[str, Link], dict[Sdf.Path, str], list[CollisionShape]]:
    links: dict[str, Link] = {}
    prim_body: dict[Sdf.Path, str] = {}
    shapes = []
    for prim in top.GetChildren():
        if not prim.HasAPI(UsdPhysics.RigidBodyAPI):
            continue
        name = _prim_name(prim)
        mass, com, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
        if prim.HasAPI(UsdPhysics.MassAPI):
            api = UsdPhysics.MassAPI(prim)
            mass = float(api.GetMassAttr().Get())
            com = np.array(api.GetCenterOfMassAttr().Get(), dtype=np.float64)
            rot = quat_to_matrix(np_quat(api.GetPrincipalAxesAttr().Get()))
            inertia = rot @ np.diag(np.array(api.GetDiagonalInertiaAttr().Get(), dtype=np.float64)) @ rot.T
        links[name] = Link(name, None, "", np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), [], mass, com, inertia)
        prim_body[prim.GetPath()] = name
        shapes.extend(s for s in (_read_shape(path, name, c) for c in prim.GetChildren()) if s is not None)
    return links, prim_body, shapes


def _read_motion(path, prim, name: str) -> Motion:
    revolute = prim.IsA(UsdPhysics.RevoluteJoint)
    if not revolute and not prim.IsA(UsdPhysics.PrismaticJoint):
        raise ManipulatorFileError(path, f"joint {prim.GetPath()}",
                                   f"joint type '{prim.GetTypeName()}' is not supported")
    typed = UsdPhysics.RevoluteJoint(prim) if revolute else UsdPhysics.PrismaticJoint(prim)
    axis = quat_rotate(np_quat(typed.GetLocalRot1Attr().Get()), np.eye(3)["XYZ".index(str(typed.GetAxisAttr().Get()))])
    unit = 1.0 / DEGREES if revolute else 1.0
    lower, upper = typed.GetLowerLimitAttr().Get(), typed.GetUpperLimitAttr().Get()
    return Motion(name, "revolute" if revolute else "prismatic", axis, np.array(typed.GetLocalPos1Attr().Get(), float),
                  -np.inf if lower is None else lower * unit, np.inf if upper is None else upper * unit)


def _read_joints(path, top, links: dict[str, Link], prim_body: dict[Sdf.Path, str]):
    """Parents, origins and motions of the links from the joints scope; (joint order, mimic joints to resolve)."""
    joint_order, pending_mimic = [], []
    scope = top.GetChild("joints")
    for prim in scope.GetChildren() if scope else []:
        joint = UsdPhysics.Joint(prim)
        if not joint:
            continue
        ends = [joint.GetBody0Rel().GetTargets(), joint.GetBody1Rel().GetTargets()]
        if any(len(t) != 1 or t[0] not in prim_body for t in ends):
            raise ManipulatorFileError(path, f"joint {prim.GetPath()}", "body0 and body1 must each name one body of "
                                       "this manipulator")
        p0, q0 = np.array(joint.GetLocalPos0Attr().Get(), float), np_quat(joint.GetLocalRot0Attr().Get())
        p1, q1 = np.array(joint.GetLocalPos1Attr().Get(), float), np_quat(joint.GetLocalRot1Attr().Get())
        origin = transform_multiply(p0, q0, *transform_inverse(p1, q1))
        name = _prim_name(prim)
        link = links[prim_body[ends[1][0]]]
        link.parent, link.joint_name, link.origin_pos, link.origin_quat = prim_body[ends[0][0]], name, *origin
        if prim.IsA(UsdPhysics.FixedJoint):
            continue
        motion = _read_motion(path, prim, name)
        rel = prim.GetRelationship("newton:mimicJoint")
        if rel and rel.HasAuthoredTargets():
            pending_mimic.append((motion, prim, 1.0 / DEGREES if prim.IsA(UsdPhysics.RevoluteJoint) else 1.0))
        link.motions.append(motion)
        joint_order.append(name)
    return joint_order, pending_mimic


def _resolve_mimics(stage, path, pending) -> None:
    for motion, prim, unit in pending:
        targets = prim.GetRelationship("newton:mimicJoint").GetTargets()
        if len(targets) != 1 or not stage.GetPrimAtPath(targets[0]):
            raise ManipulatorFileError(path, f"joint {prim.GetPath()} newton:mimicJoint", "must target one joint")
        motion.mimic = (_prim_name(stage.GetPrimAtPath(targets[0])),
                        float(prim.GetAttribute("newton:mimicCoef1").Get()),
                        float(prim.GetAttribute("newton:mimicCoef0").Get()) * unit)


def _read_anchors(path, top) -> dict | None:
    bodies = top.GetAttribute("pchands:anchorBodies")
    if not (bodies and bodies.HasAuthoredValue()):
        return None
    offsets = np.array(top.GetAttribute("pchands:anchorOffsets").Get(), dtype=np.float64)
    names = list(bodies.Get())
    if offsets.shape != (len(names), 3):
        raise ManipulatorFileError(path, f"{top.GetPath()} pchands:anchorOffsets",
                                   f"expected {len(names)} offsets like pchands:anchorBodies, got {len(offsets)}")
    return {f"A_{i:02d}": (b, offsets[i]) for i, b in enumerate(names)}


def read_manipulator(path, root: str | None = None, prim_path: str | None = None) -> Manipulator:
    """Read a manipulator stage written by ``write_manipulator`` (or authored to the same layout).

    ``prim_path`` reads the manipulator at that prim (e.g. inside a scene) instead of the default prim.
    """
    path = Path(path)
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as err:
        raise ManipulatorFileError(path, "USD", str(err).strip()) from err
    return manipulator_from_prim(stage, path, stage.GetPrimAtPath(prim_path) if prim_path else stage.GetDefaultPrim(),
                                 root)


def manipulator_from_prim(stage, path, top, root: str | None = None) -> Manipulator:
    """The manipulator whose top prim (``pchands:format`` = manipulator) is ``top`` in an open stage read from
    ``path``."""
    if not top or top.GetAttribute("pchands:format").Get() != FORMAT:
        where = str(top.GetPath()) if top else "default prim"
        raise ManipulatorFileError(path, where, f"is not a manipulator stage (pchands:format = '{FORMAT}' missing)")
    links, prim_body, shapes = _read_bodies(path, top)
    joint_order, pending_mimic = _read_joints(path, top, links, prim_body)
    _resolve_mimics(stage, path, pending_mimic)
    name_attr = top.GetAttribute("pchands:name")
    return build_manipulator(
        name_attr.Get() if name_attr and name_attr.HasAuthoredValue() else top.GetName(),
        str(path), list(links.values()), joint_order,
        root=root or top.GetAttribute("pchands:rootBody").Get(),
        eef_body=top.GetAttribute("pchands:eefBody").Get(),
        anchors=_read_anchors(path, top), collision_shapes=shapes,
    )
