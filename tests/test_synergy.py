"""PCHands synergies on a small data set: fitting, PC1 as open/close, encode/decode, alignment, files, pictures."""

import json

import numpy as np
import pytest
import torch

from pchands_warp import load_manipulator
from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.kinematics.fk import fk
from pchands_warp.kinematics.ik import solve_anchors
from pchands_warp.model.anchors import FINGERTIPS as TIPS
from pchands_warp.model.anchors import aperture
from pchands_warp.synergy.model import SynergyModel, weighted_rigid_fit
from pchands_warp.synergy.net import CVAE, Coherence
from pchands_warp.synergy.report import _rebound, metrics, spearman, sweep_figure, sweep_stage
from pchands_warp.tasks.synergy_lift import lift_along_pc1

NAMES = ["robotiq_2f85", "google_gripper", "kinova_3f_right", "armar_hand_right", "allegro_hand_right",
         "human_hand_right"]


SMALL = {"samples_per_manipulator": 500, "epochs": 60, "align_rounds": 2, "align_epochs": 10, "batch": 128, "seed": 0}


@pytest.fixture(scope="module")
def model():
    return SynergyModel.fit(NAMES, **SMALL)


def test_weighted_rigid_fit_recovers_a_transform():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(40, 3))
    q = rng.normal(size=4)
    r = quat_to_matrix(q / np.linalg.norm(q))
    t = np.array([0.1, -0.2, 0.3])
    fit_r, fit_t = weighted_rigid_fit(points, points @ r.T + t, rng.uniform(0.5, 2.0, 40))
    np.testing.assert_allclose(fit_r, r, atol=1e-9)
    np.testing.assert_allclose(fit_t, t, atol=1e-9)
    assert np.linalg.det(fit_r) == pytest.approx(1.0)


def test_ik_recovers_reachable_anchors_within_limits():
    m = load_manipulator("allegro_hand_right")
    q = m.sample(8, seed=3)
    targets = np.asarray(fk(m, q, device="cpu").anchors, dtype=np.float64)
    result = solve_anchors(m, targets, iterations=60)
    assert np.all(result.q >= m.lower) and np.all(result.q <= m.upper)
    assert np.median(result.error[:, list(TIPS)]) < 2e-3
    with pytest.raises(ValueError, match=r"targets: expected shape \[B, 22, 3\]"):
        solve_anchors(m, targets[:, :5])


def test_coherence_term_matches_a_numpy_reference():
    torch.manual_seed(0)
    net = CVAE(3)
    rng = np.random.default_rng(0)
    norm_mean, norm_std = rng.normal(size=3) * 0.01, rng.uniform(0.02, 0.05, 3)
    opening_mean, opening_std = rng.uniform(0.03, 0.08, 3), rng.uniform(0.005, 0.02, 3)
    term = Coherence(norm_mean, norm_std, opening_mean, opening_std, weight=1.0)
    z = torch.randn(16, net.latent)
    with torch.no_grad():
        loss = float(term.loss(net, z))
        standardised = []
        for i in range(3):
            x = net.decode(z, torch.nn.functional.one_hot(torch.full((16,), i), 3).float()).double().numpy()
            anchors = x.reshape(16, 22, 3) * norm_std + norm_mean
            standardised.append((aperture(anchors) - opening_mean[i]) / opening_std[i])
    assert loss == pytest.approx(np.var(np.stack(standardised), axis=0, ddof=1).mean(), rel=1e-4)
    same = Coherence(norm_mean, norm_std, np.full(3, 0.05), np.full(3, 0.01), weight=1.0)
    net.decoder[0].weight.data[:, net.latent:] = 0.0  # blind to the manipulator: the same anchors for every one
    with torch.no_grad():
        assert float(same.loss(net, z)) == pytest.approx(0.0, abs=1e-10)


def test_pc1_closes_every_manipulator_and_the_sweep_transfers(model):
    result = metrics(model, samples=300, ik_samples=20)
    rows = result["manipulators"]
    for name in ("robotiq_2f85", "google_gripper"):
        assert rows[name]["corr_pc1_aperture"] < -0.9, name  # increasing s1 closes the grippers
    for name in NAMES:
        assert rows[name]["corr_pc1_aperture"] < -0.5, name  # ... and every other manipulator
        assert rows[name]["within_limits"]
        assert rows[name]["transfer_rank_agreement"] > 0.4, name  # one s, coherent poses on every manipulator
        sweep = np.array(rows[name]["sweep_aperture_cm"])
        assert sweep[0] > 1.2 * sweep[-1], name  # open at -1.5 sigma, closer at +1.5 sigma
    assert result["explained_variance_ratio"][0] == max(result["explained_variance_ratio"])


def test_without_the_coherence_term_pc1_means_different_motions(model):
    plain = SynergyModel.fit(NAMES, **{**SMALL, "align_rounds": 1}, coherence=0.0)
    corr = {name: r["corr_pc1_aperture"] for name, r in metrics(plain, samples=300,
                                                                ik_samples=5)["manipulators"].items()}
    assert max(corr.values()) > 0 > min(corr.values())  # PC1 closes some manipulators and opens others


def test_sweep_rebound_reference():
    assert _rebound(np.array([5.0, 4.0, 3.0, 3.0])) == 0.0
    assert _rebound(np.array([5.0, 2.0, 4.0, 1.0, 1.5])) == pytest.approx(2.0)
    assert _rebound(np.array([1.0])) == 0.0


def test_reconstruction_improves_with_more_synergies(model):
    m = model.manipulators[model.index("allegro_hand_right")]
    anchors = model.aligned_anchors("allegro_hand_right", m.sample(200, seed=8))
    err = {k: np.linalg.norm(model.decode_anchors("allegro_hand_right", model.encode_anchors("allegro_hand_right",
                                                                                             anchors, k))
                             - anchors, axis=-1).mean() for k in (1, 2, 10)}
    assert err[10] < err[2] < err[1]


def test_encode_decode_shapes_and_errors(model):
    m = model.manipulators[model.index("kinova_3f_right")]
    q = m.sample(5, seed=2)
    assert model.encode("kinova_3f_right", q, k=2).shape == (5, 2)
    q_back = model.decode("kinova_3f_right", model.encode("kinova_3f_right", q))
    assert q_back.shape == (5, m.dof)
    with pytest.raises(ValueError, match="'shadow_hand_right' is not in this synergy model"):
        model.encode("shadow_hand_right", np.zeros((1, 18)))


def test_alignment_lowers_the_residual_round_by_round(model):
    residuals = model.history["alignment_residual_mm"]  # 44.6 then 38.9 mm for this fit
    assert len(residuals) == 2 and residuals[1] < 0.95 * residuals[0] < 60
    moved = [i for i, n in enumerate(model.names) if n not in ("robotiq_2f85", "google_gripper", "kinova_3f_right",
                                                                "armar_hand_right")]
    assert all(np.linalg.norm(model.frames[i].trans) > 0 or model.frames[i].quat[3] < 1 for i in moved)
    assert all(np.allclose(model.frames[i].quat, [0, 0, 0, 1]) for i in range(4))  # the reference set stays put


def test_fit_is_deterministic_and_files_round_trip(model, tmp_path):
    again = SynergyModel.fit(NAMES[:2], samples_per_manipulator=100, epochs=3, align_rounds=0, seed=4)
    twice = SynergyModel.fit(NAMES[:2], samples_per_manipulator=100, epochs=3, align_rounds=0, seed=4)
    q = load_manipulator("robotiq_2f85").sample(10, seed=1)
    np.testing.assert_array_equal(again.encode("robotiq_2f85", q), twice.encode("robotiq_2f85", q))
    path = model.save(tmp_path / "model.pt")
    loaded = SynergyModel.load(path)
    assert loaded.names == model.names
    sources = json.loads(torch.load(path, weights_only=True)["meta"])["sources"]
    assert sources == [f"stages_usd/manipulators/{n}.usda" for n in model.names]  # no machine's absolute paths
    q_hand = load_manipulator("allegro_hand_right").sample(10, seed=2)
    np.testing.assert_allclose(loaded.encode("allegro_hand_right", q_hand), model.encode("allegro_hand_right", q_hand),
                               atol=1e-6)
    np.testing.assert_allclose(loaded.decode_anchors("human_hand_right", loaded.pc1_sweep(3)),
                               model.decode_anchors("human_hand_right", model.pc1_sweep(3)), atol=1e-6)


class Payload:
    """An arbitrary object: loading it would need unpickling code, which the model loader refuses."""


def test_loading_refuses_other_files(tmp_path):
    torch.save({"meta": Payload()}, tmp_path / "evil.pt")  # arbitrary objects need unpickling: refused
    with pytest.raises(ValueError, match="evil.pt: not a synergy model file"):
        SynergyModel.load(tmp_path / "evil.pt")
    torch.save({"meta": '{"format": "other"}'}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="format 'other'"):
        SynergyModel.load(tmp_path / "other.pt")


def test_sweep_pictures(model, tmp_path):
    png = sweep_figure(model, tmp_path / "sweep.png", names=NAMES[:3], points=4)
    assert png.read_bytes()[:4] == b"\x89PNG"
    from pxr import Usd, UsdGeom

    usd = sweep_stage(model, tmp_path / "sweep.usda", names=["robotiq_2f85", "allegro_hand_right"], points=5)
    stage = Usd.Stage.Open(str(usd))
    assert stage.GetEndTimeCode() == 4
    tip = UsdGeom.Xformable(stage.GetPrimAtPath("/Sweep/allegro_hand_right/A_07"))
    first, last = (np.array(tip.ComputeLocalToWorldTransform(Usd.TimeCode(t)).ExtractTranslation()) for t in (0, 4))
    assert np.linalg.norm(first - last) > 0.01  # the index tip moves along the sweep


def test_lift_closing_along_pc1(model):
    result = lift_along_pc1(model, ["robotiq_2f85"])["robotiq_2f85"]
    assert result.success_rate == 1.0 and result.metrics.min_final_rise_m >= 0.08


def test_spearman_reference():
    assert spearman(np.array([1.0, 2.0, 3.0]), np.array([10.0, 20.0, 30.0])) == pytest.approx(1.0)
    assert spearman(np.array([1.0, 2.0, 3.0]), np.array([3.0, 2.0, 1.0])) == pytest.approx(-1.0)
    assert aperture(np.zeros((1, 22, 3)))[0] == 0.0
