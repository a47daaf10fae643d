"""Collision penalties against an exact float64 reference (closest point over every triangle, sign from the
solid-angle winding number), finite differences, and the edge cases: points on the surface, open and inverted
meshes, empty inputs."""

import warnings

import numpy as np
import pytest
import torch
import trimesh
import warp as wp
from numdiff import central_difference

from pchands_warp.physics import collision

RNG = np.random.default_rng(0)


def sphere():
    return trimesh.creation.icosphere(subdivisions=3, radius=0.05)


def box():
    return trimesh.creation.box(extents=[0.08, 0.05, 0.03])


def torus():
    """The 64 x 32-section torus (R 0.05 m, r 0.018 m) on which trimesh's closest-point search misses faces."""
    return trimesh.creation.torus(major_radius=0.05, minor_radius=0.018, major_sections=64, minor_sections=32)


# ---- float64 reference -----------------------------------------------------------------------------

def closest_on_triangles(points, tri):
    """Closest point of each point on each triangle [P, F, 3] (Ericson, Real-Time Collision Detection 5.1.5)."""
    p = points[:, None, :]
    a, b, c = tri[None, :, 0], tri[None, :, 1], tri[None, :, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v, w = vb * denom, vc * denom
        out = a + ab * v[..., None] + ac * w[..., None]
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [
        (d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)]
    values = [a, b, c, a + ab * t_ab[..., None], a + ac * t_ac[..., None], b + (c - b) * t_bc[..., None]]
    for mask, value in reversed(list(zip(regions, values))):
        out = np.where(mask[..., None], np.broadcast_to(value, out.shape), out)
    return out


def winding_number(mesh, points):
    """Generalised winding number (Van Oosterom and Strackee solid angles over 4 pi)."""
    a, b, c = (mesh.triangles[None, :, k] - points[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    det = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
    div = la * lb * lc + (a * b).sum(-1) * lc + (a * c).sum(-1) * lb + (b * c).sum(-1) * la
    return 2.0 * np.arctan2(det, div).sum(axis=1) / (4 * np.pi)


def reference_sdf(mesh, points):
    """Exact signed distance in float64, negative inside."""
    points = np.asarray(points, dtype=np.float64)
    closest = closest_on_triangles(points, mesh.triangles)
    d = np.linalg.norm(closest - points[:, None], axis=-1).min(axis=1)
    return np.where(winding_number(mesh, points) > 0.5, -d, d)


def test_reference_agrees_with_trimesh_triangle_by_triangle():
    """The reference against trimesh's per-triangle closest points and its ray-cast containment. (trimesh's own
    ``proximity.signed_distance`` picks its candidate faces by bounding boxes and misses the closest one for
    some points: 8e-7 m off 4 mm inside this sphere, 2.5e-5 m off 0.19 mm inside the torus below.)"""
    from trimesh.triangles import closest_point

    mesh = sphere()
    points = RNG.uniform(-0.07, 0.07, (60, 3))
    nearest = [np.linalg.norm(closest_point(mesh.triangles, np.repeat(p[None], len(mesh.faces), 0)) - p, axis=1).min()
               for p in points]
    expected = np.where(mesh.contains(points), -1.0, 1.0) * np.array(nearest)
    np.testing.assert_allclose(reference_sdf(mesh, points), expected, atol=1e-12)


# ---- values ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("make", [sphere, box, torus])
def test_signed_distance_matches_the_exact_reference(make):
    mesh = make()
    points = RNG.uniform(-0.08, 0.08, (300, 3))
    cm = collision.CollisionMesh(mesh.vertices, mesh.faces)
    assert cm.sign == "parity"
    d = cm.signed_distance(points)
    np.testing.assert_allclose(d, reference_sdf(mesh, points), atol=1e-6)
    assert (d < 0).any() and (d > 0).any()


def test_queries_in_morton_order_match_the_reference_and_the_given_order():
    """The CUDA path for large batches (``SORTED_QUERY_MIN_POINTS``) sorts the points by Morton code, queries them
    in that order and writes each result at its own index: forced here on the CPU, with points outside the
    Morton grid's box (clamped into its border cells) among them."""
    mesh = torus()
    points = np.concatenate([RNG.uniform(-0.08, 0.08, (500, 3)), RNG.uniform(-1.0, 1.0, (20, 3))])
    cm = collision.CollisionMesh(mesh.vertices, mesh.faces)
    p_wp = wp.array(points.astype(np.float32), dtype=wp.vec3)
    order = cm.spatial_order(p_wp).numpy()
    np.testing.assert_array_equal(np.sort(order), np.arange(len(points)))
    sorted_query, given = cm._query(p_wp, sort=True), cm._query(p_wp, sort=False)
    for name in ("distance", "gradient", "closest", "face", "barycentric"):
        np.testing.assert_array_equal(getattr(sorted_query, name).numpy(), getattr(given, name).numpy(), err_msg=name)
    np.testing.assert_allclose(sorted_query.distance.numpy(), reference_sdf(mesh, points), atol=1e-6)
    codes = np.array([morton_code(p, cm) for p in points[order]])
    assert np.all(np.diff(codes) >= 0)


def morton_code(point, cm) -> int:
    cell = np.clip(((point.astype(np.float32) - np.array(cm.order_lower, np.float32)) * np.float32(cm.order_cells))
                   .astype(int), 0, 1023)  # in float32, as the kernel
    return sum(((int(cell[axis]) >> bit) & 1) << (3 * bit + axis) for axis in range(3) for bit in range(10))


def test_torus_just_inside_and_outside_its_surface():
    """Points 0.19 mm inside and outside: distance to 1e-6 m of the exact value (float32 at this scale), and the
    gradient equals the finite differences of the exact distance, on faces and on edges alike."""
    mesh = torus()
    base, face = trimesh.sample.sample_surface(mesh, 400, seed=1)
    points = np.concatenate([base - 1.9e-4 * mesh.face_normals[face], base + 1.9e-4 * mesh.face_normals[face]])
    cm = collision.CollisionMesh(mesh.vertices, mesh.faces)
    np.testing.assert_allclose(cm.signed_distance(points), reference_sdf(mesh, points), atol=1e-6)
    some = points[::20]
    grad = cm.query(some).gradient.numpy()
    fd = np.stack([central_difference(lambda: float(reference_sdf(mesh, p[None])[0]), p, 1e-7) for p in some.copy()])
    np.testing.assert_allclose(grad, fd, atol=2e-3)


def test_points_equidistant_from_several_faces_are_inside():
    """Medial points (a box's mid-plane, a sphere's centre) tie between faces; their sign must not flip."""
    b = collision.CollisionMesh(box().vertices, box().faces)
    mid = np.array([[0, 0, 0], [0.001, 0, 0], [0, 0.0001, 0], [0.01, 0.01, 0], [0.02, 0.01, 0.0]])
    np.testing.assert_allclose(b.signed_distance(mid), -0.015, atol=1e-7)
    s = sphere()
    centre = collision.CollisionMesh(s.vertices, s.faces).signed_distance(np.array([[0.0, 0.0, 0.0], [1e-6, 0, 0]]))
    np.testing.assert_allclose(centre, reference_sdf(s, np.array([[0.0, 0.0, 0.0], [1e-6, 0, 0]])), atol=1e-6)


def test_points_exactly_on_the_surface():
    mesh = sphere()
    q = collision.CollisionMesh(mesh.vertices, mesh.faces).query(mesh.vertices)
    np.testing.assert_allclose(q.distance.numpy(), 0.0, atol=1e-7)
    normals = q.gradient.numpy()
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert np.all(np.sum(normals * mesh.vertices, axis=1) > 0)  # outward


def test_open_mesh_warns_and_takes_the_winding_sign():
    mesh = sphere()
    holed = trimesh.Trimesh(mesh.vertices, np.delete(mesh.faces, np.arange(0, len(mesh.faces), 40), axis=0))
    assert not holed.is_watertight
    with pytest.warns(UserWarning, match="not closed"):
        cm = collision.CollisionMesh(holed.vertices, holed.faces)
    assert cm.sign == "winding"
    d = cm.signed_distance(np.array([[0, 0, 0], [0.01, 0.02, 0.0], [0.2, 0, 0]]))
    assert d[0] < 0 and d[1] < 0 and d[2] > 0


def test_inverted_mesh_is_refused():
    mesh = sphere()
    with pytest.raises(ValueError, match="point inwards"):
        collision.CollisionMesh(mesh.vertices, mesh.faces[:, ::-1])


# ---- gradients -------------------------------------------------------------------------------------

def test_distance_gradient_wrt_points_and_vertices():
    mesh = box()
    vertices = mesh.vertices.copy()
    points = np.array([[0.05, 0.01, 0.0], [0.0, 0.0, 0.005], [0.01, 0.04, 0.02], [-0.03, -0.01, 0.012]])
    weights = RNG.normal(size=len(points))
    p = torch.tensor(points, requires_grad=True)
    v = torch.tensor(vertices, requires_grad=True)
    cm = collision.CollisionMesh(vertices, mesh.faces)
    (torch.tensor(weights) * cm.signed_distance(p, vertices=v)).sum().backward()

    def loss():
        return float(weights @ reference_sdf(trimesh.Trimesh(vertices, mesh.faces, process=False), points))

    np.testing.assert_allclose(p.grad.numpy(), central_difference(loss, points), atol=1e-5)
    np.testing.assert_allclose(v.grad.numpy(), central_difference(loss, vertices), atol=1e-5)


def test_moved_vertices_refit_the_mesh():
    mesh = sphere()
    cm = collision.CollisionMesh(mesh.vertices, mesh.faces)
    shifted = mesh.vertices + [0.01, 0.0, 0.0]
    cm.update(shifted)
    points = RNG.uniform(-0.07, 0.07, (50, 3))
    np.testing.assert_allclose(cm.signed_distance(points), reference_sdf(trimesh.Trimesh(shifted, mesh.faces), points),
                               atol=1e-6)


def reference_penalty(d, kind, threshold=0.005, k=20.0):
    if kind == "penetration":
        return np.sum(np.minimum(d, 0) ** 2)
    if kind == "clearance":
        return np.sum(np.maximum(threshold - d, 0) ** 2)
    return -np.sum(1 / (1 + np.exp(-k * d)))


PENALTIES = {"penetration": collision.penetration, "clearance": collision.clearance,
             "sigmoid": collision.sigmoid_contact}
MODES = {"penetration": collision.PENETRATION, "clearance": collision.CLEARANCE, "sigmoid": collision.SIGMOID}


def switch_point_samples(n=12):
    directions = RNG.normal(size=(n, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    # radii on both sides of d = 0 and of d = 0.005 (the clearance threshold)
    radii = 0.05 + np.array([-0.01, -0.003, -0.0005, 0.0005, 0.002, 0.0045, 0.0055, 0.008, 0.02, -0.02, 0.001, 0.006])
    return directions * radii[:n, None]


@pytest.mark.parametrize("kind", sorted(PENALTIES))
def test_penalties_match_reference_with_gradients_across_switch_points(kind):
    mesh = sphere()
    points = switch_point_samples()
    loss, grad = PENALTIES[kind](mesh.vertices, mesh.faces, points)
    np.testing.assert_allclose(loss, reference_penalty(reference_sdf(mesh, points), kind), rtol=1e-4, atol=1e-9)
    moved = points.copy()

    def f():
        return reference_penalty(reference_sdf(mesh, moved), kind)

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


@pytest.mark.parametrize("kind", sorted(MODES))
def test_torch_penalty_gradients_match_finite_differences_of_the_reference(kind):
    """Backward w.r.t. points and vertices of a weighted loss, against the exact reference's finite differences."""
    mesh = box()
    points = np.array([[0.035, 0.01, 0.002], [0.0, 0.02, 0.013], [0.01, -0.022, 0.0], [0.043, 0.0, 0.0]])
    vertices = mesh.vertices.copy()
    p = torch.tensor(points, requires_grad=True)
    v = torch.tensor(vertices, requires_grad=True)
    loss, _ = collision.CollisionMesh(vertices, mesh.faces).penalty(p, MODES[kind], vertices=v)
    (3.0 * loss).backward()

    def reference():
        return 3.0 * reference_penalty(reference_sdf(trimesh.Trimesh(vertices, mesh.faces, process=False), points),
                                       kind)

    np.testing.assert_allclose(p.grad.numpy(), central_difference(reference, points), atol=2e-5)
    np.testing.assert_allclose(v.grad.numpy(), central_difference(reference, vertices), atol=2e-5)


def test_warp_tape_gradient_of_the_summed_penalty():
    mesh = sphere()
    points = switch_point_samples()
    p = wp.array(points.astype(np.float32), dtype=wp.vec3, requires_grad=True)
    tape = wp.Tape()
    loss, _ = collision.CollisionMesh(mesh.vertices, mesh.faces).penalty(p, collision.CLEARANCE, tape=tape)
    tape.backward(loss=loss)
    _, expected = collision.clearance(mesh.vertices, mesh.faces, points)
    np.testing.assert_allclose(p.grad.numpy(), expected, atol=1e-6)
    with pytest.raises(ValueError, match="pass tape="):
        collision.CollisionMesh(mesh.vertices, mesh.faces).penalty(p, collision.CLEARANCE)


def test_contact_attraction():
    mesh = box()
    points = RNG.uniform(-0.06, 0.06, (20, 3))
    w = RNG.uniform(0, 1, 20)
    closest = closest_on_triangles(points, mesh.triangles)
    nearest = closest[np.arange(len(points)), np.linalg.norm(closest - points[:, None], axis=-1).argmin(axis=1)]
    loss, grad = collision.contact_attraction(mesh.vertices, mesh.faces, points, w)
    np.testing.assert_allclose(loss, np.sum(w * np.sum((points - nearest) ** 2, axis=1)), rtol=1e-5)
    np.testing.assert_allclose(grad, 2 * w[:, None] * (points - nearest), atol=1e-6)
    t = torch.tensor(points, requires_grad=True)
    loss_t, _ = collision.contact_attraction(mesh.vertices, mesh.faces, t, torch.tensor(w))
    loss_t.backward()
    np.testing.assert_allclose(t.grad.numpy(), grad, atol=1e-6)


def test_empty_and_bad_inputs():
    mesh = sphere()
    loss, grad = collision.penetration(mesh.vertices, mesh.faces, np.zeros((0, 3)))
    assert loss == 0.0 and grad.shape == (0, 3)
    with pytest.raises(ValueError, match=r"points: expected shape \[P, 3\]"):
        collision.signed_distance(mesh.vertices, mesh.faces, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="points: contains NaN"):
        collision.signed_distance(mesh.vertices, mesh.faces, np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="faces: indices must lie in"):
        collision.signed_distance(mesh.vertices, mesh.faces + 10_000, np.zeros((1, 3)))
    with pytest.raises(ValueError, match="faces: expected integer indices"):
        collision.signed_distance(mesh.vertices, mesh.faces + 0.5, np.zeros((1, 3)))
    with pytest.raises(ValueError, match="faces: a collision mesh needs at least one triangle"):
        collision.CollisionMesh(mesh.vertices, np.zeros((0, 3), int))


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


def test_no_warning_for_closed_meshes():
    mesh = box()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        collision.CollisionMesh(mesh.vertices, mesh.faces)
