"""Retargeting (Zero-shot dexterity report, RoboEdit supp. §A.2): motion files, ICP maps, self-retargeting, contact
labels, the refinement terms against numpy references with finite-difference gradients, the refinement, the replay's
grip and the CLI."""

import json

import numpy as np
import pytest
import torch
import trimesh
from numdiff import central_difference

import pchands_warp as pw
from pchands_warp.core.transforms import quat_from_axis_angle, quat_to_matrix
from pchands_warp.kinematics.fk import points_and_jacobian
from pchands_warp.physics.collision import CollisionMesh
from pchands_warp.retarget import contacts as rc
from pchands_warp.retarget.motion import (
    MANO_FINGERTIPS,
    PALM_BODIES,
    HandMotion,
    MotionError,
    default_motion_path,
    kabsch,
    load_motion,
)
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.retarget.pointspace import FingerMaps, finger_maps, icp
from pchands_warp.retarget.refine import (
    BASE_LENGTH,
    RefineWeights,
    TrajectoryParameters,
    contact_attraction,
    geometry,
    refine,
    smoothness,
    tracking,
)
from pchands_warp.retarget.replay import grip_joints
from pchands_warp.retarget.solve import finger_points, retarget

RNG = np.random.default_rng(0)
IDENTITY = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])


def random_rotation(rng, angle):
    axis = rng.normal(size=3)
    return quat_to_matrix(quat_from_axis_angle(axis / np.linalg.norm(axis), np.array(angle)))


def own_motion(m, frames=30, seed=0):
    """A random smooth joint trajectory of ``m`` on a moving base, and the anchor motion its FK makes."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, frames)[:, None]
    centre, amplitude, phase = rng.uniform(0.2, 0.8, m.dof), rng.uniform(0.05, 0.2, m.dof), rng.uniform(0, 6, m.dof)
    q = m.lower + (m.upper - m.lower) * np.clip(centre + amplitude * np.sin(2 * np.pi * t + phase), 0.02, 0.98)
    base = np.zeros((frames, 7))
    base[:, :3] = [0.1, 0.0, 0.2] + 0.05 * t
    base[:, 5], base[:, 6] = np.sin(0.15 * t[:, 0]), np.cos(0.15 * t[:, 0])
    local = pw.fk(m, q).anchors.astype(np.float64)
    anchors = np.einsum("tij,tpj->tpi", quat_to_matrix(base[:, 3:]), local) + base[:, None, :3]
    return q, HandMotion(30.0, anchors[:, [3, 7, 11, 15, 19]], base, anchors=anchors, hand=m.name)


def box_object(frames, half=(0.03, 0.03, 0.05)):
    """A box as both collision part and visual surface, standing still at the origin."""
    box = trimesh.creation.box(extents=2 * np.asarray(half))
    poses = np.tile(IDENTITY, (frames, 1))
    return ObjectGeometry("box", [CollisionMesh(box.vertices, box.faces)], CollisionMesh(box.vertices, box.faces),
                          poses, "cpu", -np.asarray(half), np.asarray(half))


def box_sdf(points, half):
    """Signed distance to an axis-aligned box centred at the origin (negative inside), numpy."""
    d = np.abs(points) - np.asarray(half)
    return np.linalg.norm(np.maximum(d, 0.0), axis=-1) + np.minimum(d.max(axis=-1), 0.0)


# --- motion files ---------------------------------------------------------------------------------------------


def write_npz(path, **fields):
    np.savez(path, **fields)
    return path


def test_bundled_demonstration_loads_with_its_object():
    motion = load_motion(default_motion_path())
    assert motion.anchors.shape == (len(motion), 22, 3) and motion.object == "tomato_soup_can"
    assert motion.nine_points.shape == (len(motion), 9, 3)
    np.testing.assert_allclose(motion.nine_points[:, 5], motion.wrist_pose[:, :3])
    assert motion.object_pose[-1, 2] - motion.object_pose[0, 2] == pytest.approx(0.10, abs=1e-6)


def test_motion_round_trip_and_bad_files(tmp_path):
    q, motion = own_motion(pw.load_manipulator("robotiq_2f85"), frames=5)
    motion.object, motion.object_pose = "mug", np.tile(IDENTITY, (5, 1))
    path = motion.save(tmp_path / "m.npz")
    back = load_motion(path)
    np.testing.assert_allclose(back.anchors, motion.anchors)
    np.testing.assert_allclose(back.wrist_pose, motion.wrist_pose)
    assert back.object == "mug" and back.fps == 30.0 and back.hand == "robotiq_2f85"
    assert np.load(path)["hand"].dtype.kind == "U" and load_motion(default_motion_path()).hand == "human_hand_right"
    (tmp_path / "mine.urdf").touch()  # a manipulator file beside the motion: read from the motion's folder
    motion.hand = "mine.urdf"
    assert load_motion(motion.save(tmp_path / "mine.npz")).hand == str(tmp_path / "mine.urdf")
    good = {"anchors": motion.anchors, "fps": 30.0, "wrist_pose": motion.wrist_pose}
    bad = {
        "neither": ({"fps": 30.0}, "exactly one of 'keypoints'"),
        "both": ({**good, "keypoints": np.zeros((5, 21, 3))}, "exactly one of"),
        "fps": ({**good, "fps": -1.0}, "'fps' must be one positive number"),
        "nofps": ({k: v for k, v in good.items() if k != "fps"}, "missing field 'fps'"),
        "shape": ({**good, "anchors": np.zeros((5, 21, 3))}, r"'anchors' must have shape \[T, 22, 3\]"),
        "nan": ({**good, "anchors": np.where(motion.anchors > 1e9, 0, np.nan)}, "'anchors' holds NaN"),
        "wrist": ({k: v for k, v in good.items() if k != "wrist_pose"}, "'anchors' need 'wrist_pose'"),
        "quat": ({**good, "wrist_pose": motion.wrist_pose * [1, 1, 1, 2, 2, 2, 2]}, "unit norm"),
        "object": ({**good, "object": "mug"}, "'object' and 'object_pose' come together"),
        "frames": ({**good, "wrist_pose": motion.wrist_pose[:3]}, r"'wrist_pose' must have shape \[5, 7\]"),
        "hand": ({**good, "hand": np.array([1, 2])}, "'hand' must be one string"),
    }
    for name, (fields, message) in bad.items():
        file = write_npz(tmp_path / f"{name}.npz", **fields)
        with pytest.raises(MotionError, match=f"{file}: .*{message}"):
            load_motion(file)
    (tmp_path / "broken.npz").write_bytes(b"not a zip")
    with pytest.raises(MotionError, match="not a readable .npz"):
        load_motion(tmp_path / "broken.npz")
    with pytest.raises(FileNotFoundError, match="no bundled demonstration"):
        load_motion("no_such_demonstration")


def test_keypoint_motion_wrist_is_the_fit_of_the_human_palm(tmp_path):
    """MANO-ordered keypoints made by the human hand's own FK: the wrist frame comes back exactly."""
    hand = pw.load_manipulator("human_hand_right")
    q = np.stack([hand.clipped_zero, 0.5 * (hand.lower + hand.upper)])
    out = pw.fk(hand, q)
    body, tips = out.body_pos.astype(np.float64), out.anchors[:, [3, 7, 11, 15, 19]].astype(np.float64)
    keypoints = np.zeros((2, 21, 3))
    keypoints[:, [0, 5, 9, 13, 17]] = body[:, [hand.body_index(b) for b in PALM_BODIES]]
    keypoints[:, list(MANO_FINGERTIPS)] = tips
    rotation = random_rotation(RNG, 0.7)
    world = keypoints @ rotation.T + [0.1, -0.2, 0.3]
    motion = load_motion(write_npz(tmp_path / "kp.npz", keypoints=world, fps=10.0))
    wrist = motion.wrist_pose
    np.testing.assert_allclose(motion.fingertips, world[:, list(MANO_FINGERTIPS)])
    np.testing.assert_allclose(wrist[:, :3], [[0.1, -0.2, 0.3]] * 2, atol=1e-5)
    np.testing.assert_allclose(quat_to_matrix(wrist[:, 3:]), np.stack([rotation, rotation]), atol=1e-5)
    r, t = kabsch(keypoints[0], world[:1])
    np.testing.assert_allclose(r[0], rotation, atol=1e-9)


# --- point space ----------------------------------------------------------------------------------------------


def test_icp_recovers_a_known_rigid_map():
    cloud = RNG.normal(size=(400, 3)) * [0.03, 0.02, 0.01]  # anisotropic: the rotation is observable
    rotation, translation = random_rotation(RNG, np.radians(12.0)), np.array([0.02, -0.01, 0.03])
    target = (cloud @ rotation.T + translation)[RNG.permutation(len(cloud))]
    matrix = icp(cloud, target)
    np.testing.assert_allclose(matrix[:3, :3], rotation, atol=1e-6)
    np.testing.assert_allclose(matrix[:3, 3], translation, atol=1e-6)
    np.testing.assert_allclose(np.linalg.det(matrix[:3, :3]), 1.0, atol=1e-9)


def test_finger_maps_are_identity_on_the_same_hand_and_reduce_the_cloud_error():
    same = finger_maps("allegro_hand_right", human="allegro_hand_right", samples=256)
    np.testing.assert_allclose(same.rotation, np.tile(np.eye(3), (5, 1, 1)), atol=1e-9)
    np.testing.assert_allclose(same.error_icp, 0.0, atol=1e-12)
    maps = finger_maps("allegro_hand_right", samples=512)
    assert np.all(maps.error_icp <= maps.error_centroid + 1e-12)
    mapped = maps.apply(np.zeros((2, 5, 3)))
    np.testing.assert_allclose(mapped[0], maps.translation)


@pytest.mark.parametrize("name", ["allegro_hand_right", "leap_hand_right", "robotiq_2f85"])
def test_self_retargeting_recovers_the_robots_own_motion(name):
    m = pw.load_manipulator(name)
    q, motion = own_motion(m)
    r = retarget(motion, m, "points", human=m)
    assert 1e3 * r.error.max() <= 1.0
    assert np.degrees(np.abs(r.q - q)).max() <= 1.0
    np.testing.assert_allclose(r.base_pose, motion.wrist_pose)


def test_the_motions_hand_field_is_the_source_hand(tmp_path, capsys):
    """The issue's case: Allegro's own anchors (wrist at the identity) retarget onto Allegro without --human,
    sub-millimetre, because the file says which hand made them; an explicit hand that disagrees wins, said once."""
    from pchands_warp.cli.main import main

    m = pw.load_manipulator("allegro_hand_right")
    q, motion = own_motion(m, frames=6)
    motion.wrist_pose = np.tile(IDENTITY, (6, 1))
    motion.anchors = pw.fk(m, q).anchors.astype(np.float64)
    motion.fingertips = motion.anchors[:, [3, 7, 11, 15, 19]]
    source = motion.save(tmp_path / "allegro.npz")
    assert main(["retarget", str(source), "--manipulator", "allegro_hand_right", "--out", str(tmp_path / "a"),
                 "--json"]) == 0
    out = capsys.readouterr()
    kinematic = json.loads(out.out)["kinematic"]
    assert out.err == ""
    assert kinematic["fingertip_error_max_mm"] < 1.0 and kinematic["distance_to_human_fingertips_mm"] < 1.0
    with pytest.warns(UserWarning, match=f"{source}: 'hand' says the motion was made by allegro_hand_right; "
                      "retargeting from human_hand_right as human= says"):
        r = retarget(load_motion(source), m, "points", human="human_hand_right")
    assert 1e3 * np.linalg.norm(r.targets - motion.fingertips, axis=-1).mean() > 5.0  # the human hand's maps


def test_a_motion_without_a_hand_field_is_taken_as_human_with_a_notice(tmp_path, capsys):
    from pchands_warp.cli.main import main

    q, motion = own_motion(pw.load_manipulator("robotiq_2f85"), frames=4)
    motion.hand = None
    source = motion.save(tmp_path / "old.npz")
    assert "hand" not in np.load(source).files and load_motion(source).hand is None
    with pytest.warns(UserWarning, match=f"{source}: no 'hand' field; taken as made by human_hand_right"):
        retarget(load_motion(source), "robotiq_2f85", "ik")
    assert main(["retarget", str(source), "--manipulator", "robotiq_2f85", "--method", "ik", "--out",
                 str(tmp_path / "o"), "--json"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"pchands retarget: {source}: no 'hand' field; taken as made by human_hand_right (pass --human "
                   "to say)"]


def test_point_space_targets_are_reachable_where_the_human_fingertips_are_not():
    motion = load_motion(default_motion_path())
    maps = finger_maps("allegro_hand_right", samples=1024)
    points = retarget(motion, "allegro_hand_right", "points", maps=maps)
    ik = retarget(motion, "allegro_hand_right", "ik")
    assert points.error[:, :3].mean() < 0.5 * ik.error[:, :3].mean()  # thumb, index, middle: one finger each
    np.testing.assert_allclose(ik.targets, motion.fingertips, atol=1e-12)
    with pytest.raises(ValueError, match="method"):
        retarget(motion, "allegro_hand_right", "vector")


# --- contacts -------------------------------------------------------------------------------------------------


def test_contact_labels_follow_the_hysteresis_rules_on_a_hand_made_sequence():
    half = (0.03, 0.03, 0.05)
    rho = np.full(60, 0.10)
    rho[5:30] = 0.015  # enters at <= 2 cm
    rho[30:38] = 0.028  # above 2 cm, within the 1 cm exit band: stays in contact
    rho[38:42] = 0.031  # above 3 cm: leaves
    rho[45:52] = 0.005  # 7 frames: dropped
    tips = np.zeros((60, 5, 3))
    tips[:, :, 0] = half[0] + rho[:, None]  # straight out of the +x face
    tips[:, 1:, 0] += 0.2  # the other fingers far away
    labels = rc.fingertip_contacts(box_object(60, half), tips, enter=0.02)
    expected = np.zeros(60, bool)
    expected[5:38] = True
    np.testing.assert_allclose(labels.distance[:, 0], rho, atol=1e-6)
    np.testing.assert_array_equal(labels.active[:, 0], expected)
    assert not labels.active[:, 1:].any()
    np.testing.assert_allclose(labels.points[:, 0], np.stack([np.full(60, half[0]), tips[:, 0, 1], tips[:, 0, 2]], 1),
                               atol=1e-6)
    w = labels.weight[:, 0]
    np.testing.assert_allclose(w[5:10], [0.2, 0.4, 0.6, 0.8, 1.0])
    np.testing.assert_allclose(w[33:38], [1.0, 0.8, 0.6, 0.4, 0.2])
    assert np.all(w[~expected] == 0)
    assert rc.contact_f1(labels.active, labels.active) == 1.0


# --- refinement terms: numpy references and finite differences -------------------------------------------------


def rotations(n):
    return np.stack([random_rotation(RNG, a) for a in RNG.uniform(0, 1, n)])


def check_gradient(fn, arrays, eps=1e-6, rtol=1e-6, atol=1e-9):
    """torch autograd of ``fn(*tensors).sum()`` against central differences of the same numpy inputs."""
    tensors = [torch.tensor(a, dtype=torch.float64, requires_grad=True) for a in arrays]
    fn(*tensors).sum().backward()
    for a, t in zip(arrays, tensors):
        def f(a=a):
            return float(fn(*[torch.tensor(x) for x in arrays]).sum())

        np.testing.assert_allclose(t.grad.numpy(), central_difference(f, a, eps), rtol=rtol, atol=atol)


def test_tracking_and_smoothness_against_numpy():
    t, dof = 6, 4
    q, q_ref = RNG.normal(size=(t, dof)), RNG.normal(size=(t, dof))
    p, p_ref = RNG.normal(size=(t, 3)) * 0.05, RNG.normal(size=(t, 3)) * 0.05
    r, r_ref = rotations(t), rotations(t)
    ref = ((q - q_ref) ** 2).sum(1) + (((p - p_ref) / BASE_LENGTH) ** 2).sum(1) + 0.5 * ((r - r_ref) ** 2).sum((1, 2))
    args = [torch.tensor(x) for x in (q, q_ref, p, p_ref, r, r_ref)]
    np.testing.assert_allclose(tracking(*args).numpy(), ref, rtol=1e-12)
    step = (np.diff(q, axis=0) ** 2).sum(1) + ((np.diff(p, axis=0) / BASE_LENGTH) ** 2).sum(1) + \
        0.5 * (np.diff(r, axis=0) ** 2).sum((1, 2))
    np.testing.assert_allclose(smoothness(*[torch.tensor(x) for x in (q, p, r)]).numpy(), np.r_[0.0, step],
                               rtol=1e-12)
    check_gradient(lambda a, b, c: tracking(a, torch.tensor(q_ref), b, torch.tensor(p_ref), c, torch.tensor(r_ref)),
                   [q, p, r])
    check_gradient(smoothness, [q, p, r])
    assert smoothness(*[torch.tensor(x[:1]) for x in (q, p, r)]).item() == 0.0  # one frame: nothing to smooth


def test_joint_limit_term_against_numpy():
    from pchands_warp.optim.terms import joint_limits

    m = pw.load_manipulator("allegro_hand_right")
    q = m.lower + (m.upper - m.lower) * RNG.uniform(-0.3, 1.3, (4, m.dof))  # inside and outside the limits
    ref = (np.maximum(q - m.upper, 0) ** 2 + np.maximum(m.lower - q, 0) ** 2).sum(1)
    np.testing.assert_allclose(joint_limits(m, torch.tensor(q)).numpy(), ref, rtol=1e-12)
    check_gradient(lambda x: joint_limits(m, x), [q])


def test_contact_attraction_against_numpy():
    tips, targets = RNG.normal(size=(5, 5, 3)), RNG.normal(size=(5, 5, 3))
    w = RNG.uniform(0, 1, (5, 5)) * (RNG.random((5, 5)) < 0.6)
    ref = (w * ((tips - targets) ** 2).sum(-1)).sum(-1)
    out = contact_attraction(torch.tensor(tips), torch.tensor(targets), torch.tensor(w))
    np.testing.assert_allclose(out.numpy(), ref, rtol=1e-12)
    check_gradient(lambda a: contact_attraction(a, torch.tensor(targets), torch.tensor(w)), [tips])
    assert contact_attraction(torch.tensor(tips), torch.tensor(targets), torch.zeros(5, 5)).abs().max() == 0


def test_geometry_term_against_the_box_distance_with_finite_differences():
    half, delta, beta = np.array([0.03, 0.03, 0.05]), 0.005, 0.3
    obj = box_object(4, half)
    points = np.zeros((4, 6, 3))
    points[:, :, 0] = [-0.029, 0.025, 0.031, 0.0328, 0.040, 0.3]  # deep, inside, near, near, beyond δ, far
    points[:, :, 1] = RNG.uniform(-0.02, 0.02, (4, 6))
    points[:, :, 2] = RNG.uniform(-0.03, 0.03, (4, 6))
    d = box_sdf(points, half)
    ref = (np.maximum(-d, 0) ** 2).sum(1) + beta * (np.maximum(delta - d, 0) ** 2).sum(1)
    out = geometry(obj, torch.tensor(points, dtype=torch.float32), beta, delta)
    np.testing.assert_allclose(out.numpy(), ref, rtol=1e-4, atol=1e-10)
    x = torch.tensor(points, requires_grad=True)
    geometry(obj, x, beta, delta).sum().backward()

    def f():
        return float(geometry(obj, torch.tensor(points), beta, delta).sum())

    fd = central_difference(f, points, 1e-5)
    np.testing.assert_allclose(x.grad.numpy(), fd, rtol=2e-2, atol=2e-3 * np.abs(fd).max())
    far = geometry(obj, torch.full((3, 4, 3), 1.0), beta, delta)  # nothing near the box: no query at all
    assert far.shape == (3,) and far.abs().max() == 0
    depth = obj.depth(points)
    np.testing.assert_allclose(depth, np.maximum(-d, 0), atol=1e-6)


def test_trajectory_parameters_rotate_by_the_rotation_vector():
    m = pw.load_manipulator("robotiq_2f85")
    base = np.tile(IDENTITY, (3, 1))
    traj = TrajectoryParameters(m, np.zeros((3, m.dof)), base, dtype=torch.float64)
    dr = RNG.normal(size=(3, 3)) * 0.3
    params = {"dq": torch.zeros(3, m.dof), "dp": torch.ones(3, 3, dtype=torch.float64), "dr": torch.tensor(dr)}
    q, position, rotation = traj.state(params)
    for k in range(3):
        angle = np.linalg.norm(dr[k])
        np.testing.assert_allclose(rotation[k].numpy(), quat_to_matrix(quat_from_axis_angle(dr[k] / angle,
                                                                                            np.array(angle))),
                                   atol=1e-12)
    np.testing.assert_allclose(position.numpy(), 0.1, atol=1e-12)
    params["dq"] = torch.full((3, m.dof), 10.0, dtype=torch.float64)
    traj.clip(params)
    np.testing.assert_allclose(params["dq"].numpy(), m.upper[None].repeat(3, 0))


# --- refinement and replay --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def demo():
    """Every third frame of the bundled demonstration from the grasp on, and its contacts."""
    motion = load_motion(default_motion_path())
    keep = slice(50, None, 3)
    short = HandMotion(motion.fps / 3, motion.fingertips[keep], motion.wrist_pose[keep], motion.anchors[keep],
                       object=motion.object, object_pose=motion.object_pose[keep], source=motion.source,
                       hand=motion.hand)
    obj = ObjectGeometry.load(short.object, short.object_pose)
    human = rc.fingertip_contacts(obj, short.fingertips, enter=0.02)
    human.active[:] = rc.label_contacts(human.distance, 0.02, min_frames=3)
    human.weight[:] = rc.segment_weights(human.active, 2)
    return short, obj, human


def test_refinement_lowers_geometry_and_contact_and_keeps_the_limits(demo):
    motion, obj, human = demo
    kinematic = retarget(motion, "allegro_hand_right", "points", maps=finger_maps("allegro_hand_right", samples=512))
    result = refine(kinematic, obj, human, RefineWeights(), steps=40, lr=5e-3, spacing=0.015)
    assert set(result.before) == {"track", "geo", "contact", "temp", "limits"}
    assert result.before["track"] == 0.0 and result.after["track"] > 0.0
    assert result.after["contact"] < 0.5 * result.before["contact"]
    assert result.after["geo"] <= result.before["geo"] + 1e-9
    m = kinematic.manipulator
    q = result.retargeted.q
    assert np.all(q >= m.lower - 1e-6) and np.all(q <= m.upper + 1e-6)
    np.testing.assert_allclose(np.linalg.norm(result.retargeted.base_pose[:, 3:], axis=1), 1.0, atol=1e-6)


def test_grip_closes_the_joints_of_contacting_fingers_only(demo):
    from pchands_warp.grasp.scripted import closing_configuration
    from pchands_warp.retarget.replay import arrived, finger_joints

    motion, obj, human = demo
    m = pw.load_manipulator("allegro_hand_right")
    owner = finger_joints(m)
    np.testing.assert_array_equal(owner[0], [n.startswith("r_0") and int(n[2:4]) < 4 for n in m.joint_names])
    np.testing.assert_array_equal(owner[3], owner[4])  # Allegro's ring and little fingertips are one
    r = retarget(motion, m, "ik")
    q = grip_joints(r, human, grip=0.5)
    w = arrived(human)
    assert np.all(w <= human.weight + 1e-12) and w.max() == 1.0  # only within contact segments
    weight = np.stack([w[:, owner[:, d]].max(axis=1) for d in range(m.dof)], axis=1)
    np.testing.assert_allclose(q, r.q + 0.5 * weight * (closing_configuration(m) - r.q), atol=1e-12)
    assert np.all(q[w.max(axis=1) == 0] == r.q[w.max(axis=1) == 0])


# --- command line ------------------------------------------------------------------------------------------------


def test_cli_writes_every_output_and_refuses_to_overwrite(tmp_path, capsys):
    from pchands_warp.cli.main import main

    q, motion = own_motion(pw.load_manipulator("robotiq_2f85"), frames=12)
    source = motion.save(tmp_path / "motion.npz")
    out = tmp_path / "out"
    assert main(["retarget", str(source), "--manipulator", "robotiq_2f85", "--human", "robotiq_2f85",
                 "--out", str(out), "--json"]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics["kinematic"]["fingertip_error_max_mm"] < 1.0 and metrics["frames"] == 12
    np.testing.assert_allclose(np.load(out / "q.npy"), q, atol=np.radians(1.0))
    assert np.load(out / "base_pose.npy").shape == (12, 7)
    from pxr import Usd

    stage = Usd.Stage.Open(str(out / "retarget.usda"))
    assert stage.GetEndTimeCode() == 11 and stage.GetPrimAtPath("/World/Human")
    assert (out / "errors.png").stat().st_size > 0 and json.loads((out / "metrics.json").read_text())["method"]
    assert main(["retarget", str(source), "--manipulator", "robotiq_2f85", "--out", str(out)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert main(["retarget", str(source), "--manipulator", "robotiq_2f85", "--out", str(tmp_path / "b"),
                 "--refine"]) == 2
    assert "need the motion's object" in capsys.readouterr().err
    (tmp_path / "bad.npz").write_bytes(b"nope")
    assert main(["retarget", str(tmp_path / "bad.npz"), "--manipulator", "robotiq_2f85", "--out",
                 str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bad.npz: not a readable .npz" in err[0]


def test_identity_maps_leave_targets_alone():
    maps = FingerMaps.identity("x")
    points = RNG.normal(size=(3, 5, 3))
    np.testing.assert_allclose(maps.apply(points), points)
    np.testing.assert_allclose(maps.apply(points[:, :, None].repeat(2, 2)), points[:, :, None].repeat(2, 2))


def test_ik_prior_picks_the_posture_nearest_it_among_those_that_reach():
    from pchands_warp.kinematics.ik import solve_points

    m = pw.load_manipulator("allegro_hand_right")
    points = finger_points(m, posture=False)
    q_true = m.sample(4, seed=3)
    targets = points_and_jacobian(m, q_true.astype(np.float32), points)[0].astype(np.float64)
    prior = q_true + 0.05
    free = solve_points(m, points, targets, q0=prior, iterations=60, damping=0.003)
    pulled = solve_points(m, points, targets, q0=prior, iterations=60, damping=0.003, prior=prior, prior_weight=1e-4)
    assert 1e3 * pulled.error.max() <= 1.0  # still on the targets
    assert np.abs(pulled.q - prior).sum() <= np.abs(free.q - prior).sum() + 1e-9
    with pytest.raises(ValueError, match="prior_weight"):
        solve_points(m, points, targets, prior_weight=float("nan"))


def test_null_space_steering_takes_out_the_chunk_steps_and_keeps_the_fingertips():
    """The looped demonstration on Allegro in point space: chunked solves without steering jump between postures
    (RMS jerk in the hundreds); with it, the jerk falls by more than 10x and the fingertips stay on their targets."""
    from pchands_warp.profiling.retarget import looped_demonstration
    from pchands_warp.retarget.metrics import joint_jerk
    from pchands_warp.retarget.pointspace import finger_maps_many
    from pchands_warp.retarget.solve import smooth_trajectory, solve_chunks, wrist_targets

    m = pw.load_manipulator("allegro_hand_right")
    motion = looped_demonstration(60)
    targets = finger_maps_many([m])[0].apply(wrist_targets(motion)[0])
    points, weights = finger_points(m, posture=False), np.ones(5)
    results = {steer: solve_chunks(m, points, targets, weights, steer_null_space=steer) for steer in (False, True)}
    jerk = {steer: joint_jerk(q, motion.fps) for steer, q in results.items()}
    error = {steer: np.linalg.norm(points_and_jacobian(m, q.astype(np.float32), points)[0] - targets, axis=-1).mean()
             for steer, q in results.items()}
    assert jerk[True] * 10 < jerk[False]
    assert error[True] <= error[False] + 0.5e-3
    assert smooth_trajectory(m, points, targets, weights, results[False], smooth_frames=0.0) is results[False]
    with pytest.raises(ValueError, match="smooth_frames"):
        smooth_trajectory(m, points, targets, weights, results[False], smooth_frames=-1.0)
