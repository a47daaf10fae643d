"""Synergy primitives (Pham et al., cleaning tasks): basis, ProMP (parity with movement_primitives, numpy references),
PCA, composition, data files, the model, the evaluations, retargeting, the wipe replay and the CLI."""

import numpy as np
import pytest
import torch
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize

from pchands_warp.primitives import (
    FLEXION_JOINTS,
    LIBRARY,
    PCA,
    TASKS,
    CleaningData,
    DataError,
    PrimitiveModel,
    ProMP,
    best_single,
    blend,
    load_cleaning_data,
    product_of_experts,
)
from pchands_warp.primitives.basis import Basis
from pchands_warp.primitives.data import default_data_path


def rel(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(np.asarray(b))))


def demos(n=12, T=60, d=3, seed=0):
    """Noisy phase-shifted sines, ``[n, T, d]`` over phases linspace(0, 1, T)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 1.0, T)
    shift = rng.normal(0.0, 0.05, (n, 1, d))
    amp = rng.uniform(0.5, 1.5, (n, 1, d))
    return amp * np.sin(2 * np.pi * (t[None, :, None] + shift)) + rng.normal(0.0, 0.05, (n, T, d))


def numpy_basis(phase, n_basis, width):
    g = np.exp(-(phase[:, None] - np.linspace(0, 1, n_basis)) ** 2 / (2 * width ** 2))
    return g / g.sum(1, keepdims=True)


# --- basis ---------------------------------------------------------------------------------------------------------
def test_basis_is_normalised_with_movement_primitives_width_and_exact_derivatives():
    b = Basis.make(12)
    assert b.width == pytest.approx(np.sqrt(-1 / (8 * 12 ** 2 * np.log(0.7))))
    phase = torch.linspace(0, 1, 41, dtype=torch.float64)
    np.testing.assert_allclose(b.values(phase).sum(-1).numpy(), 1.0, atol=1e-12)
    np.testing.assert_allclose(b.values(phase).numpy(), numpy_basis(phase.numpy(), 12, b.width), atol=1e-12)
    h = 1e-6
    numeric = (b.values(phase + h) - b.values(phase - h)) / (2 * h)
    np.testing.assert_allclose(b.derivatives(phase).numpy(), numeric.numpy(), rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="n_basis"):
        Basis.make(0)


# --- ProMP: parity and references -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def parity():
    from movement_primitives.promp import ProMP as Reference

    Y = demos(n=14, T=80, d=3)
    t = np.linspace(0.0, 1.0, 80)
    ref = Reference(3, 15)
    W = np.stack([ref.weights(t.copy(), y) for y in Y])
    ref.from_weight_distribution(W.mean(0), np.cov(W, rowvar=False))
    return Y, t, ref, ProMP.fit(Y, n_basis=15, basis="movement_primitives")


def test_fit_matches_movement_primitives(parity):
    _, t, ref, ours = parity
    assert rel(ours.weight_mean.numpy(), ref.weight_mean) < 1e-6
    assert rel(ours.weight_cov.numpy(), ref.weight_cov) < 1e-6
    assert ours.mean_trajectory(t).shape == (80, 3)
    assert rel(ours.mean_trajectory(t), ref.mean_trajectory(t.copy())) < 1e-6
    assert rel(ours.var_trajectory(t), ref.var_trajectory(t.copy())) < 1e-6


def test_conditioning_matches_movement_primitives_after_one_and_three_via_points(parity):
    _, t, ref, ours = parity
    cov = 1e-3 * np.eye(3)
    y = np.array([0.4, -0.3, 0.8])
    one, ref_one = ours.condition(0.3, y, cov), ref.condition_position(y, cov, t=0.3)
    assert rel(one.mean_trajectory(t), ref_one.mean_trajectory(t.copy())) < 1e-6
    assert rel(one.var_trajectory(t), ref_one.var_trajectory(t.copy())) < 1e-6
    phases, ys = [0.1, 0.55, 0.9], np.array([[0.2, 0.1, -0.5], [-0.6, 0.3, 0.2], [0.5, -0.4, 0.1]])
    three = ours.condition(phases, ys, cov)  # all at once; the reference conditions one after the other
    ref_three = ref
    for p, yy in zip(phases, ys):
        ref_three = ref_three.condition_position(yy, cov, t=p)
    assert rel(three.mean_trajectory(t), ref_three.mean_trajectory(t.copy())) < 1e-6
    assert rel(three.var_trajectory(t), ref_three.var_trajectory(t.copy())) < 1e-6


def test_fit_matches_a_numpy_ridge_reference_with_free_width_and_ridge():
    Y = demos(n=9, T=50, d=2, seed=3)
    width, ridge = 0.08, 1e-2
    ours = ProMP.fit(Y, n_basis=8, width=width, ridge=ridge)
    phi = numpy_basis(np.linspace(0, 1, 50), 8, width)
    W = np.stack([np.concatenate([np.linalg.solve(phi.T @ phi + ridge * np.eye(8), phi.T @ y[:, j]) for j in range(2)])
                  for y in Y])
    np.testing.assert_allclose(ours.weight_mean.numpy(), W.mean(0), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.weight_cov.numpy(), np.cov(W, rowvar=False), rtol=1e-9, atol=1e-12)
    cov = ours.cov(7)  # per phase: Φ(φ) Σ_jk Φ(φ)ᵀ for every pair of dimensions
    phi7, sigma = numpy_basis(np.linspace(0, 1, 7), 8, width), np.cov(W, rowvar=False)
    for j in range(2):
        for k in range(2):
            ref = phi7 @ sigma[8 * j:8 * (j + 1), 8 * k:8 * (k + 1)] @ phi7.T
            np.testing.assert_allclose(cov[:, j, k], np.diag(ref), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ours.var(7), np.diagonal(cov, axis1=-2, axis2=-1), rtol=1e-9, atol=1e-12)
    with pytest.raises(ValueError, match="fixes width"):
        ProMP.fit(Y, basis="movement_primitives", ridge=1.0)
    with pytest.raises(ValueError, match="Y: contains NaN"):
        ProMP.fit(np.where(np.arange(50)[None, :, None] == 3, np.nan, Y))


def test_batched_fit_with_a_mask_equals_separate_fits_and_keeps_torch_dtype():
    a, b = demos(n=10, seed=1), demos(n=7, seed=2)
    padded = np.zeros((2, 10, *a.shape[1:]))
    padded[0], padded[1, :7] = a, b
    mask = np.arange(10)[None] < np.array([[10], [7]])
    both = ProMP.fit(torch.tensor(padded, dtype=torch.float32), n_basis=10, mask=torch.tensor(mask))
    assert both.batch_shape == (2,) and both.weight_mean.dtype == torch.float32
    for i, y in enumerate((a, b)):
        one = ProMP.fit(torch.tensor(y), n_basis=10)
        np.testing.assert_allclose(both[i].weight_mean.numpy(), one.weight_mean.numpy(), rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(both[i].weight_cov.numpy(), one.weight_cov.numpy(), rtol=1e-3, atol=1e-5)
    assert isinstance(both.mean(5), torch.Tensor) and both.mean(5).shape == (2, 5, 3)


def gaussian_conditioning(mean, cov, observed, y, noise):
    """Plain numpy: the Gaussian ``N(mean, cov)`` conditioned on ``x[observed] + e = y``, e ~ N(0, noise)."""
    s = cov[np.ix_(observed, observed)] + noise
    k = cov[:, observed] @ np.linalg.inv(s)
    return mean + k @ (y - mean[observed]), cov - k @ cov[observed, :]


def trajectory_gaussian(promp, phases):
    """Mean and covariance of the stacked states at ``phases`` (dimension-major), from the weight Gaussian."""
    phi = numpy_basis(np.asarray(phases), promp.basis.n_basis, promp.basis.width)
    big = np.kron(np.eye(promp.n_dims), phi)  # [d·T, d·M]
    return big @ promp.weight_mean.numpy(), big @ promp.weight_cov.numpy() @ big.T


def test_conditioning_is_exact_against_numpy_gaussian_conditioning():
    Y = demos(n=40, T=60, d=2, seed=4) + np.random.default_rng(9).normal(0, 0.3, (40, 1, 2))  # wide prior
    promp = ProMP.fit(Y, n_basis=8)
    grid = np.linspace(0, 1, 21)
    phases, ys, noise = [0.25, 0.7], np.array([[1.2, -0.4], [-0.9, 0.6]]), 1e-8
    post = promp.condition(phases, ys, noise * np.eye(2))
    q = np.concatenate([grid, phases])
    mean, cov = trajectory_gaussian(promp, q)
    T = len(q)
    observed = [j * T + len(grid) + k for j in range(2) for k in range(2)]  # (dimension, via) order
    target = np.array([ys[k, j] for j in range(2) for k in range(2)])
    ref_mean, ref_cov = gaussian_conditioning(mean, cov, observed, target, noise * np.eye(4))
    got = post.mean(q)  # [T, d]
    np.testing.assert_allclose(got.T.ravel(), ref_mean, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(post.var(q).T.ravel(), np.clip(np.diag(ref_cov), 0, None), rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(post.mean(np.array(phases)), ys, atol=1e-4)  # passes through the via points
    np.testing.assert_allclose(post.var(np.array(phases)), noise, rtol=0.01)  # shrinks to the via covariance


def test_conditioning_on_velocities_and_on_a_linear_observation():
    Y = demos(n=30, T=60, d=2, seed=5) + np.random.default_rng(2).normal(0, 0.3, (30, 1, 2))
    promp = ProMP.fit(Y, n_basis=10, duration=2.0)
    v = promp.condition(0.4, np.array([0.5, -1.0]), 1e-10, derivative=1)
    np.testing.assert_allclose(v.mean(np.array([0.4]), derivative=1)[0], [0.5, -1.0], atol=1e-4)
    h = 1e-5  # velocity per second = d mean / d phase / duration
    fd = (v.mean(np.array([0.4 + h])) - v.mean(np.array([0.4 - h]))) / (2 * h) / 2.0
    np.testing.assert_allclose(fd[0], [0.5, -1.0], atol=1e-4)
    combo = np.array([[1.0, -2.0]])  # observe x0 - 2 x1 only
    c = promp.condition(0.6, np.array([0.3]), 1e-10, observe=combo)
    m = c.mean(np.array([0.6]))[0]
    assert m[0] - 2 * m[1] == pytest.approx(0.3, abs=1e-4)
    assert promp.time_scaled(2.0).duration == 4.0
    np.testing.assert_allclose(promp.time_scaled(2.0).mean(9, derivative=1), promp.mean(9, derivative=1) / 2)
    np.testing.assert_allclose(promp.time_scaled(2.0).mean(9), promp.mean(9))
    with pytest.raises(ValueError, match="y: expected shape"):
        promp.condition([0.1, 0.2], np.zeros(2))


def test_samples_follow_the_weight_distribution_and_are_seeded():
    promp = ProMP.fit(demos(n=20, seed=6), n_basis=8)
    s = promp.sample(4000, 11, seed=3)
    assert s.shape == (4000, 11, 3)
    np.testing.assert_allclose(s.mean(0), promp.mean(11), atol=0.03)
    np.testing.assert_allclose(s.var(0), promp.var(11), rtol=0.1, atol=1e-3)
    np.testing.assert_array_equal(promp.sample(3, 11, seed=3), promp.sample(3, 11, seed=3))
    assert not np.allclose(promp.sample(3, 11, seed=3), promp.sample(3, 11, seed=4))


# --- PCA -----------------------------------------------------------------------------------------------------------
def test_pca_matches_the_correlation_eigensystem_and_round_trips():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(500, 3)) @ rng.normal(size=(3, 6)) * [1, 2, 3, 0.5, 1, 4] + rng.normal(0, 0.05, (500, 6)) + 7
    pca = PCA.fit(X, variance=0.95)
    vals, vecs = np.linalg.eigh(np.corrcoef(X, rowvar=False))
    ratio = vals[::-1] / vals.sum()
    np.testing.assert_allclose(pca.explained_variance_ratio, ratio, atol=1e-9)
    assert pca.n_components == int(np.sum(np.cumsum(ratio) < 0.95)) + 1 == 3
    for c, v in zip(pca.components.numpy(), vecs[:, ::-1].T):
        assert abs(abs(c @ v) - 1) < 1e-9
    full = PCA.fit(X, n_components=6)
    np.testing.assert_allclose(full.decode(full.encode(X)), X, atol=1e-9)
    s = pca.encode(X[:5])
    np.testing.assert_allclose(pca.decode(s), pca.mean.numpy() + s @ pca.decode_matrix.numpy().T, atol=1e-12)
    constant = np.column_stack([X[:, 0], np.full(500, 2.0)])
    assert np.isfinite(PCA.fit(constant, n_components=1).encode(constant)).all()


# --- composition ----------------------------------------------------------------------------------------------------
def test_best_single_and_blend_against_brute_force_and_scipy():
    rng = np.random.default_rng(1)
    experts = rng.normal(size=(5, 30, 4))
    targets = 0.6 * experts[1] + 0.4 * experts[3] + rng.normal(0, 0.5, (6, 30, 4))
    index, single = best_single(experts, targets)
    brute = np.array([np.argmin([np.sum((t - e) ** 2) for e in experts]) for t in targets])
    np.testing.assert_array_equal(index, brute)
    np.testing.assert_allclose(single, experts[brute])
    weights, mixed = blend(experts, targets, ridge=1e-3)
    flat = experts.reshape(5, -1)
    lam = 1e-3 * np.mean(np.sum(flat ** 2, 1) / flat.shape[1])
    for w, t in zip(weights, targets):
        def f(x, t=t):
            return np.sum((x @ flat - t.ravel()) ** 2) / flat.shape[1] + lam * np.sum(x ** 2)
        ref = minimize(f, np.full(5, 0.2), method="SLSQP", bounds=[(0, 1)] * 5, options={"ftol": 1e-14, "maxiter": 500},
                       constraints=[{"type": "eq", "fun": lambda x: x.sum() - 1}])
        assert w.min() >= 0 and w.sum() == pytest.approx(1.0)
        assert f(w) <= ref.fun + 1e-10
        np.testing.assert_allclose(w, ref.x, atol=1e-4)
    np.testing.assert_allclose(mixed, np.einsum("ne,etk->ntk", weights, experts))


def test_product_of_experts_against_the_numpy_formula():
    rng = np.random.default_rng(2)
    mats = rng.normal(size=(3, 6, 6))
    covs = mats @ mats.transpose(0, 2, 1) + np.eye(6)
    means = rng.normal(size=(3, 6))
    experts = ProMP(torch.tensor(means), torch.tensor(covs), 2, Basis.make(3))
    alpha = np.array([0.5, 0.3, 0.2])
    poe = product_of_experts(experts, activations=alpha, jitter=0.0)
    precision = sum(a * np.linalg.inv(c) for a, c in zip(alpha, covs))
    ref_mean = np.linalg.solve(precision, sum(a * np.linalg.inv(c) @ m for a, c, m in zip(alpha, covs, means)))
    np.testing.assert_allclose(poe.weight_mean.numpy(), ref_mean, rtol=1e-9)
    np.testing.assert_allclose(poe.weight_cov.numpy(), np.linalg.inv(precision), rtol=1e-9)
    same = ProMP(torch.tensor(np.stack([means[0]] * 3)), torch.tensor(np.stack([covs[0]] * 3)), 2, Basis.make(3))
    np.testing.assert_allclose(product_of_experts(same).weight_mean.numpy(), means[0], rtol=1e-6)


# --- data -----------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def bundled():
    return load_cleaning_data()


def test_bundled_data_is_small_and_laid_out_as_documented(bundled):
    from pchands_warp import load_manipulator

    assert default_data_path().stat().st_size < 1_000_000
    assert bundled.joint_names == list(load_manipulator("human_hand_right").joint_names)
    assert bundled.tasks == list(TASKS) and len(bundled) == 13 * 6 * 3
    assert set(FLEXION_JOINTS) < set(bundled.joint_names) and len(FLEXION_JOINTS) == 15
    assert all(np.all(np.diff(t) > 0) for t in bundled.time)
    reference = np.stack([CubicSpline((t - t[0]) / (t[-1] - t[0]), q)(np.linspace(0, 1, 40))
                          for t, q in zip(bundled.time, bundled.q)])
    np.testing.assert_allclose(bundled.resampled(40), reference, atol=1e-12)


def _tiny(n_segments=2):
    rng = np.random.default_rng(0)
    times = [np.linspace(0, 1.0 + 0.1 * i, 8 + i) for i in range(n_segments)]
    return CleaningData(["index_mcp", "index_pip"], ["bowl"] * n_segments, ["p1"] * n_segments,
                        np.arange(1, n_segments + 1), times, [rng.normal(size=(len(t), 2)) for t in times], "tiny")


def _write_csv(path, data, header=None):
    rows = [header or ",".join(["task", "participant", "segment", "time", *data.joint_names])]
    for i in range(len(data)):
        rows += [",".join([data.task[i], data.participant[i], str(data.segment[i]), *(f"{v:.17g}" for v in (t, *q))])
                 for t, q in zip(data.time[i], data.q[i])]
    path.write_text("\n".join(rows) + "\n")


def test_npz_csv_and_folders_round_trip(tmp_path):
    data = _tiny()
    data.save(tmp_path / "a.npz", dtype=np.float64)
    _write_csv(tmp_path / "b.csv", data)
    for loaded in (load_cleaning_data(tmp_path / "a.npz"), load_cleaning_data(tmp_path / "b.csv")):
        assert loaded.joint_names == data.joint_names and loaded.task == data.task
        np.testing.assert_allclose(np.concatenate(loaded.q), np.concatenate(data.q), rtol=1e-6)
        np.testing.assert_allclose(np.concatenate(loaded.time), np.concatenate(data.time), rtol=1e-6)
    both = load_cleaning_data(tmp_path)
    assert len(both) == 4 and both.digest() != data.digest()


@pytest.mark.parametrize("case, message", [
    ("missing", "missing field(s) q"),
    ("nan", "field 'q' of segment 1 (bowl, p1, 2) holds NaN"),
    ("time", "field 'time' of segment 0 (bowl, p1, 1) must be finite and increase strictly"),
    ("short", "has 3 samples, at least 4"),
    ("header", "header must be task,participant,segment,time"),
    ("number", "line 3: fields 'time' and the joint angles must be numbers"),
    ("pickle", "not a readable .npz without pickles"),
])
def test_bad_files_are_refused_naming_file_and_field(tmp_path, case, message):
    data = _tiny()
    path = tmp_path / ("bad.csv" if case in ("header", "number") else "bad.npz")
    if case == "missing":
        data.save(path)
        with np.load(path) as f:
            kept = {k: f[k] for k in f.files if k != "q"}
        np.savez(path, **kept)
    elif case == "pickle":
        np.savez(path, **{k: np.array([{"a": 1}], dtype=object) for k in
                          ("joint_names", "task", "participant", "segment", "offsets", "time", "q")})
    elif case in ("header", "number"):
        _write_csv(path, data, header="when,who" if case == "header" else None)
        if case == "number":
            lines = path.read_text().splitlines()
            lines[2] = lines[2].replace(lines[2].split(",")[4], "abc")
            path.write_text("\n".join(lines))
    else:
        if case == "nan":
            data.q[1][2, 0] = np.nan
        elif case == "time":
            data.time[0][3] = data.time[0][2]
        else:
            data.time[0], data.q[0] = data.time[0][:3], data.q[0][:3]
        data.save(path, dtype=np.float64)
    with pytest.raises(DataError, match="bad") as err:
        load_cleaning_data(path)
    assert message in str(err.value) and str(path) in str(err.value)


# --- the model and the paper's evaluations ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def model(bundled):
    return PrimitiveModel.fit(bundled)


def test_model_fits_the_library_and_round_trips_without_pickles(model, tmp_path):
    assert model.library == list(LIBRARY) and model.tasks == list(TASKS) and model.pca.n_components == 7
    assert model.promps.batch_shape == (13,)
    path = model.save(tmp_path / "m.pt")
    torch.load(path, weights_only=True)
    back = PrimitiveModel.load(path)
    np.testing.assert_array_equal(back.promps.weight_cov.numpy(), model.promps.weight_cov.numpy())
    np.testing.assert_allclose(back.joints(back.promp("bowl").mean(9)), model.joints(model.promp("bowl").mean(9)))
    assert back.meta["data_digest"] == model.meta["data_digest"]

    class Evil:
        def __reduce__(self):
            return (print, ("ran",))

    torch.save({"meta": "{}", "arrays": Evil()}, tmp_path / "evil.pt")
    with pytest.raises(ValueError, match="evil.pt: not a primitives model file"):
        PrimitiveModel.load(tmp_path / "evil.pt")


def test_a_flexion_model_keeps_the_digest_of_the_data_it_was_given(bundled):
    m15 = PrimitiveModel.fit(bundled, joints=FLEXION_JOINTS)
    assert m15.joint_names == list(FLEXION_JOINTS) and m15.pca.n_components == 5
    assert m15.meta["data_digest"] == bundled.digest()  # so `report` accepts the data it was fitted from


def test_joint_via_point_passes_through_in_joint_space(model):
    promp = model.promp("obstacle_two_fingers")
    j = model.joint_names.index("index_mcp")
    before = model.joints(promp.mean(np.array([0.5])))[0, j]
    after = model.condition_joints(promp, [(0.5, "index_mcp", before + 0.3)], std=1e-3)
    assert model.joints(after.mean(np.array([0.5])))[0, j] == pytest.approx(before + 0.3, abs=2e-3)
    with pytest.raises(ValueError, match="no joint 'index_mpc'"):
        model.condition_joints(promp, [(0.5, "index_mpc", 0.3)])


def test_the_seed_tables_on_the_bundled_data(bundled):
    from pchands_warp.primitives import evaluate

    assert evaluate.variance_curve(bundled, LIBRARY)["k90"] == 7  # the generator's documented counts
    assert evaluate.variance_curve(bundled, LIBRARY, FLEXION_JOINTS)["k90"] == 5
    rec = evaluate.reconstruction(bundled, LIBRARY, FLEXION_JOINTS)
    o = rec["overall"]
    assert o["empirical"] <= o["promp"] <= 1.01 * o["empirical"] and o["promp"] < o["pca_promp"]
    comp = evaluate.composition(bundled, LIBRARY, FLEXION_JOINTS)
    for row in comp["tasks"].values():  # the blend's candidates include every single expert
        assert row["blend"]["mse"] <= row["best_single"]["mse"] + 1e-3
    assert comp["tasks"]["obstacle_one_finger"]["best_single_expert"] == "obstacle_two_fingers"  # 0.9 of its mixture


# --- retargeting and the wipe replay ----------------------------------------------------------------------------------
TIP_OF = {"index": 7, "middle": 11, "ring": 15, "little": 19, "thumb": 3}


def test_shadow_retargeting_moves_every_fingertip_the_way_the_human_joint_does():
    from pchands_warp import fk, load_manipulator
    from pchands_warp.grasp.scripted import open_configuration
    from pchands_warp.primitives.retarget import HUMAN_JOINTS, retarget_matrix

    human, shadow = load_manipulator("human_hand_right"), load_manipulator("shadow_hand_right")
    r = retarget_matrix(shadow, HUMAN_JOINTS)
    base_h, base_s = open_configuration(human), open_configuration(shadow)
    base_h[human.joint_names.index("thumb_cmc")] = base_s[shadow.joint_names.index("r_01thumb1")] = 0.6  # rotation acts
    checked = 0
    for j, name in enumerate(HUMAN_JOINTS):
        delta = np.zeros(len(HUMAN_JOINTS))
        delta[j] = 0.15
        qh, qs = np.stack([base_h, base_h + delta]), np.stack([base_s, base_s + r @ delta])
        tip = TIP_OF[name.split("_")[0]]
        moved_h = np.diff(fk(human, qh.astype(np.float32), device="cpu").anchors[:, tip], axis=0)[0]
        moved_s = np.diff(fk(shadow, qs.astype(np.float32), device="cpu").anchors[:, tip], axis=0)[0]
        cosine = moved_h @ moved_s / (np.linalg.norm(moved_h) * np.linalg.norm(moved_s))
        assert cosine > 0.8, (name, cosine)
        checked += 1
    assert checked == 20
    assert np.allclose(retarget_matrix(human, HUMAN_JOINTS), np.eye(20))
    with pytest.raises(ValueError, match="no retargeting to 'allegro_hand_right'"):
        retarget_matrix(load_manipulator("allegro_hand_right"), HUMAN_JOINTS)


def test_simulate_drives_each_world_with_its_own_trajectory():
    import warnings

    from pchands_warp.sim.runner import simulate
    from pchands_warp.sim.stage import open_scene
    from pchands_warp.sim.trajectory import hold
    from pchands_warp.tasks.wipe import wipe_plan

    scene = open_scene(wipe_plan("shadow_hand_right")[0])
    m = scene.manipulator
    q0 = np.clip(np.zeros(m.dof), m.lower, m.upper)
    q1 = q0.copy()
    j = m.joint_names.index("r_06index1")
    q1[j] = 0.8
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        record = simulate(scene, [hold(m, scene.base0, q0, 0.2), hold(m, scene.base0, q1, 0.2)], worlds=2)
    final = record.arrays()["joint_q"][-1, :, j]
    assert abs(final[0]) < 0.05 and final[1] > 0.6
    with pytest.raises(ValueError, match="one trajectory or one per world"):
        simulate(scene, [hold(m, scene.base0, q0, 0.2)] * 3, worlds=2)


def test_cli_fit_report_and_a_shadow_wipe_that_presses_harder_at_the_via_phase(tmp_path, capsys):
    import json

    from pchands_warp.cli.main import main

    model = tmp_path / "model.pt"
    assert main(["primitives", "fit", "bundled", "--out", str(model)]) == 0
    assert "7 PCs" in capsys.readouterr().out
    assert main(["primitives", "report", str(model), "--out", str(tmp_path / "rep")]) == 0
    for name in ("report.md", "report.json", "variance.png", "error_vs_bases.png", "primitives.png", "composition.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 0
    assert "| 90 % | 7 | 5 | 7 | 5 |" in (tmp_path / "rep" / "report.md").read_text()
    task = "obstacle_two_fingers"
    loaded = PrimitiveModel.load(model)
    j = loaded.joint_names.index("index_mcp")
    nominal = loaded.joints(loaded.promp(task).mean(np.array([0.5])))[0, j]
    out = tmp_path / "wipe"
    assert main(["primitives", "wipe", str(model), "--task", task, "--via", f"0.5:index_mcp={nominal + 0.5:.3f}",
                 "--out", str(out)]) == 0
    runs = json.loads((out / "wipe.json").read_text())
    assert runs["nominal"]["manipulator"] == "shadow_hand_right"
    assert runs["nominal"]["contact_fraction"] >= 0.9 and runs["nominal"]["success_rate"] == 1.0
    at = {run: r["force_at_via_phases_n"]["0.5"]["r_index3"] for run, r in runs.items()}
    assert at["conditioned"] > at["nominal"] + 5.0, at
    assert (out / "force.png").stat().st_size > 0 and (out / "conditioned.usda").exists()
    capsys.readouterr()
    assert main(["primitives", "wipe", str(model), "--task", task, "--out", str(out)]) == 2
    assert "exists; pass --overwrite" in capsys.readouterr().err


def test_cli_refuses_careless_use_with_one_line(tmp_path, capsys, bundled):
    from pchands_warp.cli.main import main

    data = tmp_path / "data.npz"
    bundled.save(data)
    bad = load_cleaning_data(data)
    bad.q[4][1, 1] = np.nan
    bad.save(tmp_path / "nan.npz")
    cases = [(["fit", str(data), "--out", str(data), "--overwrite"], "data.npz: expected a .pt file name"),
             (["fit", str(data), "--out", str(tmp_path / "m.npz")], "m.npz: expected a .pt file name"),
             (["fit", str(tmp_path / "none.npz"), "--out", str(tmp_path / "m.pt")], "none.npz: no such file"),
             (["fit", str(tmp_path / "nan.npz"), "--out", str(tmp_path / "m.pt")], "nan.npz: field 'q' of segment 4"),
             (["report", str(data), "--out", str(tmp_path / "r")], "data.npz: not a primitives model file"),
             (["wipe", str(tmp_path / "m.pt"), "--task", "bowl", "--via", "half:index_mcp", "--out",
               str(tmp_path / "w")],
              "--via: half:index_mcp: expected PHASE:JOINT=VALUE")]
    for args, message in cases:
        assert main(["primitives", *args]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "m.pt").exists()


def test_profile_times_ours_against_movement_primitives(tmp_path, bundled):
    from pchands_warp.profiling.primitives import format_primitives_rows, profile_primitives

    tasks = (*LIBRARY, "bowl")  # a small library and one held-out task: the baseline's pinv per demo is slow
    keep = [i for i, (p, t) in enumerate(zip(bundled.participant, bundled.task)) if p in ("p01", "p02") and t in tasks]
    small = CleaningData(bundled.joint_names, [bundled.task[i] for i in keep], [bundled.participant[i] for i in keep],
                         bundled.segment[keep], [bundled.time[i] for i in keep], [bundled.q[i] for i in keep], "small")
    rows = list(profile_primitives(small.save(tmp_path / "small.npz"), repeats=2, device="cpu"))
    assert [r["seconds"] > 0 for r in rows] == [True] * 6
    assert all(r["vs"] > 1 for r in rows if "vs" in r)  # batched closed form beats per-demonstration pinv
    assert "speed-up" in "\n".join(format_primitives_rows(rows))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_follows_the_input_tensors_and_agrees_with_the_cpu():
    Y = torch.tensor(demos(n=10, seed=7))
    cpu, gpu = ProMP.fit(Y, n_basis=8), ProMP.fit(Y.cuda(), n_basis=8)
    assert gpu.weight_mean.is_cuda and gpu.mean(11).is_cuda
    np.testing.assert_allclose(gpu.mean(11).cpu().numpy(), cpu.mean(11).numpy(), atol=1e-10)
    via = torch.tensor([0.3, -0.2, 0.1])
    np.testing.assert_allclose(gpu.condition(0.4, via.cuda(), 1e-4).var(11).cpu().numpy(),
                               cpu.condition(0.4, via, 1e-4).var(11).numpy(), atol=1e-10)
    pca = PCA.fit(Y.reshape(-1, 3).cuda(), n_components=2)
    assert pca.encode(Y.cuda()).is_cuda
    w, _ = blend(cpu.mean(10)[None].repeat(2, 1, 1).cuda(), Y[:3, ::6].cuda())  # [2, 10, 3] experts, [3, 10, 3]
    assert w.is_cuda and torch.allclose(w.sum(-1), torch.ones(3, dtype=w.dtype, device=w.device))
