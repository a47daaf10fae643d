"""Convex collision parts of meshes, one rule for manipulators and objects: the convex hull where it fits the
mesh, CoACD parts where the hull overfills a closed mesh by more than 1.5×; CoACD results cached by mesh hash
when a cache folder is given."""

from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.io.files import save_npz_atomically
from pchands_warp.model.manipulator import CollisionShape, Manipulator

HULL_EXCESS_LIMIT = 1.5  # a hull more than 1.5x the volume of a closed mesh is too coarse: use CoACD parts
COACD_THRESHOLD = 0.05  # CoACD concavity threshold
COACD_MAX_PARTS = 16


def _coacd(mesh, threshold: float, max_parts: int) -> list[tuple[np.ndarray, np.ndarray]]:
    try:
        import coacd
    except ImportError:
        raise InputError("this mesh needs a convex decomposition, and CoACD is not installed: "
                         "pip install 'pchands_warp[convert]'") from None

    try:
        parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=threshold,
                                max_convex_hull=max_parts, seed=0)
    except Exception as err:  # CoACD raises bare RuntimeErrors on degenerate input
        raise InputError(f"CoACD could not decompose the mesh ({type(err).__name__}: {err})") from None
    return [(np.asarray(v), np.asarray(f)) for v, f in parts]


def convex_parts(vertices, faces, cache_dir: Path | None = None, threshold: float = COACD_THRESHOLD,
                 max_parts: int = COACD_MAX_PARTS) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces ``[(vertices, faces), …]`` of a mesh (module docstring)."""
    import trimesh

    mesh = trimesh.Trimesh(np.asarray(vertices, dtype=np.float64), np.asarray(faces), process=True)
    if len(mesh.faces) == 0:
        raise InputError("the mesh holds no triangles")
    try:
        hull = mesh.convex_hull
    except Exception as err:  # Qhull refuses flat or degenerate point sets
        raise InputError(f"the mesh has no convex hull (flat or degenerate: {err})") from None
    if not (mesh.is_watertight and mesh.volume > 0 and hull.volume > HULL_EXCESS_LIMIT * mesh.volume):
        return [(np.asarray(hull.vertices), np.asarray(hull.faces))]
    cache = None
    if cache_dir is not None:
        key = hashlib.sha256(mesh.vertices.tobytes() + mesh.faces.tobytes() + repr((threshold, max_parts)).encode())
        cache = Path(cache_dir) / f"coacd_{key.hexdigest()[:16]}.npz"
        if cache.exists():
            with np.load(cache) as data:
                return [(data[f"v{k}"], data[f"f{k}"]) for k in range(int(data["count"]))]
    parts = [(np.asarray(h.vertices), np.asarray(h.faces))
             for h in (trimesh.Trimesh(v, f).convex_hull for v, f in _coacd(mesh, threshold, max_parts))]
    if cache is not None:
        save_npz_atomically(cache, count=len(parts), **{f"v{k}": v for k, (v, _) in enumerate(parts)},
                            **{f"f{k}": f for k, (_, f) in enumerate(parts)})
    return parts


def read_mesh(path, what: str):
    """A triangle mesh from a file, with a clear error when it cannot be read."""
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as err:  # trimesh raises many kinds on malformed files
        raise FileFormatError(f"{path}: {what} could not be read as a mesh ({type(err).__name__}: {err})") from err
    if len(getattr(mesh, "faces", ())) == 0:
        raise FileFormatError(f"{path}: {what} holds no triangles")
    return mesh


def convex_collision(m: Manipulator) -> tuple[CollisionShape, ...]:
    """Collision shapes with every mesh read (files beside the model), scaled and replaced by convex parts
    (primitives kept)."""
    shapes = []
    for shape in m.collision_shapes:
        if shape.kind != "mesh":
            shapes.append(shape)
            continue
        if shape.vertices is None:
            if not Path(shape.mesh_path).is_file():
                raise FileNotFoundError(f"{m.source}: collision mesh of body '{shape.body}' not found: "
                                        f"{shape.mesh_path} (meshes are read from the paths the model gives, "
                                        "relative to its file)")
            mesh = read_mesh(shape.mesh_path, f"collision mesh of body '{shape.body}'")
            vertices, faces = np.asarray(mesh.vertices) * shape.size, np.asarray(mesh.faces)
        else:
            vertices, faces = shape.vertices * shape.size, shape.faces
        for v, f in convex_parts(vertices, faces):
            shapes.append(replace(shape, size=np.ones(3), mesh_path=None, vertices=np.round(v, 6), faces=f))
    return tuple(shapes)


def with_convex_collision(m: Manipulator) -> Manipulator:
    """``m`` with its collision meshes read and convexified (``m`` itself when none is unread: loaded stages
    already hold convex parts)."""
    if any(s.kind == "mesh" and s.vertices is None for s in m.collision_shapes):
        return replace(m, collision_shapes=convex_collision(m))
    return m
