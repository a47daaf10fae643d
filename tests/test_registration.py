"""Registration (Shen et al. 2026, PCHands capture): the nearest-point kernel against brute force, templates (LBS
against a numpy reference, gradients against finite differences, the USD round trip, the builder), the robust data
terms' gradients, synthetic ground-truth fits of the human template (partial and full scans) and of a robot hand, the
outputs and the CLI."""

import json
from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh
from numdiff import central_difference

import pchands_warp as pw
from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.io.library import bundled_manipulators
from pchands_warp.physics.collision import CollisionMesh
from pchands_warp.physics.nearest import NearestPoints
from pchands_warp.registration import build
from pchands_warp.registration.parameters import PoseParameters
from pchands_warp.registration.register import DEFAULT_STAGES, Problem, Stage, Weights, register, with_stages
from pchands_warp.registration.search import START_CLOSURES, dof_chains, restart_chains, start_configurations
from pchands_warp.registration.stage import load_template, read_template, write_template
from pchands_warp.registration.synthetic import synthetic_scan, visible_joints
from pchands_warp.registration.targets import as_target, frame_paths, load_target


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    """Small tensors: one thread is faster than two contending ones (restored afterwards)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def human():
    return load_template("human_hand_right")


# -- nearest points (kernels/collision.py: nearest_index_within) ---------------------------------------------------
def test_nearest_points_match_brute_force_within_the_radius():
    rng = np.random.default_rng(0)
    points, queries, radius = rng.random((500, 3)) * 0.1, rng.random((300, 3)) * 0.1, 0.01
    index, distance = NearestPoints(points, radius).query(queries)
    d = np.linalg.norm(queries[:, None] - points[None], axis=-1)
    nearest, best = d.argmin(1), d.min(1)
    inside = best <= radius
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(index[inside], nearest[inside])
    np.testing.assert_allclose(distance[inside], best[inside], atol=1e-6)
    assert np.all(index[~inside] == -1) and np.allclose(distance[~inside], radius)
    t_index, t_distance = NearestPoints(torch.tensor(points, dtype=torch.float32), radius).query(
        torch.tensor(queries, dtype=torch.float32))
    assert isinstance(t_index, torch.Tensor)
    np.testing.assert_array_equal(t_index.numpy(), index)


def test_nearest_points_edge_cases():
    grid = NearestPoints(np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]]), 0.01)
    index, distance = grid.query(np.array([[0.01, 0.0, 0.0], [0.0, 0.0, 0.0101]]))
    assert index[0] == 0 and distance[0] == pytest.approx(0.01)  # exactly on the radius, a tie: lower index
    assert index[1] == -1
    assert len(grid.query(np.zeros((0, 3)))[0]) == 0
    assert NearestPoints(np.zeros((0, 3)), 0.01).query(np.zeros((2, 3)))[0].tolist() == [-1, -1]
    with pytest.raises(ValueError, match="radius"):
        NearestPoints(np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="queries"):
        grid.query(np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="points"):
        NearestPoints(np.zeros((3, 2)), 0.01)


# -- templates ------------------------------------------------------------------------------------------------
def lbs_reference(template, q, offsets, position, rotation):
    """Plain numpy LBS from FK body poses (the module docstring's formula)."""
    m = template.manipulator
    rest, now = pw.fk(m, template.rest_q[None]), pw.fk(m, np.asarray(q)[None])
    r0, r1 = quat_to_matrix(rest.body_quat[0]), quat_to_matrix(now.body_quat[0])
    x = template.nodes + (0 if offsets is None else offsets)
    out = np.zeros_like(x)
    for k in range(template.bone_body.shape[1]):
        b = template.bone_body[:, k]
        local = np.einsum("nji,nj->ni", r0[b], x - rest.body_pos[0][b])
        out += template.bone_weight[:, k, None] * (np.einsum("nij,nj->ni", r1[b], local) + now.body_pos[0][b])
    return out @ rotation.T + position


def names_each_body_once(template) -> bool:
    """No template node gives two of its weight slots to one body (a fingertip's sphere and phalanx are one)."""
    body = np.sort(template.bone_body, axis=1)
    return not (body[:, 1:] == body[:, :-1]).any()


def test_human_template_is_a_closed_skinned_volume(human):
    surface = trimesh.Trimesh(human.surface_nodes, human.faces, process=False)
    assert surface.is_watertight and surface.volume > 0
    assert 2000 <= human.n_surface <= 5000 and human.deformable
    np.testing.assert_allclose(human.bone_weight.sum(1), 1.0, atol=1e-5)
    assert names_each_body_once(human)
    boundary = build.boundary_faces(human.tets)
    assert np.array_equal(np.sort(np.unique(boundary)), np.arange(human.n_surface))  # the surface is the boundary
    np.testing.assert_allclose(human.surface(human.rest_q)[0], human.surface_nodes, atol=1e-6)
    assert human.joint_names == human.manipulator.joint_names and human.lower.shape == (20,)


def test_lbs_matches_numpy_reference(human):
    rng = np.random.default_rng(1)
    m = human.manipulator
    q = m.sample(1, seed=2)[0]
    offsets = rng.normal(scale=1e-3, size=(human.n_nodes, 3))
    rotation, position = quat_to_matrix(np.array([0.2, -0.3, 0.1, 0.9]) / np.linalg.norm([0.2, -0.3, 0.1, 0.9])), \
        np.array([0.1, -0.2, 0.3])
    got = human.nodes_posed(q, offsets, position, rotation)
    np.testing.assert_allclose(got, lbs_reference(human, q, offsets, position, rotation), atol=2e-6)
    vertices, faces = human.surface(q, offsets, position, rotation)
    np.testing.assert_allclose(vertices, got[: human.n_surface])
    t = human.surface(torch.tensor(q[None], dtype=torch.float32))[0]
    assert isinstance(t, torch.Tensor) and t.shape == (1, human.n_surface, 3)


def test_lbs_gradients_match_finite_differences(human):
    rng = np.random.default_rng(3)
    q0 = 0.5 * (human.lower + human.upper)
    offsets0 = rng.normal(scale=1e-3, size=(human.n_nodes, 3))
    weights = torch.tensor(rng.normal(size=(human.n_surface, 3)))
    q = torch.tensor(q0[None], requires_grad=True)
    offsets = torch.tensor(offsets0, requires_grad=True)
    position = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    (human.surface(q, offsets, position)[0][0] * weights).sum().backward()

    def f(qv=q0, dv=offsets0, pv=None):
        return float((human.surface(qv, dv, np.zeros(3) if pv is None else pv)[0] * weights.numpy()).sum())

    q_probe = q0.copy()
    fd_q = central_difference(lambda: f(qv=q_probe), q_probe, 1e-3)
    np.testing.assert_allclose(q.grad.numpy()[0], fd_q, rtol=2e-2, atol=2e-3 * np.abs(fd_q).max())
    np.testing.assert_allclose(position.grad.numpy(), weights.sum(0).numpy(), rtol=1e-6)
    n = int(rng.integers(human.n_surface))
    probe = offsets0.copy()
    np.testing.assert_allclose(offsets.grad.numpy()[n], central_difference(lambda: f(dv=probe), probe[n], 1e-4),
                               rtol=1e-3, atol=1e-6)


def test_robot_templates_for_every_bundled_manipulator():
    for name in bundled_manipulators():
        template = load_template(name)
        rigid = name != "human_hand_right"  # the human hand has a skinned template stage
        assert (template.n_surface == template.n_nodes and not template.deformable) == rigid, name
        assert template.surface(template.rest_q)[0].shape == (template.n_surface, 3)
    allegro = load_template("allegro_hand_right")
    with pytest.raises(ValueError, match="rigid"):
        allegro.surface(allegro.rest_q, np.zeros((allegro.n_nodes, 3)))
    q = allegro.manipulator.sample(1, seed=0)[0]
    np.testing.assert_allclose(allegro.nodes_posed(q), lbs_reference(allegro, q, None, np.zeros(3), np.eye(3)),
                               atol=2e-6)
    with pytest.raises(FileNotFoundError, match="no bundled template"):
        load_template("no_such_hand")


def test_template_stage_round_trip(human, tmp_path):
    from pxr import Usd, UsdGeom, UsdSkel

    path = write_template(human, tmp_path / "t.usda", manipulator_ref="human_hand_right")
    back = read_template(path)
    np.testing.assert_allclose(back.nodes, human.nodes, atol=1e-7)
    assert np.array_equal(back.faces, human.faces) and np.array_equal(back.tets, human.tets)
    np.testing.assert_allclose(back.bone_weight, human.bone_weight, atol=1e-6)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.TetMesh(stage.GetPrimAtPath("/Template/Volume")) and UsdSkel.Skeleton(
        stage.GetPrimAtPath("/Template/Skeleton"))
    with pytest.raises(FileExistsError):
        write_template(human, path)
    assert load_template(path).n_nodes == human.n_nodes


def test_fingertip_surface_passes_through_the_tip_anchors():
    """The distal phalanges end in spheres whose front is the tip anchor: the builder's surface (the exact union
    per body, smoothly blended between bodies) passes through each tip anchor at the rest pose, and 5 mm beyond
    it along the phalanx is 5 mm outside; a smooth union within the body would bulge the tip by BLEND / 4."""
    from pchands_warp.model.anchors import FINGERTIPS

    m = pw.load_manipulator("human_hand_right")
    q0 = m.clipped_zero
    rest = pw.fk(m, q0[None])
    tips = rest.anchors[0][list(FINGERTIPS)].astype(np.float64)
    spheres = [s for s in m.collision_shapes if s.kind == "sphere"]
    assert len(spheres) == len(FINGERTIPS)
    centres = np.array([rest.body_pos[0][m.body_index(s.body)] + quat_to_matrix(
        rest.body_quat[0][m.body_index(s.body)].astype(np.float64)) @ s.pos for s in spheres])
    nearest = np.linalg.norm(tips[:, None] - centres[None], axis=-1).argmin(1)
    outward = tips - centres[nearest]
    np.testing.assert_allclose(np.linalg.norm(outward, axis=1), [spheres[i].size[0] for i in nearest], atol=1e-5)
    beyond = tips + 0.005 * outward / np.linalg.norm(outward, axis=1, keepdims=True)
    points = np.concatenate([tips, beyond])
    np.testing.assert_allclose(build.smooth_union(build.body_distances(m, q0, points)[0]), [0.0] * 5 + [0.005] * 5,
                               atol=1e-5)
    bulged = build.smooth_union(build.bone_distances(m, q0, points)[0])  # a smooth union within each body too
    assert bulged[:5].max() < -build.BLEND / 8


def test_builder_makes_a_closed_volume():
    m = pw.load_manipulator("human_hand_right")
    coarse = build.human_template(m, max_tet_volume=1e-7)
    assert trimesh.Trimesh(coarse.surface_nodes, coarse.faces).is_watertight
    assert coarse.tets.max() < coarse.n_nodes and len(coarse.tets) > coarse.n_surface // 2
    assert names_each_body_once(coarse)
    tet = np.array([[0, 1, 2, 3]])
    faces = build.boundary_faces(tet)
    nodes = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    assert trimesh.Trimesh(nodes, faces).volume == pytest.approx(1 / 6)  # outward
    np.testing.assert_allclose(build.smooth_union(np.array([[0.0, 1.0]]), 0.004), [0.0])
    assert build.smooth_union(np.array([[0.001, 0.001]]), 0.004)[0] == pytest.approx(0.001 - 0.001)


# -- targets ----------------------------------------------------------------------------------------------------
def test_targets_from_arrays_meshes_and_files(tmp_path):
    box = trimesh.creation.box()
    assert as_target(box).normals.shape == (8, 3)
    assert as_target(np.zeros((5, 6))).normals is not None and as_target(np.zeros((5, 3))).normals is None
    np.save(tmp_path / "a.npy", np.ones((4, 3)))
    box.export(tmp_path / "b.ply")
    assert len(load_target(tmp_path / "a.npy").points) == 4 and len(load_target(tmp_path / "b.ply").points) == 8
    assert [p.name for p in frame_paths(tmp_path)] == ["a.npy", "b.ply"]
    with pytest.raises(ValueError, match="expected points"):
        as_target(np.zeros((5, 4)))
    with pytest.raises(ValueError, match="landmarks"):
        as_target(np.zeros((5, 3)), landmarks=np.zeros((3, 3)))
    with pytest.raises(FileNotFoundError):
        load_target(tmp_path / "missing.ply")
    with pytest.raises(ValueError, match="no points"):
        as_target(np.zeros((0, 3)))


# -- data terms -------------------------------------------------------------------------------------------------
def test_robust_data_terms_gradients_match_finite_differences(human):
    scan = synthetic_scan(human, seed=5, n_points=400, partial=False, amplitude=0.0)
    problem = Problem(human, scan.target, Weights(), "cpu")
    problem.begin(Stage("t", 1, 0.0, True, 0.002, 0.01))
    rest = {"position": np.asarray(scan.position) / 0.01 + 0.05, "rotation": pw.optim.rotation_to_6d(scan.rotation),
            "q": scan.q, "offsets": np.zeros((human.n_nodes, 3))}
    params = PoseParameters(**{k: torch.tensor(np.asarray(v)[None], dtype=torch.float64, requires_grad=True)
                               for k, v in rest.items()})
    problem.fixed_offsets = None
    for term in (problem.target_to_surface, problem.surface_to_target):
        for p in params.tensors().values():
            p.grad = None
        problem._memo = (None, None)
        term(params, 0.002).sum().backward()
        value = params.position.detach().numpy()[0].copy()

        def f(value=value, term=term):
            probe = replace(params, **{**{k: v.detach() for k, v in params.tensors().items()},
                                       "position": torch.tensor(value[None])})
            problem._memo = (None, None)
            return float(term(probe, 0.002))

        fd = central_difference(f, value, 1e-5)  # 0.1 um: no surface vertex changes its nearest target point
        np.testing.assert_allclose(params.position.grad.numpy()[0], fd, rtol=5e-2, atol=5e-2 * np.abs(fd).max())


# -- registration against synthetic ground truth -------------------------------------------------------------
def surface_error(reg, scan) -> float:
    """Mean distance (m) of the noise-free scan samples to the registered surface."""
    return float(np.abs(CollisionMesh(reg.vertices, reg.faces).signed_distance(scan.clean)).mean())


@pytest.mark.parametrize("seed, points, steps, partial, limit", [(1, 3000, 0.3, True, 0.5e-3),
                                                                  (1, 3000, 0.3, False, 0.3e-3),
                                                                  (0, 8000, 1.0, True, 0.5e-3)])
def test_human_registration_recovers_pose_and_offsets(human, seed, points, steps, partial, limit):
    """Seed 0's one-sided scan fits a flipped hand almost as well after a short pose stage: it needs the full
    pose stage from every start (and the default schedule) to find the right orientation."""
    scan = synthetic_scan(human, seed=seed, n_points=points, partial=partial)
    reg = register(human, scan.target, stages=with_stages(DEFAULT_STAGES, steps), device="cpu", hypotheses=5)
    assert surface_error(reg, scan) <= limit
    assert np.linalg.norm(reg.anchors() - scan.anchors, axis=1).mean() <= 2e-3
    assert reg.offsets is not None and np.abs(reg.offsets).max() > 5e-4  # the offsets moved


# -- where a registration starts ---------------------------------------------------------------------------------
def test_dof_chains_are_the_fingers():
    allegro = load_template("allegro_hand_right").manipulator
    chains = dof_chains(allegro)
    assert sorted(len(c) for c in chains) == [4, 4, 4, 4]
    assert sorted(np.concatenate(chains).tolist()) == list(range(allegro.dof))
    for chain in chains:  # a chain's joints share their finger's name prefix ("r_04index1" ... "r_07index4")
        assert len({allegro.joint_names[j][5:-1] for j in chain}) == 1
    shadow = load_template("shadow_hand_right").manipulator
    fingers = [c for c in dof_chains(shadow) if len(c) > 2]
    assert len(fingers) == 5 and sum(len(c) for c in dof_chains(shadow)) == shadow.dof


def test_start_configurations_close_from_rest_within_the_limits():
    allegro = load_template("allegro_hand_right")
    m = allegro.manipulator
    qs = start_configurations(allegro)
    np.testing.assert_allclose(qs[0], allegro.rest_q)
    assert qs.shape == (len(START_CLOSURES), m.dof) and (qs >= m.lower - 1e-9).all() and (qs <= m.upper + 1e-9).all()
    assert (np.diff(qs, axis=0) >= -1e-12).all() and (qs[-1] > qs[0]).any()  # each closes further


def test_a_batch_of_candidates_gives_each_the_energies_it_has_alone():
    """The pose search minimises its starts as one batch: every term must give candidate b of a batch exactly
    what it gives b alone (landmarks, both data terms, self-penetration, limits and prior), and the gradient
    w.r.t. b's parameters must not depend on the others."""
    from pchands_warp.optim import rotation_to_6d

    human = load_template("human_hand_right")
    scan = synthetic_scan(human, seed=3, n_points=2000, partial=True)
    problem = Problem(human, as_target(scan.target, scan.anchors), Weights(), "cpu")
    problem.begin(DEFAULT_STAGES[0])
    objective = problem.objective(DEFAULT_STAGES[0])
    rng = np.random.default_rng(4)
    q = np.clip(human.rest_q + rng.uniform(0.0, 0.5, (3, human.manipulator.dof)), human.manipulator.lower,
                human.manipulator.upper)
    rotation = np.stack([quat_to_matrix(x / np.linalg.norm(x)) for x in rng.normal(size=(3, 4)) * [0.1, 0.1, 0.1, 1]])
    batch = PoseParameters(
        position=torch.tensor(rng.normal(size=(3, 3)) * 0.5, dtype=torch.float32, requires_grad=True),
        rotation=torch.tensor(rotation_to_6d(rotation), dtype=torch.float32, requires_grad=True),
        q=torch.tensor(q, dtype=torch.float32, requires_grad=True))
    total, energies = objective.evaluate(batch)
    assert total.shape == (3,) and set(energies) >= {"target_to_surface", "surface_to_target", "landmarks",
                                                     "self_penetration", "limits", "pose_prior"}
    total.sum().backward()
    for b in range(3):
        alone = batch.candidate(b)
        total_b, energies_b = objective.evaluate(alone)
        for name, value in energies.items():
            np.testing.assert_allclose(value.detach()[b].item(), energies_b[name].detach().item(), rtol=1e-4,
                                       atol=1e-7, err_msg=name)
        total_b.sum().backward()
        for k, v in batch.tensors().items():
            np.testing.assert_allclose(v.grad[b].numpy(), getattr(alone, k).grad[0].numpy(), rtol=1e-3, atol=1e-5,
                                       err_msg=k)


def test_restart_chains_keeps_each_finger_restart_that_lowers_the_energy():
    """With a fit that does nothing and the energy |q - goal|^2, every finger must end at the start
    configuration closest to its part of the goal, the others untouched; each finger's closures are one batch."""
    allegro = load_template("allegro_hand_right")
    qs, chains = start_configurations(allegro), dof_chains(allegro.manipulator)
    goal = qs[0].copy()
    picks = [1, 3, 0, 2]
    for chain, k in zip(chains, picks):
        goal[chain] = qs[k][chain] + 0.01
    params = PoseParameters(q=torch.tensor(qs[0][None] + 0.3, requires_grad=True),
                            position=torch.zeros((1, 3), requires_grad=True),
                            rotation=torch.zeros((1, 6), requires_grad=True))
    fitted = []

    def fit(batch):
        fitted.append(batch)
        return batch

    def energy(p):
        return ((p.q.detach().numpy() - goal) ** 2).sum(-1)

    out = restart_chains(allegro, params, fit, energy)
    assert len(fitted) == len(chains) and all(len(batch.q) == len(qs) for batch in fitted)  # one batch a finger
    expected = np.concatenate([qs[k][chain] for chain, k in zip(chains, picks)])
    np.testing.assert_allclose(out.q.detach()[0].numpy()[np.concatenate(chains)], expected, atol=1e-6)
    assert out.q.requires_grad and out.q.is_leaf and params.q.detach()[0, 0] == qs[0][0] + 0.3


@pytest.mark.parametrize("name, seed, steps", [("allegro_hand_right", 2, 0.5), ("shadow_hand_right", 0, 0.3)])
def test_robot_registration_recovers_visible_joints(name, seed, steps):
    """A partial scan of a robot hand closed over up to 60 % of each joint's range."""
    template = load_template(name)
    scan = synthetic_scan(template, seed=seed, n_points=4000, partial=True, flexion=0.6)
    reg = register(template, scan.target, stages=with_stages(DEFAULT_STAGES, steps), device="cpu")
    visible = visible_joints(template, scan)
    errors = np.degrees(np.abs(reg.q - scan.q))[visible]
    assert len(visible) >= template.manipulator.dof // 2 and np.median(errors) <= 2.0, errors


def test_registration_outputs_and_cli(tmp_path, capsys):
    from pchands_warp.cli.main import main

    allegro = load_template("allegro_hand_right")
    scan = synthetic_scan(allegro, seed=4, n_points=1500, partial=False, flexion=0.3)
    target = tmp_path / "scan.npy"
    np.save(target, np.concatenate([scan.target.points, scan.target.normals], 1))
    out = tmp_path / "out"
    argv = ["register", str(target), "--template", "allegro_hand_right", "--out", str(out), "--json",
            "--steps-scale", "0.05", "--device", "cpu"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data["joint_angles"]) == set(allegro.joint_names) and np.isfinite(data["surface_error_mm"])
    assert data["seconds"] > 0
    assert sorted(p.name for p in out.iterdir()) == ["energies.png", "params.npz", "registered.ply",
                                                     "registered.usda"]
    params = np.load(out / "params.npz")
    assert list(params["joint_names"]) == list(allegro.joint_names) and params["q"].shape == (allegro.manipulator.dof,)
    assert main(argv) == 2  # the outputs exist: --overwrite needed
    assert "exists" in capsys.readouterr().err
    assert main(["register", str(tmp_path / "none.ply"), "--out", str(tmp_path / "o2")]) == 2


def test_sequence_warm_starts_each_frame(tmp_path):
    from pchands_warp.registration.batch import register_frames

    allegro = load_template("allegro_hand_right")
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(2):
        scan = synthetic_scan(allegro, seed=7, n_points=800, partial=False, flexion=0.3 + 0.02 * k)
        np.save(frames / f"f{k}.npy", np.concatenate([scan.target.points, scan.target.normals], 1))
    report = register_frames(frames, "allegro_hand_right", tmp_path / "out", sequence=True, steps_scale=0.05,
                             device="cpu")
    assert sorted(report.registered) == ["f0", "f1"] and not report.failed
    assert report.registered["f1"].seconds < report.registered["f0"].seconds  # no pre-alignment, short stages


def test_ray_batch_completes_with_a_failed_frame_reported_and_no_partial_files(tmp_path):
    ray = pytest.importorskip("ray")
    from pchands_warp.registration.batch import register_frames

    allegro = load_template("allegro_hand_right")
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(3):
        scan = synthetic_scan(allegro, seed=10 + k, n_points=300, partial=False, flexion=0.3)
        np.save(frames / f"frame{k}.npy", np.concatenate([scan.target.points, scan.target.normals], 1))
    np.save(frames / "frame_bad.npy", np.zeros((0, 3)))  # no points: the registration raises
    out = tmp_path / "out"
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        report = register_frames(frames, "allegro_hand_right", out, use_ray=True, retries=1, steps_scale=0.02,
                                 device="cpu")
        assert sorted(report.registered) == ["frame0", "frame1", "frame2"]
        assert list(report.failed) == ["frame_bad"] and "no points" in report.failed["frame_bad"]
        assert json.loads((out / "frame_bad.failed.json").read_text())["frame"].endswith("frame_bad.npy")
        assert not (out / "frame_bad").exists()
        assert not list(out.rglob(".*"))  # no temporaries left
        again = register_frames(frames, "allegro_hand_right", out, use_ray=True, retries=0, steps_scale=0.02,
                                device="cpu")
        assert sorted(again.skipped) == ["frame0", "frame1", "frame2"] and list(again.failed) == ["frame_bad"]
    finally:
        ray.shutdown()
