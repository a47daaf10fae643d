"""Self-collision penalty against a trimesh reference in world space, and its joint gradient."""

import dataclasses

import numpy as np
import pytest
import trimesh

import pchands_warp as pw
from pchands_warp.core.transforms import quat_rotate
from pchands_warp.kernels import collision as kernels
from pchands_warp.physics.self_collision import SelfCollision, shape_mesh


@pytest.fixture(scope="module")
def allegro():
    m = pw.load_manipulator("allegro_hand_right")
    return m, SelfCollision(m)


def reference_loss(sc, q, pairs):
    """sum over ``pairs`` of shapes of [-d]_+^2 of A's hull vertices against B's hull, both posed by FK."""
    m = sc.manipulator
    r = pw.fk(m, q[None])
    pos, quat = r.body_pos[0].astype(float), r.body_quat[0].astype(float)
    posed = []
    for s in m.collision_shapes:
        v, f = shape_mesh(s)
        i = m.body_index(s.body)
        posed.append(trimesh.Trimesh(pos[i] + quat_rotate(quat[i], v), f, process=False))
    total = 0.0
    for a, b in pairs:
        d = -trimesh.proximity.signed_distance(posed[b], posed[a].vertices)
        total += np.sum(np.minimum(d, 0.0) ** 2)
    return total


def colliding_configuration(m, sc):
    q = m.sample(64, seed=1)
    loss, _ = sc.penetration(q)
    return q[int(np.argmax(loss))]


def test_pairs_exclude_neighbours_and_rest_contacts(allegro):
    m, sc = allegro
    assert sc.pairs and all(a != b for a, b in sc.pairs)
    loss, grad = sc.penetration((0.5 * (m.lower + m.upper))[None])
    assert loss[0] == 0.0 and not grad.any()


def test_loss_matches_reference(allegro):
    m, sc = allegro
    q = colliding_configuration(m, sc)
    loss, _ = sc.penetration(q[None])
    assert loss[0] > 0
    pairs = sc.pairs[::7]  # a seventh of the pairs, the colliding one among them, keeps trimesh's part short
    colliding = [p for p, v in zip(sc.pairs, sc.per_pair(q[None])[0]) if v > 0]
    pairs = list(dict.fromkeys(colliding + pairs))
    np.testing.assert_allclose(loss[0], reference_loss(sc, q, pairs), rtol=2e-3)


def test_gradient_matches_finite_differences(allegro):
    m, sc = allegro
    q = colliding_configuration(m, sc)
    _, grad = sc.penetration(q[None])
    eps = 1e-3
    fd = np.zeros(m.dof)
    for d in range(m.dof):
        step = eps * np.eye(m.dof)[d]
        fd[d] = (sc.penetration((q + step)[None])[0][0] - sc.penetration((q - step)[None])[0][0]) / (2 * eps)
    assert np.abs(fd).max() > 0
    np.testing.assert_allclose(grad[0], fd, atol=1e-3 * np.abs(fd).max())


def test_batch_and_bad_input(allegro):
    m, sc = allegro
    q = m.sample(8, seed=3)
    loss, grad = sc.penetration(q)
    assert loss.shape == (8,) and grad.shape == (8, m.dof)
    np.testing.assert_allclose(sc.penetration(q[2:3])[0][0], loss[2], rtol=1e-5)
    assert sc.penetration(np.zeros((0, m.dof)))[0].shape == (0,)
    with pytest.raises(ValueError, match=r"q: expected shape \[B, 16\]"):
        sc.penetration(np.zeros((1, 3)))


def test_open_hulls_take_the_winding_number_sign_and_agree(allegro):
    m, sc = allegro
    def pinholed(shape):  # the mesh without its smallest face
        v, f = np.asarray(shape.vertices), np.asarray(shape.faces)
        area = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
        return dataclasses.replace(shape, faces=np.delete(f, int(np.argmin(area)), axis=0))

    open_hand = dataclasses.replace(m, collision_shapes=[pinholed(s) if s.kind == "mesh" else s
                                                         for s in m.collision_shapes])
    sc_open = SelfCollision(open_hand)
    assert (sc.sign_method, sc_open.sign_method) == (kernels.SIGN_PARITY, kernels.SIGN_WINDING)
    q = colliding_configuration(m, sc)
    np.testing.assert_allclose(sc_open.penetration(q[None])[0], sc.penetration(q[None])[0], rtol=1e-2)
