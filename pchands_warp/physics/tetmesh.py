"""Tetrahedral meshes: made from a closed surface with TetGen, read and written as USD ``TetMesh`` prims.

TetGen (the ``tetgen`` package, MIT wrapper of the AGPL TetGen library; an optional dependency, install
``pchands_warp[mesh]``) is a constrained Delaunay mesher: it keeps the input surface as the boundary, which
registration needs so that surface and volume share vertices, and it needs only numpy.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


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
        raise ValueError("vertices/faces: the surface must be closed (watertight) to be tetrahedralized")
    kwargs = {"quality": True, "minratio": float(min_ratio), "nobisect": bool(keep_surface)}
    if max_volume is not None:
        kwargs["maxvolume"] = float(max_volume)
    nodes, tets, *_ = tetgen.TetGen(surface.vertices, surface.faces).tetrahedralize(**kwargs)
    tets = np.asarray(tets, dtype=np.int64)
    shape = np.stack([nodes[tets[:, k]] - nodes[tets[:, 0]] for k in (1, 2, 3)], axis=-1)
    flip = np.linalg.det(shape) < 0
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    return np.asarray(nodes, dtype=np.float64), tets


def write_tetmesh(path, nodes, tets, prim_path: str = "/TetMesh", overwrite: bool = False) -> Path:
    """Write a USD stage holding one ``UsdGeom.TetMesh`` (its surface faces computed), whole or not at all."""
    from pxr import Gf, Usd, UsdGeom, Vt

    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists; pass overwrite=True to replace it")
    nodes = np.asarray(nodes, dtype=np.float64)
    tets = np.asarray(tets, dtype=np.int64)
    if tets.ndim != 2 or tets.shape[1] != 4 or (tets.size and (tets.min() < 0 or tets.max() >= len(nodes))):
        raise ValueError(f"tets: expected [T, 4] indices into {len(nodes)} nodes")
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    mesh = UsdGeom.TetMesh.Define(stage, prim_path)
    stage.SetDefaultPrim(mesh.GetPrim())
    mesh.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in nodes]))
    mesh.CreateTetVertexIndicesAttr(Vt.Vec4iArray([Gf.Vec4i(*map(int, t)) for t in tets]))
    mesh.CreateSurfaceFaceVertexIndicesAttr(UsdGeom.TetMesh.ComputeSurfaceFaces(mesh, Usd.TimeCode.Default()))
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=path.suffix or ".usda", dir=path.parent)
    os.close(fd)
    try:
        stage.GetRootLayer().Export(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def read_tetmesh(path, prim_path: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(nodes [N, 3], tets [T, 4])`` of a ``TetMesh`` prim (the default prim unless ``prim_path``)."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    prim = stage.GetPrimAtPath(prim_path) if prim_path else stage.GetDefaultPrim()
    if not prim or not prim.IsA(UsdGeom.TetMesh):
        raise ValueError(f"{path}: {prim_path or 'default prim'} is not a TetMesh")
    mesh = UsdGeom.TetMesh(prim)
    return (np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64),
            np.asarray(mesh.GetTetVertexIndicesAttr().Get(), dtype=np.int64).reshape(-1, 4))
