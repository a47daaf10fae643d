"""The kernel families as composable, device-resident ops: torch and Warp inputs without host copies, the same
kind out, gradients through torch autograd and explicit Warp tapes, models that cannot go stale."""

from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh
import warp as wp

import pchands_warp as pw
from pchands_warp import optim, render
from pchands_warp.kinematics import PointSet
from pchands_warp.model.geometry import surface_samples
from pchands_warp.physics import collision, elastic
from pchands_warp.profiling.physics import tet_grid


@pytest.fixture(scope="module")
def hand():
    return pw.load_manipulator("robotiq_2f85")


def _no_host_copies(monkeypatch):
    def refuse(self, *args, **kwargs):
        raise AssertionError("a host copy (.numpy()) on a torch or Warp path")

    monkeypatch.setattr(torch.Tensor, "numpy", refuse)
    monkeypatch.setattr(wp.array, "numpy", refuse)


def test_torch_paths_make_no_host_copies(monkeypatch, hand):
    """FK anchors, volume weights, Neo-Hookean, signed distance and penetration, and a composed objective, on
    torch inputs with gradients, while .numpy() of torch tensors and Warp arrays raises."""
    rng = np.random.default_rng(0)
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    mesh = collision.CollisionMesh(sphere.vertices, sphere.faces)
    rest, tets = tet_grid(50)
    model = elastic.TetModel(rest, tets)
    points = PointSet(*surface_samples(hand, spacing=0.01))
    q = torch.tensor(hand.sample(3, seed=0), dtype=torch.float32, requires_grad=True)
    sigma = torch.tensor(rng.uniform(0, 2, (4, 8)), dtype=torch.float32, requires_grad=True)
    delta = torch.full((4, 8), 0.1)
    x = torch.tensor(rest + rng.normal(scale=1e-3, size=rest.shape), dtype=torch.float32, requires_grad=True)
    p = torch.tensor(rng.uniform(-0.06, 0.06, (20, 3)), dtype=torch.float32, requires_grad=True)
    posed = optim.PosedManipulator.from_poses(hand, [[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0]], hand.clipped_zero[None])
    _no_host_copies(monkeypatch)

    anchors = pw.fk(hand, q).anchors
    w, t = render.volume_weights(sigma, delta)
    energy, _ = model.energy(x, "neo_hookean", 1e3, 1e4)
    d = mesh.signed_distance(p)
    loss, _ = mesh.penalty(p, collision.PENETRATION)
    (anchors.square().sum() + w.sum() + t.sum() + energy.sum() + d.sum() + loss).backward()
    for tensor in (q, sigma, x, p):
        assert tensor.grad is not None and torch.isfinite(tensor.grad).all() and tensor.grad.abs().sum() > 0
    objective = optim.Objective({
        "anchors": (1.0, lambda prm: posed.anchors(prm).square().sum(dim=(1, 2))),
        "penetration": (10.0, lambda prm: optim.mesh_penalty(mesh, posed.points(prm, points), collision.PENETRATION)),
        "limits": (1.0, lambda prm: optim.joint_limits(hand, prm["q"])),
    })
    total, terms = objective.evaluate(posed.params)
    total.sum().backward()
    assert set(terms) == {"anchors", "penetration", "limits"} and posed.params["q"].grad is not None


def test_warp_inputs_come_back_as_warp_and_record_on_the_tape(hand):
    rng = np.random.default_rng(1)
    q = wp.array(hand.sample(4, seed=1).astype(np.float32), dtype=wp.float32, requires_grad=True)
    tape = wp.Tape()
    result = pw.fk(hand, q, tape=tape)
    assert isinstance(result.anchors, wp.array) and isinstance(result.body_pos, wp.array)
    tape.backward(grads={result.anchors: wp.ones(result.anchors.shape, dtype=wp.vec3)})
    expected = pw.jacobian(hand, q.numpy()).sum(axis=(1, 2))
    np.testing.assert_allclose(q.grad.numpy(), expected, atol=1e-5)

    rest, tets = tet_grid(50)
    x = wp.array((rest + rng.normal(scale=1e-3, size=rest.shape)).astype(np.float32), dtype=wp.vec3,
                 requires_grad=True)
    tape = wp.Tape()
    energy, grad = elastic.neo_hookean(rest, tets, x, 1e3, 1e4, tape=tape)
    assert isinstance(energy, wp.array) and isinstance(grad, wp.array)
    tape.backward(grads={energy: wp.ones(energy.shape[0], dtype=wp.float32)})
    np.testing.assert_allclose(x.grad.numpy(), grad.numpy(), rtol=1e-5, atol=1e-6 * np.abs(grad.numpy()).max())

    sigma = wp.array(rng.uniform(0, 2, (3, 5)).astype(np.float32), dtype=wp.float32)
    w, t = render.volume_weights(sigma, wp.full((3, 5), 0.1, dtype=wp.float32))
    assert isinstance(w, wp.array) and w.shape == (3, 5)


def test_warp_arrays_with_gradients_need_the_tape(hand):
    q = wp.array(hand.sample(2, seed=2).astype(np.float32), dtype=wp.float32, requires_grad=True)
    with pytest.raises(ValueError, match="pass tape="):
        pw.fk(hand, q)


def test_a_changed_manipulator_is_a_new_object_and_its_fk_follows():
    hand = pw.load_manipulator("allegro_hand_right")  # no mimic joints or offsets: -axis with q is axis with -q
    with pytest.raises(AttributeError):
        hand.joint_axis = hand.joint_axis * -1
    with pytest.raises(ValueError, match="read-only"):
        hand.joint_axis[1] = [0.0, 0.0, 1.0]
    q = hand.sample(4, seed=3)
    before = pw.fk(hand, q).anchors
    flipped = replace(hand, joint_axis=-np.asarray(hand.joint_axis))
    after = pw.fk(flipped, q).anchors
    assert not np.allclose(before, after)
    np.testing.assert_allclose(pw.fk(hand, q).anchors, before)  # the original's cached model is untouched
    np.testing.assert_allclose(after, pw.fk(hand, -q).anchors, atol=1e-6)


def test_collision_meshes_refit_in_place_and_keep_their_bvh():
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    mesh = collision.CollisionMesh(sphere.vertices, sphere.faces)
    mesh_id = mesh.mesh.id
    v = torch.tensor(sphere.vertices * 1.2, dtype=torch.float32, requires_grad=True)
    d = mesh.signed_distance(torch.zeros((1, 3)), vertices=v)
    assert mesh.mesh.id == mesh_id
    np.testing.assert_allclose(float(d[0].detach()), -0.06 * np.cos(np.pi / 5) ** 0.5, rtol=0.1)
    d.sum().backward()
    assert v.grad is not None and v.grad.abs().sum() > 0
