"""Elasticity kernels against a plain numpy reference, float64 finite differences and invariances."""

import numpy as np
import pytest
import torch
from numdiff import central_difference

from pchands_warp.physics import elastic

RNG = np.random.default_rng(0)
CUBE = 0.02 * np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]], float)
CUBE_TETS = np.array([[0, 1, 3, 7], [0, 3, 2, 7], [0, 2, 6, 7], [0, 6, 4, 7], [0, 4, 5, 7], [0, 5, 1, 7]])
MU, LAM = elastic.lame_parameters(5e4, 0.45)


# ---- numpy reference (float64) -------------------------------------------------------------------

def deformation_gradients(rest, tets, x):
    def shape(p):
        return np.stack([p[tets[:, k]] - p[tets[:, 0]] for k in (1, 2, 3)], axis=-1)

    dm = shape(rest)
    return shape(x) @ np.linalg.inv(dm), np.abs(np.linalg.det(dm)) / 6


def polar_rotation(f):
    u, _, vt = np.linalg.svd(f)
    d = np.sign(np.linalg.det(u @ vt))
    u[..., :, 2] *= d[..., None]
    return u @ vt


def ref_energy(rest, tets, x, material):
    f, vol = deformation_gradients(rest, tets, x)
    if material == "arap":
        return vol * np.sum((f - polar_rotation(f)) ** 2, axis=(-1, -2))
    ic = np.sum(f * f, axis=(-1, -2))
    alpha = 1 + MU / LAM - MU / (4 * LAM)
    return vol * (MU / 2 * (ic - 3) + LAM / 2 * (np.linalg.det(f) - alpha) ** 2 - MU / 2 * np.log(ic + 1))


def fd_grad(fn, x, eps=1e-7):
    return central_difference(lambda: fn(x), x, eps)


def deformed(scale=0.15, inverted=False):
    x = CUBE + RNG.normal(scale=scale * 0.02, size=CUBE.shape)
    if inverted:
        x[7] = -x[7] * 0.5  # pushes the shared corner through: several tets invert
    return x


def energies(material, x):
    if material == "arap":
        return elastic.arap_volume(CUBE, CUBE_TETS, x)
    return elastic.neo_hookean(CUBE, CUBE_TETS, x, MU, LAM)


MATERIALS = ["neo_hookean", "arap"]


@pytest.mark.parametrize("material", MATERIALS)
@pytest.mark.parametrize("inverted", [False, True])
def test_energy_and_gradient_match_reference(material, inverted):
    x = deformed(inverted=inverted)
    f, _ = deformation_gradients(CUBE, CUBE_TETS, x)
    assert (np.linalg.det(f) < 0).any() == inverted
    energy, grad = energies(material, x)
    expected = ref_energy(CUBE, CUBE_TETS, x, material)
    np.testing.assert_allclose(energy, expected, rtol=2e-4, atol=1e-7 * np.abs(expected).max())
    want = fd_grad(lambda p: ref_energy(CUBE, CUBE_TETS, p, material).sum(), x.copy())
    np.testing.assert_allclose(grad, want, rtol=1e-3, atol=1e-4 * np.abs(want).max())


@pytest.mark.parametrize("material", MATERIALS)
def test_rest_state_is_stress_free(material):
    energy, grad = energies(material, CUBE)
    np.testing.assert_allclose(grad, 0.0, atol=1e-4 * (MU if material == "neo_hookean" else 1.0) * 1e-4)
    if material == "arap":
        np.testing.assert_allclose(energy, 0.0, atol=1e-12)


@pytest.mark.parametrize("material", MATERIALS)
def test_rigid_rotation_leaves_energy_unchanged(material):
    x = deformed()
    axis = RNG.normal(size=3)
    axis /= np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rot = np.eye(3) + np.sin(1.1) * k + (1 - np.cos(1.1)) * k @ k
    e0, _ = energies(material, x)
    e1, _ = energies(material, x @ rot.T + [0.3, -0.1, 0.2])
    np.testing.assert_allclose(e1, e0, rtol=1e-3, atol=1e-5 * np.abs(e0).max())


def kernel_grad(material, x):
    return energies(material, x)[1].astype(np.float64).ravel()


def hessian_blocks(material, x, project_spd=False):
    if material == "arap":
        return elastic.arap_volume_hessian(CUBE, CUBE_TETS, x, project_spd)
    return elastic.neo_hookean_hessian(CUBE, CUBE_TETS, x, MU, LAM, project_spd)


def assemble(blocks, n_vertices):
    h = np.zeros((3 * n_vertices, 3 * n_vertices))
    for t, tet in enumerate(CUBE_TETS):
        idx = np.concatenate([3 * v + np.arange(3) for v in tet])
        h[np.ix_(idx, idx)] += blocks[t]
    return h


@pytest.mark.parametrize("material", MATERIALS)
@pytest.mark.parametrize("case", ["general", "inverted", "nearly_flat"])
def test_hessian_matches_finite_differences_of_the_gradient(material, case):
    x = deformed(inverted=case == "inverted")
    if case == "nearly_flat":
        x[:, 2] *= 0.02  # squashes every tet towards a plane
    h = assemble(hessian_blocks(material, x), len(x))
    eps = 1e-6 * 0.02
    flat = x.ravel().copy()
    fd = np.zeros_like(h)
    for i in range(len(flat)):
        plus, minus = flat.copy(), flat.copy()
        plus[i] += eps
        minus[i] -= eps
        fd[:, i] = (grad64(material, plus.reshape(-1, 3)) - grad64(material, minus.reshape(-1, 3))) / (2 * eps)
    scale = np.abs(fd).max()
    np.testing.assert_allclose(h, fd, atol=2e-3 * scale)
    np.testing.assert_allclose(h, h.T, atol=1e-4 * scale)


def grad64(material, x):
    """float64 reference gradient (analytic stress, for a clean finite difference of it)."""
    f, vol = deformation_gradients(CUBE, CUBE_TETS, x)
    if material == "arap":
        p = 2 * (f - polar_rotation(f))
    else:
        ic = np.sum(f * f, axis=(-1, -2))[:, None, None]
        alpha = 1 + MU / LAM - MU / (4 * LAM)
        cof = np.stack([np.cross(f[..., 1], f[..., 2]), np.cross(f[..., 2], f[..., 0]), np.cross(f[..., 0], f[...,
                                                                                                              1])],
                                                                                                              axis=-1)
        p = MU * (1 - 1 / (ic + 1)) * f + LAM * (np.linalg.det(f)[:, None, None] - alpha) * cof
    dm = np.stack([CUBE[CUBE_TETS[:, k]] - CUBE[CUBE_TETS[:, 0]] for k in (1, 2, 3)], axis=-1)
    h = vol[:, None, None] * p @ np.swapaxes(np.linalg.inv(dm), -1, -2)
    g = np.zeros_like(x)
    for k in range(3):
        np.add.at(g, CUBE_TETS[:, k + 1], h[..., k])
        np.add.at(g, CUBE_TETS[:, 0], -h[..., k])
    return g.ravel()


def test_reference_gradient_is_the_energy_gradient():
    x = deformed()
    for material in MATERIALS:
        want = fd_grad(lambda p: ref_energy(CUBE, CUBE_TETS, p, material).sum(), x.copy())
        np.testing.assert_allclose(grad64(material, x).reshape(-1, 3), want, rtol=1e-5, atol=1e-6 * np.abs(want).max())


@pytest.mark.parametrize("material", MATERIALS)
def test_spd_projection(material):
    x = deformed(inverted=True)
    raw = hessian_blocks(material, x)
    projected = hessian_blocks(material, x, project_spd=True)
    assert np.linalg.eigvalsh(raw).min() < 0
    values = np.linalg.eigvalsh(projected)
    assert values.min() > -1e-6 * np.abs(values).max()
    spd = np.linalg.eigvalsh(raw).min(axis=1) >= 0
    np.testing.assert_allclose(projected[spd], raw[spd], atol=1e-4 * np.abs(raw).max())


def test_torch_energy_backward():
    x = torch.tensor(deformed(), requires_grad=True)
    weights = torch.tensor(RNG.normal(size=len(CUBE_TETS)))
    energy, grad = elastic.neo_hookean(CUBE, CUBE_TETS, x, MU, LAM)
    (weights * energy).sum().backward()
    want = fd_grad(lambda p: float(weights.numpy() @ ref_energy(CUBE, CUBE_TETS, p, "neo_hookean")),
                   x.detach().numpy().copy())
    np.testing.assert_allclose(x.grad.numpy(), want, rtol=1e-3, atol=1e-4 * np.abs(want).max())
    assert grad.shape == (8, 3) and not grad.requires_grad


def test_per_tet_parameters_and_lame():
    mu, lam = elastic.lame_parameters(1e5, 0.3)
    np.testing.assert_allclose([mu, lam], [1e5 / 2.6, 1e5 * 0.3 / (1.3 * 0.4)])
    x = deformed()
    per_tet, _ = elastic.neo_hookean(CUBE, CUBE_TETS, x, np.full(6, mu), np.full(6, lam))
    scalar, _ = elastic.neo_hookean(CUBE, CUBE_TETS, x, mu, lam)
    np.testing.assert_allclose(per_tet, scalar)
    with pytest.raises(ValueError, match="poisson"):
        elastic.lame_parameters(1e5, 0.5)


def test_bad_and_empty_inputs():
    with pytest.raises(ValueError, match="tets: indices must lie"):
        elastic.arap_volume(CUBE, CUBE_TETS + 8, CUBE)
    with pytest.raises(ValueError, match="zero volume"):
        elastic.arap_volume(CUBE, np.array([[0, 1, 2, 3]]), CUBE)
    with pytest.raises(ValueError, match=r"x: expected shape \[8, 3\]"):
        elastic.arap_volume(CUBE, CUBE_TETS, CUBE[:4])
    with pytest.raises(ValueError, match="x: contains NaN"):
        elastic.arap_volume(CUBE, CUBE_TETS, np.full((8, 3), np.nan))
    energy, grad = elastic.arap_volume(CUBE, np.zeros((0, 4), int), CUBE)
    assert energy.shape == (0,) and grad.shape == (8, 3) and not grad.any()
