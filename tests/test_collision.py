"""Collision penalties against trimesh's signed distance, numpy references and finite differences."""

import numpy as np
import pytest
import torch
import trimesh

from numdiff import central_difference
from pchands_warp.physics import collision

RNG = np.random.default_rng(0)


def sphere():
    return trimesh.creation.icosphere(subdivisions=3, radius=0.05)


def box():
    return trimesh.creation.box(extents=[0.08, 0.05, 0.03])


def reference_sdf(mesh, points):
    """trimesh's signed distance is positive inside; ours is negative inside."""
    return -trimesh.proximity.signed_distance(mesh, points)


@pytest.mark.parametrize("make", [sphere, box])
def test_signed_distance_matches_trimesh(make):
    mesh = make()
    points = RNG.uniform(-0.07, 0.07, (300, 3))
    d = collision.signed_distance(mesh.vertices, mesh.faces, points)
    np.testing.assert_allclose(d, reference_sdf(mesh, points), atol=1e-6)
    assert (d < 0).any() and (d > 0).any()


def test_points_exactly_on_the_surface():
    mesh = sphere()
    q = collision.CollisionMesh(mesh.vertices, mesh.faces).query(mesh.vertices)
    np.testing.assert_allclose(q["distance"].numpy(), 0.0, atol=1e-7)
    normals = q["gradient"].numpy()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert np.all(np.sum(normals * mesh.vertices, axis=1) > 0)  # outward


def test_sign_is_robust_for_a_mesh_with_holes():
    mesh = sphere()
    holed = trimesh.Trimesh(mesh.vertices, np.delete(mesh.faces, np.arange(0, len(mesh.faces), 40), axis=0))
    assert not holed.is_watertight
    d = collision.signed_distance(holed.vertices, holed.faces, np.array([[0, 0, 0], [0.01, 0.02, 0.0], [0.2, 0, 0]]))
    assert d[0] < 0 and d[1] < 0 and d[2] > 0


def test_distance_gradient_wrt_points_and_vertices():
    mesh = box()
    vertices = mesh.vertices.copy()
    points = np.array([[0.05, 0.01, 0.0], [0.0, 0.0, 0.005], [0.01, 0.04, 0.02], [-0.03, -0.01, 0.012]])
    weights = RNG.normal(size=len(points))
    p = torch.tensor(points, requires_grad=True)
    v = torch.tensor(vertices, requires_grad=True)
    (torch.tensor(weights) * collision.CollisionMesh(v, mesh.faces).signed_distance(p)).sum().backward()
    loss = lambda: float(weights @ reference_sdf(trimesh.Trimesh(vertices, mesh.faces, process=False), points))  # noqa: E731
    np.testing.assert_allclose(p.grad.numpy(), central_difference(loss, points), atol=1e-5)
    np.testing.assert_allclose(v.grad.numpy(), central_difference(loss, vertices), atol=1e-5)


def reference_penalty(d, kind, threshold=0.005, k=20.0):
    if kind == "penetration":
        return np.sum(np.minimum(d, 0) ** 2)
    if kind == "clearance":
        return np.sum(np.maximum(threshold - d, 0) ** 2)
    return -np.sum(1 / (1 + np.exp(-k * d)))


PENALTIES = {"penetration": collision.penetration, "clearance": collision.clearance, "sigmoid": collision.sigmoid_contact}


@pytest.mark.parametrize("kind", sorted(PENALTIES))
def test_penalties_match_reference_with_gradients_across_switch_points(kind):
    mesh = sphere()
    directions = RNG.normal(size=(12, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    # radii on both sides of d = 0 and of d = 0.005 (the clearance threshold)
    radii = 0.05 + np.array([-0.01, -0.003, -0.0005, 0.0005, 0.002, 0.0045, 0.0055, 0.008, 0.02, -0.02, 0.001, 0.006])
    points = directions * radii[:, None]
    loss, grad = PENALTIES[kind](mesh.vertices, mesh.faces, points)
    d = reference_sdf(mesh, points)
    np.testing.assert_allclose(loss, reference_penalty(d, kind), rtol=1e-4, atol=1e-9)
    moved = points.copy()
    f = lambda: reference_penalty(reference_sdf(mesh, moved), kind)  # noqa: E731
    # Where the closest face changes within the step (a ridge of the distance field), either one-sided
    # derivative is a valid answer; elsewhere all three agree.
    base, eps = f(), 1e-7
    forward, backward = np.zeros_like(moved), np.zeros_like(moved)
    for idx in np.ndindex(moved.shape):
        old = moved[idx]
        moved[idx] = old + eps
        forward[idx] = (f() - base) / eps
        moved[idx] = old - eps
        backward[idx] = (base - f()) / eps
        moved[idx] = old
    tol = 2e-4 if kind == "sigmoid" else 2e-5
    error = np.minimum(np.abs(grad - forward), np.abs(grad - backward))
    assert error.max() < tol, (grad, forward, backward)


def test_torch_penalty_backward_and_vertex_grad():
    mesh = sphere()
    points = torch.tensor(RNG.uniform(-0.04, 0.04, (40, 3)), requires_grad=True)
    vertices = torch.tensor(mesh.vertices, requires_grad=True)
    loss, grad = collision.CollisionMesh(vertices, mesh.faces).penalty(points, collision.PENETRATION)
    (2.0 * loss).backward()
    np.testing.assert_allclose(points.grad.numpy(), 2.0 * grad.numpy(), rtol=1e-6)
    assert vertices.grad is not None and np.abs(vertices.grad.numpy()).sum() > 0
    np.testing.assert_allclose(vertices.grad.numpy().sum(axis=0), -points.grad.numpy().sum(axis=0), atol=1e-6)  # translation


def test_contact_attraction():
    mesh = box()
    points = RNG.uniform(-0.06, 0.06, (20, 3))
    w = RNG.uniform(0, 1, 20)
    closest, _, _ = trimesh.proximity.closest_point(mesh, points)
    loss, grad = collision.contact_attraction(mesh.vertices, mesh.faces, points, w)
    np.testing.assert_allclose(loss, np.sum(w * np.sum((points - closest) ** 2, axis=1)), rtol=1e-5)
    np.testing.assert_allclose(grad, 2 * w[:, None] * (points - closest), atol=1e-6)


def test_empty_and_bad_inputs():
    mesh = sphere()
    loss, grad = collision.penetration(mesh.vertices, mesh.faces, np.zeros((0, 3)))
    assert loss == 0.0 and grad.shape == (0, 3)
    with pytest.raises(ValueError, match=r"points: expected shape \[N, 3\]"):
        collision.signed_distance(mesh.vertices, mesh.faces, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="points: contains NaN"):
        collision.signed_distance(mesh.vertices, mesh.faces, np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="faces: indices must lie in"):
        collision.signed_distance(mesh.vertices, mesh.faces + 10_000, np.zeros((1, 3)))


@pytest.mark.parametrize("mode", [collision.PENETRATION, collision.CLEARANCE, collision.SIGMOID])
def test_penalty_hessian_matches_finite_differences_of_the_gradient(mode):
    """Points whose closest feature is a face of a box, on both sides of d = 0 and d = 0.005."""
    mesh = box()
    cm = collision.CollisionMesh(mesh.vertices, mesh.faces)
    offsets = np.array([-0.004, -0.0002, 0.0002, 0.003, 0.0048, 0.0052, 0.008])
    points = np.stack([np.full_like(offsets, 0.04) + offsets, RNG.uniform(-0.01, 0.01, len(offsets)),
                       RNG.uniform(-0.005, 0.005, len(offsets))], axis=1)  # along the +x face (x = 0.04)
    hess = cm.penalty_hessian(points, mode)
    # float32 gradients want a step well above their rounding; the sigmoid is smooth enough for a larger one,
    # the other two must stay on one side of their switch points (all points are 2e-4 or more away).
    eps = 1e-3 if mode == collision.SIGMOID else 1e-4
    for p in range(len(points)):
        fd = np.zeros((3, 3))
        for i in range(3):
            plus, minus = points[p:p + 1].copy(), points[p:p + 1].copy()
            plus[0, i] += eps
            minus[0, i] -= eps
            fd[:, i] = (cm.penalty(plus, mode)[1][0] - cm.penalty(minus, mode)[1][0]) / (2 * eps)
        np.testing.assert_allclose(hess[p], fd, atol=2e-2 * max(np.abs(fd).max(), 1e-3))
