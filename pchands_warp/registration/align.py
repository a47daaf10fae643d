"""Rigid pre-alignment of a template to a scan, with trimesh's registration: Umeyama/Kabsch
(``trimesh.registration.procrustes``) on landmarks where at least three are given, else ICP
(``trimesh.registration.icp`` against points sampled evenly over the template's surface: its vertices alone
leave large flat links, such as a robot's palm, nearly empty) from the centroid-aligned principal axes (the
four proper sign choices) and the identity, keeping the lowest mean residual.

kiss-icp is made for LiDAR odometry (sequential sweeps, voxel maps, adaptive thresholds), not for one small
partial scan against a closed template surface, so it is not used here.
"""

from __future__ import annotations

import numpy as np

ICP_POINTS = 800  # target points used by ICP
ICP_ITERATIONS = 30
TEMPLATE_SAMPLES = 6000  # points sampled over the template surface for ICP and the residual
NORMAL_PENALTY = 0.01  # m of residual for reversed normals


def _principal_axes(points: np.ndarray) -> np.ndarray:
    centred = points - points.mean(0)
    _, vectors = np.linalg.eigh(centred.T @ centred)
    axes = vectors[:, ::-1]
    if np.linalg.det(axes) < 0:
        axes[:, 2] *= -1
    return axes


def _rotated(normals: np.ndarray | None, matrix: np.ndarray) -> np.ndarray | None:
    return None if normals is None else normals @ matrix[:3, :3].T


def _residual(tree, sample_normals: np.ndarray, points: np.ndarray, normals: np.ndarray | None) -> float:
    """Mean distance of points to the template's surface samples, plus ``NORMAL_PENALTY`` times the mean
    (1 - cos) / 2 of the angle between each point's normal and its nearest sample's (a one-sided scan fits a flat
    hand's other side almost as closely, but with its normals reversed)."""
    distance, nearest = tree.query(points)
    score = float(distance.mean())
    if normals is not None:
        score += NORMAL_PENALTY * float((1.0 - (normals * sample_normals[nearest]).sum(1)).mean() / 2.0)
    return score


def rigid_alignment(template_points: np.ndarray, template_faces: np.ndarray, target_points: np.ndarray,
                    target_normals: np.ndarray | None = None, template_landmarks: np.ndarray | None = None,
                    landmarks: np.ndarray | None = None, seed: int = 0) -> list[tuple[np.ndarray, float]]:
    """Candidate ``(matrix [4, 4], score m)`` pairs, best first: rigid transforms taking the template (the surface
    ``template_points``/``template_faces`` in its root frame) onto the target, scored by the mean distance to the
    template's surface (with a normal term where the target has normals). Landmarks give one candidate; ICP
    (against ``TEMPLATE_SAMPLES`` points sampled over the surface, a k-d tree) gives one per start, since a
    partial scan of an articulated hand can fit a flipped template about as well as the right one (the caller
    tells them apart after fitting the joints)."""
    import trimesh
    from scipy.spatial import cKDTree

    mesh = trimesh.Trimesh(template_points, template_faces, process=False)
    surface, face = trimesh.sample.sample_surface(mesh, TEMPLATE_SAMPLES, seed=seed)
    surface_normals = mesh.face_normals[face]
    tree = cKDTree(surface)
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(target_points), min(ICP_POINTS, len(target_points)), replace=False)
    sample = target_points[pick]
    normals = None if target_normals is None else target_normals[pick]
    if landmarks is not None and template_landmarks is not None:
        valid = ~np.isnan(landmarks).any(1)
        if valid.sum() >= 3:
            matrix, _, _ = trimesh.registration.procrustes(template_landmarks[valid], landmarks[valid],
                                                           reflection=False, scale=False)
            inverse = np.linalg.inv(matrix)
            return [(matrix, _residual(tree, surface_normals, trimesh.transform_points(sample, inverse),
                                       _rotated(normals, inverse)))]
    found = []
    a_axes, b_axes = _principal_axes(sample), _principal_axes(surface)
    candidates = [np.eye(3)]
    for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        flip = np.diag([sx, sy, sx * sy])
        candidates.append(b_axes @ flip @ a_axes.T)  # target axes onto the template's
    for rotation in candidates:
        initial = np.eye(4)
        initial[:3, :3] = rotation
        initial[:3, 3] = surface.mean(0) - rotation @ sample.mean(0)
        matrix, _, _ = trimesh.registration.icp(sample, surface, initial=initial,
                                                max_iterations=ICP_ITERATIONS, reflection=False, scale=False)
        found.append((np.linalg.inv(matrix), _residual(tree, surface_normals, trimesh.transform_points(sample, matrix),
                                                       _rotated(normals, matrix))))
    return sorted(found, key=lambda c: c[1])
