"""Batched FK kernel against independent references, its gradients, Jacobian and edge cases."""

import numpy as np
import pytest
import warp as wp
from reference_fk import UrdfReference, quat_to_matrix

import pchands_warp as pw
from pchands_warp.io.mjcf import load_mjcf
from pchands_warp.io.urdf import load_urdf

BUNDLED = pw.bundled_manipulators()


def reference_bodies(ref, m, q):
    """[B, n_bodies, 4, 4] from the independent URDF walker."""
    out = np.empty((len(q), m.n_bodies, 4, 4))
    for b, row in enumerate(q):
        values = dict(zip(m.joint_names, row))
        for i, name in enumerate(m.body_names):
            out[b, i] = ref.link_matrix(name, values)
    return out


def test_seventeen_manipulators_are_bundled():
    assert len(BUNDLED) == 17 and {"allegro_hand_right", "shadow_hand_right", "human_hand_right"} <= set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_fk_matches_independent_urdf_reference(name, data_dir):
    m = pw.load_manipulator(name)
    ref = UrdfReference(data_dir / "urdf" / f"{name}.urdf", root="eef_link")
    q = m.sample(8, seed=3)
    result = pw.fk(m, q)
    expected = reference_bodies(ref, m, q)
    np.testing.assert_allclose(result.body_pos, expected[..., :3, 3], atol=1e-6)
    rot = np.array([[quat_to_matrix(x) for x in row] for row in result.body_quat])
    np.testing.assert_allclose(rot, expected[..., :3, :3], atol=2e-6)
    anchors = expected[:, [m.body_index(f"A_{i:02d}") for i in range(22)]][..., :3, 3]
    np.testing.assert_allclose(result.anchors, anchors, atol=1e-6)


def test_urdf_with_floating_base_matches_reference(data_dir):
    path = data_dir / "urdf" / "robotiq_2f85.urdf"
    m = load_urdf(path)
    assert m.dof == 7 and m.joint_names[:3] == ("x_joint", "y_joint", "z_joint")
    q = m.sample(4, seed=0)
    q[:, :3] *= 0.1  # keep the base within 0.3 m so float32 stays at 1e-6 m
    expected = reference_bodies(UrdfReference(path), m, q)
    np.testing.assert_allclose(pw.fk(m, q).body_pos, expected[..., :3, 3], atol=1e-6)


def test_mimic_joints_follow_their_leader(data_dir):
    m = load_urdf(data_dir / "urdf" / "robotiq_2f85.urdf", root="eef_link")
    assert m.joint_names == ("r_00outer_knuckle_joint",)
    follower = m.frame_joint_name.index("r_02left_inner_finger_joint")
    assert m.joint_dof[follower] == 0 and m.joint_scale[follower] == -1.0


def mujoco_bodies(path, qpos):
    import mujoco

    spec = mujoco.MjSpec.from_file(str(path))
    spec.compiler.boundmass, spec.compiler.boundinertia = 1e-9, 1e-12
    model = spec.compile()
    data = mujoco.MjData(model)
    pos, quat = [], []
    for row in qpos:
        data.qpos[:] = row
        mujoco.mj_kinematics(model, data)
        pos.append(data.xpos.copy())
        quat.append(data.xquat[:, [1, 2, 3, 0]].copy())
    site = data.site_xpos.copy()
    return np.array(pos), np.array(quat), site


def test_mjcf_fk_matches_mujoco(data_dir):
    path = data_dir / "finger.xml"
    m = load_mjcf(path)
    assert m.body_names == ("world", "palm", "proximal", "middle", "distal", "thumb")
    assert m.joint_names == ("wrist_slide", "mcp_abduct", "mcp_flex", "pip", "dip", "thumb_flex")
    np.testing.assert_allclose(m.upper[3], np.deg2rad(110))
    q = m.sample(16, seed=1)
    pos, quat, _ = mujoco_bodies(path, q)
    result = pw.fk(m, q)
    np.testing.assert_allclose(result.body_pos, pos, atol=1e-6)
    same_sign = np.sign(np.sum(result.body_quat * quat, axis=-1, keepdims=True))
    np.testing.assert_allclose(result.body_quat * same_sign, quat, atol=2e-6)


def test_mjcf_site_anchors_match_mujoco(tmp_path):
    bodies = "".join(
        f'<body name="b{i}" pos="0.01 0 0.02" euler="0 {10 + i} 0"><joint name="j{i}" axis="0 1 0" range="-1 1"/>'
        for i in range(4))
    sites = "".join(f'<site name="A_{k:02d}" pos="0.001 {k * 1e-3} 0.01"/>' for k in range(22))
    xml = f'<mujoco><worldbody>{bodies}{sites}{"</body>" * 4}</worldbody></mujoco>'
    path = tmp_path / "chain.xml"
    path.write_text(xml)
    m = load_mjcf(path)
    assert m.has_anchors and m.n_fingers == 5
    q = m.sample(1, seed=0)
    _, _, site = mujoco_bodies(path, q)
    np.testing.assert_allclose(pw.fk(m, q).anchors[0], site, atol=1e-6)


def test_keypoints_are_fingertips_and_wrist_frame():
    m = pw.load_manipulator("shadow_hand_right")
    r = pw.fk(m, m.sample(3, seed=2))
    np.testing.assert_allclose(r.keypoints[:, :5], r.anchors[:, [3, 7, 11, 15, 19]])
    wrist = r.body_pos[:, m.body_index(m.eef_body)]
    np.testing.assert_allclose(r.keypoints[:, 5], wrist, atol=1e-7)
    np.testing.assert_allclose(np.linalg.norm(r.keypoints[:, 6:] - wrist[:, None], axis=-1), 0.05, atol=1e-6)


def test_gripper_repeats_fingertip_anchors():
    m = pw.load_manipulator("robotiq_2f85")
    r = pw.fk(m, m.sample(2, seed=0))
    np.testing.assert_allclose(r.anchors[:, 7], r.anchors[:, 11], atol=1e-7)
    assert m.n_fingers == 2


def fd_anchor_jacobian(ref, m, q, eps=1e-6):
    """Central differences of the float64 reference anchors."""
    anchors = [m.body_index(f"A_{i:02d}") for i in range(22)]
    jac = np.zeros((22, 3, m.dof))
    for d in range(m.dof):
        plus, minus = q.copy(), q.copy()
        plus[d] += eps
        minus[d] -= eps
        hi = reference_bodies(ref, m, plus[None])[0, anchors, :3, 3]
        lo = reference_bodies(ref, m, minus[None])[0, anchors, :3, 3]
        jac[..., d] = (hi - lo) / (2 * eps)
    return jac


@pytest.mark.parametrize("name", ["shadow_hand_right", "robotiq_2f85", "kinova_3f_right"])
def test_jacobian_matches_finite_differences(name, data_dir):
    m = pw.load_manipulator(name)
    ref = UrdfReference(data_dir / "urdf" / f"{name}.urdf", root="eef_link")
    q = m.sample(2, seed=5)
    jac = pw.jacobian(m, q)
    assert jac.shape == (2, 22, 3, m.dof)
    for b in range(2):
        np.testing.assert_allclose(jac[b], fd_anchor_jacobian(ref, m, q[b]), atol=2e-6)


def test_warp_tape_gradient_matches_jacobian():
    m = pw.load_manipulator("shadow_hand_right")
    q_np = m.sample(4, seed=7).astype(np.float32)
    weights = np.random.default_rng(0).normal(size=(4, 22, 3)).astype(np.float32)
    q = wp.array(q_np, dtype=wp.float32, requires_grad=True)
    tape = wp.Tape()
    result = pw.fk(m, q, tape=tape)
    tape.backward(grads={result.anchors: wp.array(weights, dtype=wp.vec3)})
    expected = np.einsum("bpc,bpcd->bd", weights, pw.jacobian(m, q_np))
    np.testing.assert_allclose(q.grad.numpy(), expected, atol=1e-5)


def test_torch_autograd_matches_jacobian_and_keeps_kind():
    torch = pytest.importorskip("torch")
    m = pw.load_manipulator("allegro_hand_right")
    q_np = m.sample(3, seed=8)
    q = torch.tensor(q_np, dtype=torch.float32, requires_grad=True)
    result = pw.fk(m, q)
    assert isinstance(result.anchors, torch.Tensor) and result.anchors.shape == (3, 22, 3)
    loss = (result.anchors[:, :, 2] ** 2).sum() + result.body_pos.sum()
    loss.backward()
    jac_anchor = pw.jacobian(m, q_np)
    jac_body = pw.jacobian(m, q_np, points="bodies")
    anchors = pw.fk(m, q_np).anchors
    expected = np.einsum("bp,bpd->bd", 2 * anchors[:, :, 2], jac_anchor[:, :, 2]) + jac_body.sum(axis=(1, 2))
    np.testing.assert_allclose(q.grad.numpy(), expected, rtol=1e-4, atol=1e-5)


def test_torch_without_grad_returns_tensors():
    torch = pytest.importorskip("torch")
    m = pw.load_manipulator("robotiq_2f85")
    q = torch.zeros((5, 1))
    result = pw.fk(m, q)
    np.testing.assert_allclose(result.body_pos.numpy(), pw.fk(m, np.zeros((5, 1))).body_pos)


def test_fk_many_mixes_manipulators_in_one_launch():
    names = ["shadow_hand_right", "robotiq_2f85", "allegro_hand_right"]
    ms = [pw.load_manipulator(n) for n in names]
    qs = [m.sample(5 + i, seed=i) for i, m in enumerate(ms)]
    many = pw.fk_many(list(zip(ms, qs)))
    for m, q, r in zip(ms, qs, many):
        single = pw.fk(m, q)
        np.testing.assert_array_equal(r.body_pos, single.body_pos)
        np.testing.assert_array_equal(r.anchors, single.anchors)
        assert r.body_pos.shape == (len(q), m.n_bodies, 3)


def test_empty_batch():
    m = pw.load_manipulator("shadow_hand_right")
    r = pw.fk(m, np.zeros((0, m.dof)))
    assert r.body_pos.shape == (0, m.n_bodies, 3) and r.anchors.shape == (0, 22, 3)
    assert pw.jacobian(m, np.zeros((0, m.dof))).shape == (0, 22, 3, m.dof)


def test_bad_q_raises_clear_errors():
    m = pw.load_manipulator("shadow_hand_right")
    with pytest.raises(ValueError, match=r"q: expected shape \[B, 18\]"):
        pw.fk(m, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="q: contains NaN"):
        pw.fk(m, np.full((1, 18), np.nan))
    with pytest.raises(ValueError, match="points must be"):
        pw.jacobian(m, np.zeros((1, 18)), points="elbows")


def test_manipulator_without_anchors(data_dir):
    m = load_mjcf(data_dir / "finger.xml")
    assert not m.has_anchors and m.n_fingers == 0
    r = pw.fk(m, np.zeros((2, m.dof)))
    assert r.anchors is None and r.keypoints is None
    with pytest.raises(ValueError, match="has no anchors"):
        pw.jacobian(m, np.zeros((1, m.dof)))


@pytest.mark.parametrize("name", BUNDLED)
def test_two_pass_kernels_match_the_tree_walk(name):
    """The CUDA fast path (moving frames, then everything fixed to them) equals the tree walk, on the CPU."""
    from pchands_warp.core.autodiff import Recorder
    from pchands_warp.kinematics.fk import two_pass_frames, walk_frames
    from pchands_warp.kinematics.model import kinematics_model

    m = pw.load_manipulator(name)
    model = kinematics_model(m, "cpu")
    q = wp.array(m.sample(32, seed=9).astype(np.float32), dtype=wp.float32, device="cpu")
    for a, b in zip(walk_frames(Recorder(None, "cpu"), model, q), two_pass_frames(model, q)):
        np.testing.assert_allclose(b.numpy(), a.numpy(), atol=1e-6)


def test_cpu_batches_split_over_cores_give_the_same_result(monkeypatch):
    import pchands_warp.core.device as dev

    monkeypatch.setattr(dev.os, "sched_getaffinity", lambda pid: {0, 1, 2})
    ms = [pw.load_manipulator(n) for n in ("shadow_hand_right", "robotiq_2f85")]
    batches = [(m, m.sample(n, seed=4)) for m, n in zip(ms, (17, 12))]
    whole = pw.fk_many(batches)
    monkeypatch.setattr(dev, "CPU_CHUNK_MIN", 5)  # 29 configurations -> 3 chunks, one crossing the segment edge
    assert len(dev.launch_ranges("cpu", 29)) == 3
    for a, b in zip(whole, pw.fk_many(batches)):
        np.testing.assert_array_equal(a.body_pos, b.body_pos)
        np.testing.assert_array_equal(a.anchors, b.anchors)
