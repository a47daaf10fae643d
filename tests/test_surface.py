"""Surface ARAP and Laplacian smoothing against numpy references and finite differences."""

import numpy as np
import pytest
import trimesh
from numdiff import central_difference

from pchands_warp.physics import surface

RNG = np.random.default_rng(0)
MESH = trimesh.creation.icosphere(subdivisions=1, radius=0.05)


def neighbours(weighting):
    start, nbr, w = surface.edge_weights(MESH.vertices, MESH.faces, weighting)
    return [(nbr[start[i]:start[i + 1]], w[start[i]:start[i + 1]].astype(float)) for i in range(len(MESH.vertices))]


def ref_arap(rest, x, weighting):
    total = []
    for i, (nbr, w) in enumerate(neighbours(weighting)):
        e, er = x[i] - x[nbr], rest[i] - rest[nbr]
        u, _, vt = np.linalg.svd((w[:, None, None] * e[:, :, None] * er[:, None, :]).sum(0))
        if np.linalg.det(u @ vt) < 0:
            u[:, 2] *= -1
        r = u @ vt
        total.append(np.sum(w * np.sum((e - er @ r.T) ** 2, axis=1)))
    return np.array(total)


def ref_laplacian(rest, x, weighting):
    out = []
    for i, (nbr, w) in enumerate(neighbours(weighting)):
        d = (x[i] - w @ x[nbr] / w.sum()) - (rest[i] - w @ rest[nbr] / w.sum())
        out.append(d @ d)
    return np.array(out)


CASES = [(surface.surface_arap, ref_arap), (surface.laplacian_smoothing, ref_laplacian)]


@pytest.mark.parametrize("weighting", surface.WEIGHTINGS)
@pytest.mark.parametrize("fn, ref", CASES)
def test_energy_and_gradient_match_reference(fn, ref, weighting):
    x = MESH.vertices + RNG.normal(scale=0.004, size=MESH.vertices.shape)
    energy, grad = fn(MESH.vertices, MESH.faces, x, weighting)
    expected = ref(MESH.vertices, x, weighting)
    np.testing.assert_allclose(energy, expected, rtol=1e-3, atol=1e-4 * expected.max())
    moved = x.copy()
    want = central_difference(lambda: ref(MESH.vertices, moved, weighting).sum(), moved, 1e-7)
    np.testing.assert_allclose(grad, want, rtol=1e-2, atol=2e-3 * np.abs(want).max())


@pytest.mark.parametrize("fn, ref", CASES)
def test_zero_at_rest_and_rigid_motion(fn, ref):
    energy, grad = fn(MESH.vertices, MESH.faces, MESH.vertices)
    np.testing.assert_allclose(energy, 0.0, atol=1e-10)
    np.testing.assert_allclose(grad, 0.0, atol=1e-5)
    if fn is surface.surface_arap:
        c, s = np.cos(0.7), np.sin(0.7)
        rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        energy, _ = fn(MESH.vertices, MESH.faces, MESH.vertices @ rot.T + 0.1)
        np.testing.assert_allclose(energy, 0.0, atol=1e-9)


def test_cotangent_weights_of_a_quad():
    rest = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1.5, 0]], float)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    start, nbr, w = surface.edge_weights(rest, faces, "cotangent")
    diagonal = w[start[0]:start[1]][list(nbr[start[0]:start[1]]).index(2)]

    def cot(a, b, c):  # angle at a
        u, v = b - a, c - a
        return u @ v / np.linalg.norm(np.cross(u, v))

    np.testing.assert_allclose(diagonal, 0.5 * (cot(rest[1], rest[0], rest[2]) + cot(rest[3], rest[0], rest[2])),
                               rtol=1e-6)


def test_bad_inputs():
    with pytest.raises(ValueError, match="weighting"):
        surface.surface_arap(MESH.vertices, MESH.faces, MESH.vertices, "harmonic")
    with pytest.raises(ValueError, match="x: expected shape"):
        surface.laplacian_smoothing(MESH.vertices, MESH.faces, MESH.vertices[:3])
    with pytest.raises(ValueError, match="faces: indices must lie in"):
        surface.laplacian_smoothing(MESH.vertices, MESH.faces + 1000, MESH.vertices)
    with pytest.raises(ValueError, match="regulariser"):
        surface.SurfaceModel(MESH.vertices, MESH.faces).energy(MESH.vertices, "bending")
