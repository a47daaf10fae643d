"""The composition module: weighted terms over torch parameters, Adam and L-BFGS, per-term logs, and the composed
fitting problem (anchors to targets, hulls out of an object, joints inside their limits)."""

import numpy as np
import pytest
import torch
import trimesh
from numdiff import central_difference

import pchands_warp as pw
from pchands_warp import optim
from pchands_warp.kinematics import PointSet
from pchands_warp.model.geometry import surface_samples
from pchands_warp.physics.collision import PENETRATION, CollisionMesh


def test_rotation_6d_round_trip_and_quaternions():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    from pchands_warp.core.transforms import quat_to_matrix

    r = quat_to_matrix(q)
    back = optim.rotation_from_6d(torch.tensor(optim.rotation_to_6d(r))).numpy()
    np.testing.assert_allclose(back, r, atol=1e-12)
    quat = optim.pose.quat_from_rotation(torch.tensor(r)).numpy()
    np.testing.assert_allclose(np.abs(np.sum(quat * q, axis=1)), 1.0, atol=1e-9)


def test_objective_sums_weighted_terms_and_minimize_logs_each():
    x = torch.tensor([[3.0, -2.0], [1.0, 1.0]], requires_grad=True)
    objective = optim.Objective({"bowl": (2.0, lambda p: (p["x"] ** 2).sum(dim=1)),
                                 "watched": (0.0, lambda p: p["x"][:, 0])})
    total, terms = objective.evaluate({"x": x})
    np.testing.assert_allclose(total.detach().numpy(), 2.0 * (x.detach() ** 2).sum(1).numpy())
    result = optim.minimize(objective, {"x": x}, steps=300, lr=0.1, log_every=10)
    assert result.history["bowl"][0] > 1.0 and result.history["bowl"][-1] < 1e-4
    assert len(result.history["step"]) == len(result.history["watched"]) == 31
    lbfgs = torch.tensor([[3.0, -2.0]], requires_grad=True)
    assert optim.minimize(objective, {"x": lbfgs}, method="lbfgs", steps=5, lr=1.0).total.item() < 1e-8
    with pytest.raises(ValueError, match="leaf torch tensor"):
        optim.minimize(objective, {"x": x * 2})
    with pytest.raises(ValueError, match="method"):
        optim.minimize(objective, {"x": x}, method="sgd")
    with pytest.raises(ValueError, match="cuda_graph: only Adam without a callback"):
        optim.minimize(objective, {"x": x}, cuda_graph=True, callback=lambda step, p: None)
    with pytest.raises(ValueError, match="cuda_graph: every parameter must be a CUDA tensor"):
        optim.minimize(objective, {"x": x}, cuda_graph=True)


def test_joint_limit_hinge_is_zero_inside_and_quadratic_outside():
    m = pw.load_manipulator("robotiq_2f85")
    inside = torch.tensor(np.clip(m.sample(3, seed=0), m.lower, m.upper), dtype=torch.float64)
    assert optim.joint_limits(m, inside).abs().max() == 0
    outside = torch.tensor(m.upper[None] + 0.1, dtype=torch.float64)
    np.testing.assert_allclose(optim.joint_limits(m, outside).numpy(), [0.01 * m.dof])
    bounds = [torch.tensor(b, dtype=torch.float64) for b in (m.lower, m.upper)]
    np.testing.assert_allclose(optim.limit_hinge(outside, *bounds).numpy(), [0.01 * m.dof])


@pytest.fixture(scope="module")
def fitting_problem():
    """Allegro fingertips asked into a can: the anchors pull inwards, the penetration term holds the hulls out."""
    hand = pw.load_manipulator("allegro_hand_right")
    can = trimesh.creation.cylinder(radius=0.033, height=0.12, sections=48)
    mesh = CollisionMesh(can.vertices, can.faces)
    hull = PointSet(*surface_samples(hand, spacing=0.01))
    closed = np.clip(0.6 * hand.upper + 0.4 * hand.lower, hand.lower, hand.upper)
    anchors = pw.fk(hand, closed[None]).anchors[0]
    target = torch.tensor(0.7 * (anchors - anchors.mean(0))[None], dtype=torch.float32)
    posed = optim.PosedManipulator.from_poses(hand, [[-0.1, 0, 0, 0, 0, 0, 1]], hand.clipped_zero[None])
    objective = optim.Objective({
        "anchors": (1.0, lambda p: optim.weighted_squared_distance(posed.anchors(p), target)),
        "penetration": (1e3, lambda p: optim.mesh_penalty(mesh, posed.points(p, hull), PENETRATION)),
        "limits": (10.0, lambda p: optim.joint_limits(hand, p["q"])),
    })
    return hand, mesh, hull, posed, objective


def test_composed_gradient_matches_finite_differences(fitting_problem):
    hand, mesh, hull, posed, objective = fitting_problem
    params = {k: v.detach().double().clone().requires_grad_(True) for k, v in posed.params.items()}
    params["position"].data[:] = torch.tensor([[-0.06, 0.0, 0.0]], dtype=torch.float64)  # hulls in contact
    params["q"].data[:] = torch.tensor(0.5 * (hand.lower + hand.upper))  # away from the limits' kinks
    total, terms = objective.evaluate(params)
    assert terms["penetration"].item() > 0  # the penetration term is active
    total.sum().backward()
    for name in ("position", "q"):
        value = params[name].detach().numpy().copy()

        def f(value=value, name=name):
            probe = {k: v.detach() for k, v in params.items()}
            probe[name] = torch.tensor(value)
            return float(objective.evaluate(probe)[0].sum())

        # steps well above float32 rounding, small against the penetration depths' curvature
        fd = central_difference(f, value, 1e-5 if name == "position" else 1e-4)
        np.testing.assert_allclose(params[name].grad.numpy(), fd, rtol=2e-2, atol=2e-3 * np.abs(fd).max())


def test_composed_fit_reaches_towards_the_targets_without_penetrating(fitting_problem):
    hand, mesh, hull, posed, objective = fitting_problem
    start = {k: v.detach().clone() for k, v in posed.params.items()}
    result = optim.minimize(objective, posed.params, steps=150, lr=5e-3, log_every=25)
    with torch.no_grad():
        for k, v in start.items():
            posed.params[k].copy_(v)
    assert result.history["anchors"][-1] < 0.3 * result.history["anchors"][0]
    depth = -mesh.signed_distance(posed.points(result.params, hull).reshape(-1, 3)).min().item()
    assert depth < 1e-3, f"hull points {1e3 * depth:.2f} mm inside the can"
    q = result.params["q"].numpy()[0]
    assert np.all(q >= hand.lower - 1e-3) and np.all(q <= hand.upper + 1e-3)
