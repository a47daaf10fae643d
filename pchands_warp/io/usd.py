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

from pchands_warp.core.errors import ManipulatorFileError
from pchands_warp.model.manipulator import JOINT_FIXED, JOINT_PRISMATIC, CollisionShape, Link, Manipulator, Motion, build_manipulator
from pchands_warp.io.files import gf_quatd, gf_quatf, save_stage_atomically, valid_identifier
from pchands_warp.core.transforms import (quat_between, quat_from_matrix, quat_rotate, quat_to_matrix,
                         transform_inverse, transform_multiply)

FORMAT = "pchands_warp.manipulator/1"
X_AXIS = np.array([1.0, 0.0, 0.0])


def _np_quat(q) -> np.ndarray:
    im = q.GetImaginary()
    return np.array([im[0], im[1], im[2], q.GetReal()], dtype=np.float64)


def _frame_pose(m: Manipulator, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from pchands_warp.kinematics.fk import fk

    result = fk(m, q0[None], device="cpu")
    return result.body_pos[0].astype(np.float64), result.body_quat[0].astype(np.float64)


def _write_shape(stage, path: Sdf.Path, shape: CollisionShape) -> None:
    if shape.kind == "mesh":
        if shape.vertices is None:
            raise ValueError(f"collision mesh of body '{shape.body}' has no vertices (read {shape.mesh_path} first)")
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
        raise ValueError(f"collision shape of body '{shape.body}': unknown kind '{shape.kind}'")
    gprim.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, shape.pos)))
    gprim.AddOrientOp(UsdGeom.XformOp.PrecisionFloat).Set(gf_quatf(shape.quat))
    if shape.kind == "box":
        gprim.AddScaleOp().Set(Gf.Vec3f(*map(float, shape.size)))
    UsdPhysics.CollisionAPI.Apply(gprim.GetPrim())


def write_manipulator(m: Manipulator, path, overwrite: bool = False) -> Path:
    """Write ``m`` as a USD stage at ``path`` (atomically: whole or not at all).

    Every body becomes a rigid body posed at q = 0 clipped to the limits; one joint per non-root body.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists; pass overwrite=True to replace it")
    if Path(m.source).resolve() == path.resolve():
        raise ValueError(f"{path}: refusing to overwrite the file this manipulator was loaded from")
    multi = [m.body_names[i] for i in range(m.n_bodies) if i and m.frame_parent[m.body_frame[i]] == m.body_frame[i] - 1
             and m.frame_names[m.body_frame[i] - 1].startswith(m.body_names[i] + "/")]
    if multi:
        raise ValueError(f"{m.source}: bodies {multi} have several joints; a USD stage holds one joint per body")

    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/" + valid_identifier(m.name))
    stage.SetDefaultPrim(root.GetPrim())
    UsdPhysics.ArticulationRootAPI.Apply(root.GetPrim())
    rp = root.GetPrim()
    rp.CreateAttribute("pchands:format", Sdf.ValueTypeNames.String, custom=True).Set(FORMAT)
    rp.CreateAttribute("pchands:name", Sdf.ValueTypeNames.String, custom=True).Set(m.name)
    rp.CreateAttribute("pchands:rootBody", Sdf.ValueTypeNames.String, custom=True).Set(m.body_names[0])
    rp.CreateAttribute("pchands:eefBody", Sdf.ValueTypeNames.String, custom=True).Set(m.eef_body)
    if m.has_anchors:
        frame_body = {int(f): name for f, name in zip(m.body_frame, m.body_names)}
        rp.CreateAttribute("pchands:anchorBodies", Sdf.ValueTypeNames.StringArray, custom=True).Set(
            [frame_body[int(f)] for f in m.anchor_frame])
        rp.CreateAttribute("pchands:anchorOffsets", Sdf.ValueTypeNames.Double3Array, custom=True).Set(
            [Gf.Vec3d(*map(float, o)) for o in m.anchor_offset])

    pos, quat = _frame_pose(m, np.clip(np.zeros(m.dof), m.lower, m.upper))
    body_path = {}
    for i, name in enumerate(m.body_names):
        prim_path = root.GetPath().AppendChild(valid_identifier(name))
        if prim_path in body_path.values():
            raise ValueError(f"{m.source}: body names collide as USD identifiers: '{name}'")
        body_path[name] = prim_path
        xf = UsdGeom.Xform.Define(stage, prim_path)
        xf.AddTranslateOp(UsdGeom.XformOp.PrecisionDouble).Set(Gf.Vec3d(*map(float, pos[i])))
        xf.AddOrientOp(UsdGeom.XformOp.PrecisionDouble).Set(gf_quatd(quat[i]))
        prim = xf.GetPrim()
        if valid_identifier(name) != name:
            prim.CreateAttribute("pchands:name", Sdf.ValueTypeNames.String, custom=True).Set(name)
        UsdPhysics.RigidBodyAPI.Apply(prim)
        if m.body_mass[i] > 0:
            mass = UsdPhysics.MassAPI.Apply(prim)
            mass.CreateMassAttr(float(m.body_mass[i]))
            mass.CreateCenterOfMassAttr(Gf.Vec3f(*map(float, m.body_com[i])))
            values, vectors = np.linalg.eigh(m.body_inertia[i])
            if np.linalg.det(vectors) < 0:
                vectors[:, 0] *= -1
            mass.CreateDiagonalInertiaAttr(Gf.Vec3f(*map(float, np.maximum(values, 0.0))))
            mass.CreatePrincipalAxesAttr(gf_quatf(quat_from_matrix(vectors)))
    for k, shape in enumerate(m.collision_shapes):
        _write_shape(stage, body_path[shape.body].AppendChild(f"collision_{k}"), shape)

    joints = UsdGeom.Scope.Define(stage, root.GetPath().AppendChild("joints"))
    dof_frame = m.dof_frame
    joint_path = {}
    for i in range(1, m.n_bodies):
        f = m.body_frame[i]
        parent_body = m.body_names[list(m.body_frame).index(m.frame_parent[f])]
        name = m.frame_joint_name[f] or f"{m.body_names[i]}_joint"
        jpath = joints.GetPath().AppendChild(valid_identifier(name))
        joint_path[f] = jpath
        kind = m.joint_type[f]
        align = np.array([0.0, 0.0, 0.0, 1.0]) if kind == JOINT_FIXED else quat_between(X_AXIS, m.joint_axis[f])
        pivot = m.joint_pivot[f]
        if kind == JOINT_FIXED:
            joint = UsdPhysics.FixedJoint.Define(stage, jpath)
        elif kind == JOINT_PRISMATIC:
            joint = UsdPhysics.PrismaticJoint.Define(stage, jpath)
        else:
            joint = UsdPhysics.RevoluteJoint.Define(stage, jpath)
        p0, q0 = transform_multiply(m.frame_origin_pos[f], m.frame_origin_quat[f], pivot, align)
        joint.CreateBody0Rel().SetTargets([body_path[parent_body]])
        joint.CreateBody1Rel().SetTargets([body_path[m.body_names[i]]])
        joint.CreateLocalPos0Attr(Gf.Vec3f(*map(float, p0)))
        joint.CreateLocalRot0Attr(gf_quatf(q0))
        joint.CreateLocalPos1Attr(Gf.Vec3f(*map(float, pivot)))
        joint.CreateLocalRot1Attr(gf_quatf(align))
        if valid_identifier(name) != name:
            joint.GetPrim().CreateAttribute("pchands:name", Sdf.ValueTypeNames.String, custom=True).Set(name)
        if kind == JOINT_FIXED:
            continue
        joint.CreateAxisAttr(UsdPhysics.Tokens.x)
        d = int(m.joint_dof[f])
        unit = 1.0 if kind == JOINT_PRISMATIC else 180.0 / np.pi
        bounds = sorted([m.joint_scale[f] * m.lower[d] + m.joint_offset[f], m.joint_scale[f] * m.upper[d] + m.joint_offset[f]])
        joint.CreateLowerLimitAttr(float(bounds[0] * unit))
        joint.CreateUpperLimitAttr(float(bounds[1] * unit))
        if dof_frame[d] == f and m.joint_offset[f] != 0.0:
            raise ValueError(f"{m.source}: joint '{name}' has an offset of its own (MJCF ref), which a USD stage cannot hold")
        if dof_frame[d] != f:
            prim = joint.GetPrim()
            prim.AddAppliedSchema("NewtonMimicAPI")
            leader = dof_frame[d]
            prim.CreateRelationship("newton:mimicJoint", custom=False).SetTargets(
                [joint_path.get(leader) or joints.GetPath().AppendChild(valid_identifier(m.frame_joint_name[leader]))])
            prim.CreateAttribute("newton:mimicCoef0", Sdf.ValueTypeNames.Float, custom=False).Set(float(m.joint_offset[f] * unit))
            prim.CreateAttribute("newton:mimicCoef1", Sdf.ValueTypeNames.Float, custom=False).Set(float(m.joint_scale[f]))

    return save_stage_atomically(stage, path)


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
        return CollisionShape(body, "cylinder", pos, quat, np.array([c.GetRadiusAttr().Get(), c.GetHeightAttr().Get(), 0.0]))
    raise ManipulatorFileError(path, str(prim.GetPath()), f"unsupported collision prim type '{prim.GetTypeName()}'")


def read_manipulator(path, root: str | None = None, prim_path: str | None = None) -> Manipulator:
    """Read a manipulator stage written by ``write_manipulator`` (or authored to the same layout).

    ``prim_path`` reads the manipulator at that prim (e.g. inside a scene) instead of the default prim.
    """
    path = Path(path)
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as err:
        raise ManipulatorFileError(path, "USD", str(err).strip()) from None
    return manipulator_from_prim(stage, path, stage.GetPrimAtPath(prim_path) if prim_path else stage.GetDefaultPrim(), root)


def manipulator_from_prim(stage, path, top, root: str | None = None) -> Manipulator:
    """The manipulator whose top prim (``pchands:format`` = manipulator) is ``top`` in an open stage read from ``path``."""
    if not top or top.GetAttribute("pchands:format").Get() != FORMAT:
        where = str(top.GetPath()) if top else "default prim"
        raise ManipulatorFileError(path, where, f"is not a manipulator stage (pchands:format = '{FORMAT}' missing)")
    links: dict[str, Link] = {}
    prim_body: dict[Sdf.Path, str] = {}
    shapes = []
    for prim in top.GetChildren():
        if not prim.HasAPI(UsdPhysics.RigidBodyAPI):
            continue
        name = _prim_name(prim)
        mass_api = UsdPhysics.MassAPI(prim)
        mass, com, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
        if prim.HasAPI(UsdPhysics.MassAPI):
            mass = float(mass_api.GetMassAttr().Get())
            com = np.array(mass_api.GetCenterOfMassAttr().Get(), dtype=np.float64)
            rot = quat_to_matrix(_np_quat(mass_api.GetPrincipalAxesAttr().Get()))
            inertia = rot @ np.diag(np.array(mass_api.GetDiagonalInertiaAttr().Get(), dtype=np.float64)) @ rot.T
        links[name] = Link(name, None, "", np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), [], mass, com, inertia)
        prim_body[prim.GetPath()] = name
        shapes.extend(s for s in (_read_shape(path, name, c) for c in prim.GetChildren()) if s is not None)

    joint_order = []
    joints_scope = top.GetChild("joints")
    pending_mimic = []
    for prim in joints_scope.GetChildren() if joints_scope else []:
        joint = UsdPhysics.Joint(prim)
        if not joint:
            continue
        where = f"joint {prim.GetPath()}"
        ends = [joint.GetBody0Rel().GetTargets(), joint.GetBody1Rel().GetTargets()]
        if any(len(t) != 1 or t[0] not in prim_body for t in ends):
            raise ManipulatorFileError(path, where, "body0 and body1 must each name one body of this manipulator")
        parent, child = prim_body[ends[0][0]], prim_body[ends[1][0]]
        p0, q0 = np.array(joint.GetLocalPos0Attr().Get(), float), _np_quat(joint.GetLocalRot0Attr().Get())
        p1, q1 = np.array(joint.GetLocalPos1Attr().Get(), float), _np_quat(joint.GetLocalRot1Attr().Get())
        origin = transform_multiply(p0, q0, *transform_inverse(p1, q1))
        name = _prim_name(prim)
        link = links[child]
        link.parent, link.joint_name, link.origin_pos, link.origin_quat = parent, name, origin[0], origin[1]
        if prim.IsA(UsdPhysics.FixedJoint):
            continue
        revolute = prim.IsA(UsdPhysics.RevoluteJoint)
        if not revolute and not prim.IsA(UsdPhysics.PrismaticJoint):
            raise ManipulatorFileError(path, where, f"joint type '{prim.GetTypeName()}' is not supported")
        token = (UsdPhysics.RevoluteJoint(prim) if revolute else UsdPhysics.PrismaticJoint(prim)).GetAxisAttr().Get()
        axis = quat_rotate(q1, np.eye(3)["XYZ".index(str(token))])
        typed = UsdPhysics.RevoluteJoint(prim) if revolute else UsdPhysics.PrismaticJoint(prim)
        unit = np.pi / 180.0 if revolute else 1.0
        lower, upper = typed.GetLowerLimitAttr().Get(), typed.GetUpperLimitAttr().Get()
        motion = Motion(name, "revolute" if revolute else "prismatic", axis, p1,
                        -np.inf if lower is None else lower * unit, np.inf if upper is None else upper * unit)
        mimic_rel = prim.GetRelationship("newton:mimicJoint")
        if mimic_rel and mimic_rel.HasAuthoredTargets():
            pending_mimic.append((motion, prim, unit))
        link.motions.append(motion)
        joint_order.append(name)
    for motion, prim, unit in pending_mimic:
        targets = prim.GetRelationship("newton:mimicJoint").GetTargets()
        if len(targets) != 1 or not stage.GetPrimAtPath(targets[0]):
            raise ManipulatorFileError(path, f"joint {prim.GetPath()} newton:mimicJoint", "must target one joint")
        motion.mimic = (_prim_name(stage.GetPrimAtPath(targets[0])),
                        float(prim.GetAttribute("newton:mimicCoef1").Get()),
                        float(prim.GetAttribute("newton:mimicCoef0").Get()) * unit)

    anchors = None
    bodies_attr = top.GetAttribute("pchands:anchorBodies")
    if bodies_attr and bodies_attr.HasAuthoredValue():
        offsets = np.array(top.GetAttribute("pchands:anchorOffsets").Get(), dtype=np.float64)
        anchors = {f"A_{i:02d}": (b, offsets[i]) for i, b in enumerate(bodies_attr.Get())}
    name_attr = top.GetAttribute("pchands:name")
    return build_manipulator(
        name_attr.Get() if name_attr and name_attr.HasAuthoredValue() else top.GetName(),
        str(path), list(links.values()), joint_order,
        root=root or top.GetAttribute("pchands:rootBody").Get(),
        eef_body=top.GetAttribute("pchands:eefBody").Get(),
        anchors=anchors, collision_shapes=shapes,
    )
