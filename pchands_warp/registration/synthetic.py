"""Synthetic ground truth for registration: a template at a random pose with smooth volumetric offsets,
sampled as a noisy point cloud seen from all sides or from one side (the half facing a view direction,
unoccluded)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.registration.targets import Target
from pchands_warp.registration.template import Template


@dataclass
class SyntheticScan:
    """The truth (``q``, base ``position``/``rotation``, ``offsets``, its surface ``vertices``/``faces``,
    ``anchors [22, 3]``), the noise-free samples ``clean [P, 3]`` and the ``target`` (noisy points, normals)."""

    q: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    offsets: np.ndarray | None
    vertices: np.ndarray
    faces: np.ndarray
    anchors: np.ndarray
    clean: np.ndarray
    target: Target


def random_rotation(rng: np.random.Generator, max_angle: float = np.pi) -> np.ndarray:
    """A rotation matrix about a uniformly random axis by an angle uniform in [0, max_angle]."""
    from pchands_warp.core.transforms import quat_from_axis_angle, quat_to_matrix

    axis = rng.normal(size=3)
    return quat_to_matrix(quat_from_axis_angle(axis / np.linalg.norm(axis), rng.uniform(0, max_angle)))


def smooth_offsets(template: Template, rng: np.random.Generator, amplitude: float = 0.003, centres: int = 8,
                   width: float = 0.02) -> np.ndarray:
    """Offsets ``[N, 3]``: a sum of Gaussian bumps (``width`` m) at random nodes with random directions,
    scaled so the largest offset is ``amplitude`` m."""
    nodes = template.nodes
    picks = nodes[rng.choice(len(nodes), centres, replace=False)]
    directions = rng.normal(size=(centres, 3))
    d2 = ((nodes[:, None] - picks[None]) ** 2).sum(-1)
    field = np.exp(-d2 / (2 * width ** 2)) @ directions
    return amplitude * field / np.linalg.norm(field, axis=1).max()


def visible(vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, normals: np.ndarray,
            view: np.ndarray) -> np.ndarray:
    """Which surface points face ``view`` (a unit direction towards the viewer) and see it unoccluded."""
    import trimesh

    facing = normals @ view > 0.05
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    origins = points[facing] + 1e-5 * view
    hit = mesh.ray.intersects_any(origins, np.tile(view, (len(origins), 1)))
    out = np.zeros(len(points), bool)
    out[np.flatnonzero(facing)[~hit]] = True
    return out


def visible_joints(template: Template, scan: SyntheticScan, within: float = 1e-3) -> np.ndarray:
    """Indices of the joints whose moving link the scan sees (a true surface vertex within ``within`` m of a
    noise-free sample), for rigid templates (each vertex skinned to one link)."""
    from pchands_warp.physics.nearest import NearestPoints

    m = template.manipulator
    index, _ = NearestPoints(scan.clean, within).query(scan.vertices)
    seen_frames = set(m.body_frame[np.unique(template.bone_body[index >= 0, 0])].tolist())
    return np.array([j for j, f in enumerate(m.dof_frame) if int(f) in seen_frames], dtype=int)


def synthetic_scan(template: Template, seed: int = 0, n_points: int = 5000, noise: float = 0.0003,
                   partial: bool = True, amplitude: float = 0.003, flexion: float = 0.5,
                   max_rotation: float = np.pi, frame: int = 0, motion: float = 0.0) -> SyntheticScan:
    """A scan of ``template`` at a random pose: joints uniform over the lower ``flexion`` fraction of their
    ranges (from the rest configuration), a random base rotation (up to ``max_rotation``) and position,
    smooth offsets up to ``amplitude`` m (deformable templates), ``n_points`` area-uniform samples (before the
    view cut) with Gaussian noise of ``noise`` m per axis; ``partial`` keeps the half seen from a random side.
    ``frame`` and ``motion`` make sequences: frame k closes every joint by k * motion of its range and moves the
    base by k mm along x (the same seed draws the same start, offsets and view)."""
    import trimesh

    rng = np.random.default_rng(seed)
    m = template.manipulator
    q = np.clip(template.rest_q + flexion * rng.random(m.dof) * (m.upper - template.rest_q), m.lower, m.upper)
    q = np.clip(q + frame * motion * (m.upper - m.lower), m.lower, m.upper)
    rotation = random_rotation(rng, max_rotation)
    position = rng.uniform(-0.05, 0.05, 3) + np.array([0.001 * frame, 0.0, 0.0])
    offsets = smooth_offsets(template, rng, amplitude) if template.deformable else None
    vertices, faces = template.surface(q, offsets, position, rotation)
    anchors = template.anchors(q, position, rotation)[0] if m.has_anchors else np.zeros((0, 3))
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    points, face = trimesh.sample.sample_surface(mesh, n_points, seed=int(rng.integers(2 ** 31)))
    normals = mesh.face_normals[face]
    if partial:
        view = rng.normal(size=3)
        keep = visible(vertices, faces, points, normals, view / np.linalg.norm(view))
        points, normals = points[keep], normals[keep]
    noisy = points + rng.normal(scale=noise, size=points.shape)
    return SyntheticScan(q, position, rotation, offsets, vertices, faces, anchors, points,
                         Target(noisy, normals, None, f"synthetic seed {seed}"))
