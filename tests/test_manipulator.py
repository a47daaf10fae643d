"""Manipulator model: sampling, re-rooting, anchors."""

from dataclasses import replace

import numpy as np
import pytest

import pchands_warp as pw
from pchands_warp.io.urdf import load_urdf
from pchands_warp.model.sampling import farthest_point_indices


def test_uniform_sampling_is_within_limits_and_seeded():
    m = pw.load_manipulator("shadow_hand_right")
    q = m.sample(5000, seed=1)
    assert q.shape == (5000, m.dof)
    assert np.all(q >= m.lower) and np.all(q <= m.upper)
    np.testing.assert_array_equal(q, m.sample(5000, seed=1))
    assert not np.array_equal(q, m.sample(5000, seed=2))


def test_fps_spreads_configurations_more_than_uniform():
    m = pw.load_manipulator("allegro_hand_right")
    span = m.upper - m.lower

    def min_gap(q):
        u = (q - m.lower) / span
        d = np.linalg.norm(u[:, None] - u[None], axis=-1)
        return d[np.triu_indices(len(u), 1)].min()

    fps = m.sample(200, seed=0, method="fps")
    assert np.all(fps >= m.lower) and np.all(fps <= m.upper)
    assert min_gap(fps) > 1.5 * min_gap(m.sample(200, seed=0))


def test_farthest_point_indices_against_brute_force():
    pts = np.random.default_rng(0).random((300, 4))
    picks = farthest_point_indices(pts, 20, start=5)
    chosen = [5]
    for _ in range(19):
        d = np.min(np.linalg.norm(pts[:, None] - pts[chosen][None], axis=-1), axis=1)
        chosen.append(int(np.argmax(d)))
    assert list(picks) == chosen
    assert len(farthest_point_indices(pts, 0)) == 0
    with pytest.raises(ValueError, match="n must be"):
        farthest_point_indices(pts, 301)


def test_sampling_errors():
    m = pw.load_manipulator("robotiq_2f85")
    with pytest.raises(ValueError, match="method must be"):
        m.sample(3, method="sobol")


def test_reroot_drops_the_floating_base(data_dir):
    full = load_urdf(data_dir / "urdf" / "leap_hand_right.urdf")
    hand = load_urdf(data_dir / "urdf" / "leap_hand_right.urdf", root="eef_link")
    assert full.dof == hand.dof + 6 and hand.body_names[0] == "eef_link"
    q_hand = hand.sample(4, seed=0)
    q_full = np.concatenate([np.zeros((4, 6)), q_hand], axis=1)
    a_full, a_hand = pw.fk(full, q_full).anchors, pw.fk(hand, q_hand).anchors
    np.testing.assert_allclose(a_full, a_hand, atol=1e-7)


@pytest.mark.parametrize("name, fingers", [("shadow_hand_right", 5), ("allegro_hand_right", 4),
                                           ("kinova_3f_right", 3), ("robotiq_2f85", 2)])
def test_finger_counts(name, fingers):
    assert pw.load_manipulator(name).n_fingers == fingers


def test_user_defined_anchors_survive_fk_and_usd(tmp_path, data_dir):
    from pchands_warp.core.transforms import quat_rotate
    from pchands_warp.io.mjcf import load_mjcf
    from pchands_warp.io.usd import read_manipulator, write_manipulator

    m = load_urdf(data_dir / "urdf" / "leap_hand_right.urdf", root="eef_link")
    m = replace(m, collision_shapes=[])
    bodies = [n for n in m.body_names if not n.startswith("A_")]
    anchors = {f"A_{i:02d}": (bodies[i % len(bodies)], np.array([0.001 * i, 0.0, 0.002])) for i in range(22)}
    custom = m.with_anchors(anchors)
    q = m.sample(4, seed=0)
    r = pw.fk(custom, q)
    for i in range(22):
        body, offset = anchors[f"A_{i:02d}"]
        k = m.body_index(body)
        np.testing.assert_allclose(r.anchors[:, i], r.body_pos[:, k] + quat_rotate(r.body_quat[:, k], offset),
                                   atol=1e-6)
    back = read_manipulator(write_manipulator(custom, tmp_path / "leap.usda"))
    np.testing.assert_allclose(pw.fk(back, q).anchors, r.anchors, atol=1e-6)
    with pytest.raises(ValueError, match="missing"):
        m.with_anchors({"A_00": ("eef_link", np.zeros(3))})
    with pytest.raises(KeyError, match="no body 'wrist'"):
        m.with_anchors({**anchors, "A_05": ("wrist", np.zeros(3))})
    assert load_mjcf(data_dir / "finger.xml").has_anchors is False
