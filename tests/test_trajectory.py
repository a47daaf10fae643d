"""Trajectory files: validation with named fields, clamping, interpolation, and the base-joint coordinates."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pchands_warp import load_manipulator
from pchands_warp.sim.trajectory import TrajectoryError, base_coordinates, euler_xyz, load_trajectory, validate

M = load_manipulator("robotiq_2f85")
POSE = np.array([0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0])


def _arrays(n=3):
    return np.linspace(0.0, 1.0, n), np.zeros((n, M.dof)), np.tile(POSE, (n, 1))


@pytest.mark.parametrize("field, value, message", [
    ("time", np.zeros((3, 1)), "'time' must have shape"),
    ("joint_targets", np.zeros((3, 2)), r"'joint_targets' must have shape \[T, dof\] = \[3, 1\]"),
    ("base_poses", np.zeros((3, 6)), r"'base_poses' must have shape \[T, 7\]"),
    ("joint_targets", np.array([[0.0], [np.nan], [0.0]]), "'joint_targets' holds NaN"),
    ("time", np.array([0.0, 0.5, 0.5]), "increase strictly"),
    ("base_poses", np.tile([0, 0, 0.3, 0, 0, 0, 2.0], (3, 1)), "unit norm"),
])
def test_bad_trajectories_name_the_field(field, value, message):
    arrays = dict(zip(("time", "joint_targets", "base_poses"), _arrays()))
    arrays[field] = value
    with pytest.raises(TrajectoryError, match=message):
        validate(M, arrays["time"], arrays["joint_targets"], arrays["base_poses"])


def test_targets_outside_the_limits_are_clamped_with_a_warning():
    t, q, b = _arrays()
    q[1, 0] = 5.0
    with pytest.warns(UserWarning, match="clamped.*r_00outer_knuckle_joint"):
        traj = validate(M, t, q, b)
    assert traj.joint_targets[1, 0] == pytest.approx(M.upper[0])


def test_file_round_trip_and_missing_fields(tmp_path):
    t, q, b = _arrays()
    q[:, 0] = [0.0, 0.4, 0.8]
    path = validate(M, t, q, b).save(tmp_path / "traj.npz")
    traj = load_trajectory(path, M)
    q_mid, pose_mid = traj.at(0.25)
    assert q_mid[0] == pytest.approx(0.2) and np.allclose(pose_mid, POSE)
    assert traj.at(-1.0)[0][0] == 0.0 and traj.at(9.0)[0][0] == pytest.approx(0.8)
    np.savez(tmp_path / "bad.npz", time=t, joint_targets=q)
    with pytest.raises(TrajectoryError, match="bad.npz: missing field.*base_poses"):
        load_trajectory(tmp_path / "bad.npz", M)
    (tmp_path / "junk.npz").write_text("junk")
    with pytest.raises(TrajectoryError, match="junk.npz: not a readable .npz"):
        load_trajectory(tmp_path / "junk.npz", M)


def test_quaternion_interpolation_takes_the_short_arc():
    q1 = Rotation.from_euler("z", 170, degrees=True).as_quat()
    q2 = -Rotation.from_euler("z", -170, degrees=True).as_quat()  # same hemisphere trick: flipped sign
    traj = validate(M, [0.0, 1.0], np.zeros((2, 1)), np.stack([np.r_[0, 0, 0, q1], np.r_[0, 0, 0, q2]]))
    angle = Rotation.from_quat(traj.at(0.5)[1][3:]).as_euler("xyz", degrees=True)[2]
    assert abs(abs(angle) - 180.0) < 1e-6


def test_euler_matches_scipy_intrinsic_xyz():
    r = Rotation.random(50, random_state=1)
    angles = euler_xyz(r.as_quat())
    np.testing.assert_allclose(Rotation.from_euler("XYZ", angles).as_matrix(), r.as_matrix(), atol=1e-9)


def test_base_coordinates_reproduce_world_poses_through_newton_fk():
    import newton

    from pchands_warp.sim.scene import Scene
    from pchands_warp.sim.stage import open_scene

    base0 = np.r_[0.1, -0.2, 0.4, Rotation.from_euler("xyz", [0.3, -1.2, 2.0]).as_quat()]
    scene = open_scene(Scene("franka_gripper", base_pos=tuple(base0[:3]), base_quat=tuple(base0[3:])))
    builder = newton.ModelBuilder()
    builder.add_usd(scene.stage, collapse_fixed_joints=True)
    model = builder.finalize("cpu")
    rng = np.random.default_rng(0)
    for _ in range(5):
        target = np.r_[rng.uniform(-0.3, 0.3, 3), Rotation.random(random_state=rng).as_quat()]
        q = model.joint_q.numpy()
        q[:6] = base_coordinates(target, scene.base0)
        model.joint_q.assign(q)
        state = model.state()
        newton.eval_fk(model, model.joint_q, model.joint_qd, state)
        root = state.body_q.numpy()[0]
        np.testing.assert_allclose(root[:3], target[:3], atol=1e-5)
        assert abs(np.dot(root[3:], target[3:])) == pytest.approx(1.0, abs=1e-5)
