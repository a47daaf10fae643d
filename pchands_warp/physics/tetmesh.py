"""Tetrahedral meshes: made from a closed surface with TetGen, read and written as USD ``TetMesh`` prims.

TetGen (the ``tetgen`` package, MIT wrapper of the AGPL TetGen library; an optional dependency, install
``pchands_warp[mesh]``) is a constrained Delaunay mesher: it keeps the input surface as the boundary, which
registration needs so that surface and volume share vertices, and it needs only numpy.
"""

from __future__ import annotations

import contextlib
import tempfile
from pathlib import Path

import numpy as np

from pchands_warp.core.arrays import check_finite, check_indices, check_shape
from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.io.files import check_output, save_stage_atomically
from pchands_warp.io.stage import new_stage, open_stage
from pchands_warp.io.usd import USD_SUFFIXES


def tetrahedralize(vertices, faces, max_volume: float | None = None, min_ratio: float = 1.5,
                   keep_surface: bool = False):
    """``(nodes [N, 3], tets [T, 4])`` filling the closed surface; tets are positively oriented.

    ``max_volume`` bounds each tet's volume (m^3); ``min_ratio`` bounds the radius-edge ratio (quality);
    ``keep_surface`` adds no Steiner points on the boundary (TetGen's -Y), so its faces stay the input's.
    """
    import tetgen
    import trimesh

    surface = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, int), process=True)
    if not surface.is_watertight:
        raise InputError("vertices/faces: the surface must be closed (watertight) to be tetrahedralized")
    kwargs = {"quality": True, "minratio": float(min_ratio), "nobisect": bool(keep_surface)}
    if max_volume is not None:
        kwargs["maxvolume"] = float(max_volume)
    with tempfile.TemporaryDirectory() as scratch, contextlib.chdir(scratch):  # TetGen writes _skipped.* to cwd
        nodes, tets, *_ = tetgen.TetGen(surface.vertices, surface.faces).tetrahedralize(**kwargs)
    tets = np.asarray(tets, dtype=np.int64)
    shape = np.stack([nodes[tets[:, k]] - nodes[tets[:, 0]] for k in (1, 2, 3)], axis=-1)
    flip = np.linalg.det(shape) < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    return np.asarray(nodes, dtype=np.float64), tets


def write_tetmesh(path, nodes, tets, prim_path: str = "/TetMesh", overwrite: bool = False) -> Path:
    """Write a USD stage holding one ``UsdGeom.TetMesh`` (its surface faces computed), whole or not at all; an
    existing file only with ``overwrite``."""
    from pxr import Usd, UsdGeom, Vt

    path = check_output(path, USD_SUFFIXES, overwrite=overwrite)
    check_shape("nodes", nodes, ("V", 3))
    check_finite("nodes", nodes)
    check_shape("tets", tets, ("T", 4))
    check_indices("tets", tets, len(nodes))
    stage = new_stage(physics=False)
    mesh = UsdGeom.TetMesh.Define(stage, prim_path)
    stage.SetDefaultPrim(mesh.GetPrim())
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(nodes, dtype=np.float32)))
    mesh.CreateTetVertexIndicesAttr(Vt.Vec4iArray.FromNumpy(np.asarray(tets, dtype=np.int32)))
    mesh.CreateSurfaceFaceVertexIndicesAttr(UsdGeom.TetMesh.ComputeSurfaceFaces(mesh, Usd.TimeCode.Default()))
    return save_stage_atomically(stage, path)


def read_tetmesh(path, prim_path: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes [N, 3], tets [T, 4])`` of a ``TetMesh`` prim (the default prim unless ``prim_path``)."""
    from pxr import UsdGeom

    stage = open_stage(path)
    prim = stage.GetPrimAtPath(prim_path) if prim_path else stage.GetDefaultPrim()
    if not prim or not prim.IsA(UsdGeom.TetMesh):
        raise FileFormatError(f"{path}: {prim_path or 'default prim'} is not a TetMesh")
    mesh = UsdGeom.TetMesh(prim)
    return (np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64),
            np.asarray(mesh.GetTetVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 4))
