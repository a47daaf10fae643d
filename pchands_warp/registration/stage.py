"""Template stages: a ``UsdSkel.Skeleton`` (the manipulator's bodies as joints), the canonical surface as a
``UsdGeom.Mesh`` and the canonical volume as a ``UsdGeom.TetMesh``, both bound to the skeleton with UsdSkel's
skinning primvars (``primvars:skel:jointIndices`` / ``jointWeights``, ``elementSize`` = bones per point).

The default prim ``/Template`` names its manipulator (``pchands:manipulator``, a bundled name or a path relative
to the stage) and its rest configuration (``pchands:restQ``). The TetMesh's points are all nodes, the surface
vertices first; the Mesh's points are those surface vertices.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pchands_warp.io.library import as_manipulator, bundled_names, load_manipulator, stages_dir
from pchands_warp.registration.template import Template, rigid_template

TEMPLATE_KIND = "pchands:registrationTemplate"


def _joint_paths(manipulator) -> list[str]:
    """UsdSkel joint paths of the bodies (each body's path through its parent bodies)."""
    frame_body = {int(f): b for b, f in enumerate(manipulator.body_frame)}
    paths = []
    for b, name in enumerate(manipulator.body_names):
        parts, frame = [name], int(manipulator.frame_parent[manipulator.body_frame[b]])
        while frame >= 0:
            if frame in frame_body:
                parts.append(manipulator.body_names[frame_body[frame]])
            frame = int(manipulator.frame_parent[frame])
        paths.append("/".join(reversed(parts)))
    return paths


def template_stage(template: Template, manipulator_ref: str):
    """An in-memory stage of ``template`` (see the module docstring)."""
    from pxr import Gf, Sdf, UsdGeom, UsdSkel, Vt

    from pchands_warp.io.stage import gf_pose_matrix, new_stage, set_custom
    from pchands_warp.kinematics.fk import fk

    stage = new_stage(physics=False)
    root = UsdSkel.Root.Define(stage, "/Template")
    stage.SetDefaultPrim(root.GetPrim())
    prim = root.GetPrim()
    set_custom(prim, "pchands:kind", TEMPLATE_KIND)
    set_custom(prim, "pchands:manipulator", manipulator_ref)
    prim.CreateAttribute("pchands:restQ", Sdf.ValueTypeNames.DoubleArray, custom=True).Set(
        Vt.DoubleArray([float(v) for v in template.rest_q]))
    m = template.manipulator
    skeleton = UsdSkel.Skeleton.Define(stage, "/Template/Skeleton")
    skeleton.CreateJointsAttr(Vt.TokenArray(_joint_paths(m)))
    rest = fk(m, template.rest_q[None])
    world = [gf_pose_matrix(p, q) for p, q in zip(rest.body_pos[0], rest.body_quat[0])]
    skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray(world))
    local = []
    for b in range(m.n_bodies):
        frame = int(m.frame_parent[m.body_frame[b]])
        parents = [i for i, f in enumerate(m.body_frame) if f == frame]
        while frame >= 0 and not parents:
            frame = int(m.frame_parent[frame])
            parents = [i for i, f in enumerate(m.body_frame) if f == frame]
        local.append(world[b] * world[parents[0]].GetInverse() if parents else world[b])
    skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray(local))

    def bind(gprim, count):
        binding = UsdSkel.BindingAPI.Apply(gprim.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skeleton.GetPath()])
        k = template.bone_body.shape[1]
        binding.CreateJointIndicesPrimvar(False, k).Set(Vt.IntArray.FromNumpy(
            template.bone_body[:count].astype(np.int32).ravel()))
        binding.CreateJointWeightsPrimvar(False, k).Set(Vt.FloatArray.FromNumpy(
            template.bone_weight[:count].astype(np.float32).ravel()))
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))

    surface = UsdGeom.Mesh.Define(stage, "/Template/Surface")
    surface.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(template.surface_nodes.astype(np.float32)))
    surface.CreateFaceVertexCountsAttr(Vt.IntArray([3] * len(template.faces)))
    surface.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(template.faces.astype(np.int32).ravel()))
    surface.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    bind(surface, template.n_surface)
    if template.tets is not None:
        volume = UsdGeom.TetMesh.Define(stage, "/Template/Volume")
        volume.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(template.nodes.astype(np.float32)))
        volume.CreateTetVertexIndicesAttr(Vt.Vec4iArray.FromNumpy(template.tets.astype(np.int32)))
        volume.CreateSurfaceFaceVertexIndicesAttr(Vt.Vec3iArray.FromNumpy(template.faces.astype(np.int32)))
        bind(volume, template.n_nodes)
    return stage


def write_template(template: Template, path, manipulator_ref: str | None = None, overwrite: bool = False) -> Path:
    """Write ``template`` as a USD stage, whole or not at all. ``manipulator_ref`` is the bundled name or path
    its stage records (default: the manipulator's name)."""
    from pchands_warp.io.files import check_output, save_stage_atomically

    path = check_output(path, (".usda", ".usd", ".usdc"), overwrite=overwrite)
    return save_stage_atomically(template_stage(template, manipulator_ref or template.manipulator.name), path)


def is_template_stage(path) -> bool:
    """Whether ``path`` is a USD stage whose default prim is a registration template."""
    if Path(path).suffix.lower() not in (".usd", ".usda", ".usdc"):
        return False
    from pxr import Usd

    stage = Usd.Stage.Open(str(path))
    prim = stage.GetDefaultPrim() if stage else None
    attr = prim.GetAttribute("pchands:kind") if prim else None
    return bool(attr) and attr.Get() == TEMPLATE_KIND


def read_template(path) -> Template:
    """The ``Template`` of a template stage (its manipulator loaded by bundled name or relative path)."""
    from pxr import UsdGeom, UsdSkel

    from pchands_warp.io.stage import open_stage

    path = Path(path)
    stage = open_stage(path)
    prim = stage.GetDefaultPrim()
    ref = prim.GetAttribute("pchands:manipulator").Get()
    candidate = path.parent / ref
    manipulator = load_manipulator(candidate if candidate.suffix and candidate.exists() else ref)
    rest_q = np.asarray(prim.GetAttribute("pchands:restQ").Get(), dtype=np.float64)
    surface = UsdGeom.Mesh(stage.GetPrimAtPath("/Template/Surface"))
    faces = np.asarray(surface.GetFaceVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 3)
    n_surface = len(surface.GetPointsAttr().Get())
    volume_prim = stage.GetPrimAtPath("/Template/Volume")
    carrier = volume_prim if volume_prim else surface.GetPrim()
    nodes = np.asarray(UsdGeom.PointBased(carrier).GetPointsAttr().Get(), dtype=np.float64)
    binding = UsdSkel.BindingAPI(carrier)
    indices, weights = binding.GetJointIndicesPrimvar(), binding.GetJointWeightsPrimvar()
    k = indices.GetElementSize()
    tets = np.asarray(UsdGeom.TetMesh(volume_prim).GetTetVertexIndicesAttr().Get(), dtype=np.int64).reshape(
        -1, 4) if volume_prim else None
    weight = np.asarray(weights.Get(), dtype=np.float64).reshape(-1, k)
    return Template(name=path.stem, manipulator=manipulator, rest_q=rest_q, nodes=nodes, faces=faces,
                    n_surface=n_surface, bone_body=np.asarray(indices.Get(), dtype=np.int64).reshape(-1, k),
                    bone_weight=weight / weight.sum(1, keepdims=True), tets=tets, source=str(path))


def load_template(name_or_path) -> Template:
    """A template by bundled name or file: a template stage (``stages_usd/templates/<name>.usda`` or a path,
    see ``registration.stage``), else a bundled manipulator or manipulator file as a rigid template."""
    path = Path(name_or_path)
    bundled = stages_dir() / "templates" / f"{name_or_path}.usda"
    if not path.exists() and not path.suffix and bundled.exists():
        path = bundled
    if path.exists() and is_template_stage(path):
        return read_template(path)
    try:
        return rigid_template(as_manipulator(name_or_path))
    except FileNotFoundError:
        raise FileNotFoundError(f"{name_or_path}: no such template file, and no bundled template or manipulator "
                                f"of that name (templates: {', '.join(bundled_names('templates'))})") from None
