"""Import a manipulator file into a pchands USD stage with convex collision geometry."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pchands_warp.io.usd import write_manipulator
from pchands_warp.io.library import load_manipulator
from pchands_warp.model.manipulator import CollisionShape, Manipulator

HULL_EXCESS_LIMIT = 1.5  # a hull more than 1.5x the volume of a watertight mesh is too coarse: use coacd parts
COACD_THRESHOLD = 0.08
COACD_MAX_PARTS = 8


def convex_parts(vertices: np.ndarray, faces: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convex pieces of a mesh: its hull, or coacd parts where the hull overfills a watertight mesh."""
    import trimesh

    mesh = trimesh.Trimesh(vertices, faces, process=True)
    hull = mesh.convex_hull
    if mesh.is_watertight and mesh.volume > 0 and hull.volume > HULL_EXCESS_LIMIT * mesh.volume:
        import coacd

        coacd.set_log_level("error")
        parts = coacd.run_coacd(coacd.Mesh(mesh.vertices, mesh.faces), threshold=COACD_THRESHOLD,
                                max_convex_hull=COACD_MAX_PARTS, seed=0)
        return [(np.asarray(v), np.asarray(f)) for v, f in parts]
    return [(hull.vertices, hull.faces)]


def convex_collision(m: Manipulator) -> list[CollisionShape]:
    """Collision shapes with every mesh read, scaled and replaced by convex parts (primitives kept)."""
    import trimesh

    shapes = []
    for shape in m.collision_shapes:
        if shape.kind != "mesh":
            shapes.append(shape)
            continue
        if shape.vertices is None:
            if not Path(shape.mesh_path).is_file():
                raise FileNotFoundError(f"{m.source}: collision mesh of body '{shape.body}' not found: {shape.mesh_path}")
            mesh = trimesh.load(shape.mesh_path, force="mesh")
            vertices, faces = np.asarray(mesh.vertices) * shape.size, np.asarray(mesh.faces)
        else:
            vertices, faces = shape.vertices * shape.size, shape.faces
        for v, f in convex_parts(vertices, faces):
            shapes.append(replace(shape, size=np.ones(3), mesh_path=None, vertices=np.round(v, 6), faces=f))
    return shapes


def import_manipulator(source, out, root: str | None = None, name: str | None = None, overwrite: bool = False) -> Path:
    """Load ``source`` (URDF, MJCF or USD), convexify its collision meshes and write a USD stage at ``out``."""
    m = load_manipulator(source, root=root)
    m = replace(m, name=name or m.name, collision_shapes=convex_collision(m))
    return write_manipulator(m, out, overwrite=overwrite)
