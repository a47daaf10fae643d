"""Collision shapes as triangle meshes, and point samples of a manipulator's link surfaces (host geometry)."""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_rotate
from pchands_warp.model.manipulator import CollisionShape, Manipulator

PRIMITIVE_SECTIONS = 16  # cylinder facets; spheres are icospheres of 2 subdivisions


def shape_mesh(shape: CollisionShape) -> tuple[np.ndarray, np.ndarray]:
    """A collision shape as a closed triangle mesh ``(vertices [V, 3], faces [F, 3])`` in its body's frame
    (primitives meshed by trimesh)."""
    import trimesh

    if shape.kind == "mesh":
        if shape.vertices is None:
            raise InputError(f"collision mesh of body '{shape.body}' is not loaded (read {shape.mesh_path} or "
                             "load a converted USD stage)")
        v, f = np.asarray(shape.vertices) * shape.size, np.asarray(shape.faces)
    elif shape.kind == "box":
        m = trimesh.creation.box(extents=shape.size)
        v, f = m.vertices, m.faces
    elif shape.kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=shape.size[0])
        v, f = m.vertices, m.faces
    else:
        m = trimesh.creation.cylinder(radius=shape.size[0], height=shape.size[1], sections=PRIMITIVE_SECTIONS)
        v, f = m.vertices, m.faces
    return shape.pos + quat_rotate(shape.quat, v), np.asarray(f, dtype=np.int32)


def surface_samples(m: Manipulator, spacing: float = 0.005, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points on every collision shape's surface, about ``spacing`` metres apart: ``(frame [P], offset [P, 3])``
    in the frames of the shapes' bodies (hull vertices plus area-uniform samples), for ``kinematics.PointSet``."""
    import trimesh

    if spacing <= 0:
        raise InputError(f"must be positive, got {spacing}", parameter="spacing")
    frames, offsets = [], []
    for k, shape in enumerate(m.collision_shapes):
        v, f = shape_mesh(shape)
        mesh = trimesh.Trimesh(v, f, process=False)
        count = int(np.ceil(mesh.area / spacing ** 2))
        points = np.concatenate([v, trimesh.sample.sample_surface_even(mesh, count, seed=seed + k)[0]]) if count else v
        frames.append(np.full(len(points), m.body_frame[m.body_index(shape.body)]))
        offsets.append(points)
    if not frames:
        return np.zeros(0, np.int32), np.zeros((0, 3))
    return np.concatenate(frames).astype(np.int32), np.concatenate(offsets)
