"""Volume-rendering kernels against a plain numpy reference, float64 finite differences and closed forms."""

import numpy as np
import pytest
import torch
import warp as wp
from numdiff import central_difference

from pchands_warp import render

RNG = np.random.default_rng(0)


# ---- numpy reference (float64) -------------------------------------------------------------------

def ref_weights(values, delta, offsets, alpha=False, min_t=0.0):
    w, t = np.zeros(len(values)), np.zeros(len(values))
    for a, b in zip(offsets[:-1], offsets[1:]):
        opacity = np.clip(values[a:b], 0, 1) if alpha else 1 - np.exp(-np.maximum(values[a:b], 0) * delta[a:b])
        trans = np.concatenate([[1.0], np.cumprod(1 - opacity)[:-1]])
        t[a:b] = trans
        w[a:b] = np.where(trans < min_t, 0.0, trans * opacity)
    return w, t


def ref_composite(w, v, offsets):
    return np.array([(w[a:b, None] * v[a:b]).sum(0) for a, b in zip(offsets[:-1], offsets[1:])]).reshape(-1, v.shape[1])


def ref_two_fields(sa, ca, sb, cb, d, offsets, mode):
    out = []
    for a, b in zip(offsets[:-1], offsets[1:]):
        s = slice(a, b)
        trans = np.exp(-np.concatenate([[0.0], np.cumsum((sa[s] + sb[s]) * d[s])[:-1]]))
        if mode == "additive":
            opacity_a, opacity_b = 1 - np.exp(-sa[s] * d[s]), 1 - np.exp(-sb[s] * d[s])
            c = trans[:, None] * (opacity_a[:, None] * ca[s] + opacity_b[:, None] * cb[s])
        else:
            total = sa[s] + sb[s]
            w = trans * (1 - np.exp(-total * d[s]))
            c = (w / np.where(total > 0, total, 1))[:, None] * (sa[s][:, None] * ca[s] + sb[s][:, None] * cb[s])
        out.append(c.sum(0))
    return np.array(out)


def ref_penalty(w, t, offsets, kind, distance, scale=1.0):
    psi = np.maximum(1 - t / distance, 0) if kind == "near" else np.where(t > distance,
                                                                          np.exp((t - distance) / scale) - 1, 0)
    return np.array([(w[a:b] * psi[a:b]).sum() for a, b in zip(offsets[:-1], offsets[1:])])


def packed_rays(lengths):
    offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)
    n = offsets[-1]
    return offsets, RNG.uniform(0.1, 3.0, n), RNG.uniform(0.05, 0.5, n)


LENGTHS = [5, 0, 1, 8, 3]


# ---- values ----------------------------------------------------------------------------------------

def test_dense_matches_reference():
    sigma, delta = RNG.uniform(0, 4, (6, 9)), RNG.uniform(0.01, 0.3, (6, 9))
    w, t = render.volume_weights(sigma, delta)
    rw, rt = ref_weights(sigma.ravel(), delta.ravel(), np.arange(7) * 9)
    np.testing.assert_allclose(w, rw.reshape(6, 9), atol=1e-6)
    np.testing.assert_allclose(t, rt.reshape(6, 9), atol=1e-6)


def test_dense_layout_offsets_are_written_on_the_device():
    for rays, samples in [(0, 7), (1, 1), (6, 9), (1000, 64)]:
        layout = render.RayLayout.dense(rays, samples, "cpu")
        np.testing.assert_array_equal(layout.offsets.numpy(), np.arange(rays + 1) * samples)
        assert (layout.count, layout.n, layout.dense_shape) == (rays, rays * samples, (rays, samples))
        np.testing.assert_array_equal(layout.sample_ray.numpy(), np.repeat(np.arange(rays), samples))
    with pytest.raises(ValueError, match=r"2\^31"):
        render.RayLayout.dense(2 ** 16, 2 ** 15, "cpu")


def test_packed_matches_reference_and_dense():
    offsets, sigma, delta = packed_rays(LENGTHS)
    w, t = render.volume_weights(sigma, delta, offsets)
    rw, rt = ref_weights(sigma, delta, offsets)
    np.testing.assert_allclose(w, rw, atol=1e-6)
    np.testing.assert_allclose(t, rt, atol=1e-6)
    dense_w, _ = render.volume_weights(sigma[:5].reshape(1, 5), delta[:5].reshape(1, 5))
    np.testing.assert_array_equal(dense_w[0], w[:5])


def test_zero_and_huge_density():
    w, t = render.volume_weights(np.zeros((2, 4)), np.full((2, 4), 0.1))
    np.testing.assert_array_equal(w, 0.0)
    np.testing.assert_array_equal(t, 1.0)
    w, t = render.volume_weights(np.full((1, 4), 1e6), np.full((1, 4), 0.1))
    np.testing.assert_allclose(w, [[1, 0, 0, 0]], atol=1e-7)
    np.testing.assert_allclose(t, [[1, 0, 0, 0]], atol=1e-7)


def test_empty_and_one_sample_rays():
    w, t = render.volume_weights(np.array([2.0]), np.array([0.5]), np.array([0, 0, 1, 1]))
    np.testing.assert_allclose(w, [1 - np.exp(-1.0)], atol=1e-7)
    assert render.composite(w, np.ones((1, 3)), np.array([0, 0, 1, 1])).shape == (3, 3)
    w, t = render.volume_weights(np.zeros(0), np.zeros(0), np.array([0]))
    assert w.shape == (0,) and render.composite(w, np.zeros((0, 2)), np.array([0])).shape == (0, 2)


def test_negative_density_clamps_and_nan_raises():
    sigma, delta = np.array([[-1.0, 2.0, -0.5]]), np.full((1, 3), 0.2)
    np.testing.assert_array_equal(render.volume_weights(sigma, delta)[0], render.volume_weights(np.maximum(sigma, 0),
                                                                                                delta)[0])
    with pytest.raises(ValueError, match="sigma: contains NaN"):
        render.volume_weights(np.array([[np.nan, 1.0]]), np.ones((1, 2)))
    with pytest.raises(ValueError, match="sigma: contains NaN"):
        render.volume_weights(torch.tensor([[np.nan, 1.0]], requires_grad=True), torch.ones(1, 2))


def test_bad_layouts_name_the_array():
    with pytest.raises(ValueError, match=r"delta: expected shape \[2, 3\]"):
        render.volume_weights(np.ones((2, 3)), np.ones((2, 4)))
    with pytest.raises(ValueError, match="offsets: expected"):
        render.volume_weights(np.ones(4), np.ones(4), np.array([0, 3]))
    with pytest.raises(ValueError, match=r"values: expected shape \[2, 3, 'C'\]"):
        render.composite(np.ones((2, 3)), np.ones((2, 3)))
    with pytest.raises(ValueError, match="delta: required unless alpha=True"):
        render.volume_weights(np.ones((2, 3)), None)
    with pytest.raises(ValueError, match="mix array kinds"):
        render.volume_weights(np.ones((1, 2)), torch.ones(1, 2))


def test_alpha_path_and_splats_match_reference():
    offsets, _, _ = packed_rays(LENGTHS)
    alpha = RNG.uniform(0, 1, offsets[-1])
    w, t = render.volume_weights(alpha, None, offsets, alpha=True)
    rw, rt = ref_weights(alpha, None, offsets, alpha=True)
    np.testing.assert_allclose(w, rw, atol=1e-6)
    colors = RNG.random((offsets[-1], 3))
    expected = []
    for a, b in zip(offsets[:-1], offsets[1:]):
        c, keep = np.zeros(3), 1.0
        for i in range(a, b):  # eq. 2.11 written out
            c += colors[i] * alpha[i] * keep
            keep *= 1 - alpha[i]
        expected.append(c)
    np.testing.assert_allclose(render.splat_composite(alpha, colors, offsets), expected, atol=1e-6)


def test_early_termination():
    sigma, delta = np.full((2, 20), 3.0), np.full((2, 20), 0.2)
    w, t = render.volume_weights(sigma, delta, min_transmittance=1e-2)
    rw, _ = ref_weights(sigma.ravel(), delta.ravel(), np.arange(3) * 20, min_t=1e-2)
    np.testing.assert_allclose(w.ravel(), rw, atol=1e-7)
    assert np.all(w[:, 8:] == 0) and np.all(w[:, :7] > 0)


def test_composite_colour_and_depth():
    offsets, sigma, delta = packed_rays(LENGTHS)
    w, _ = render.volume_weights(sigma, delta, offsets)
    values = np.concatenate([RNG.random((len(sigma), 3)), np.cumsum(delta)[:, None]], axis=1)
    np.testing.assert_allclose(render.composite(w, values, offsets), ref_composite(w.astype(float), values, offsets),
                               atol=1e-6)


@pytest.mark.parametrize("mode", ["additive", "mixture"])
def test_two_fields_match_reference(mode):
    offsets, sa, d = packed_rays(LENGTHS)
    sb = RNG.uniform(0, 2, len(sa))
    sb[::3] = 0.0
    ca, cb = RNG.random((len(sa), 3)), RNG.random((len(sa), 3))
    out = render.composite_two_fields(sa, ca, sb, cb, d, offsets, mode=mode)
    np.testing.assert_allclose(out, ref_two_fields(sa, ca, sb, cb, d, offsets, mode), atol=1e-6)


def test_two_fields_with_one_empty_field_is_plain_rendering():
    sigma, delta, color = RNG.uniform(0, 3, (4, 7)), np.full((4, 7), 0.1), RNG.random((4, 7, 3))
    w, _ = render.volume_weights(sigma, delta)
    for mode in ("additive", "mixture"):
        out = render.composite_two_fields(sigma, color, np.zeros((4, 7)), np.zeros((4, 7, 3)), delta, mode=mode)
        np.testing.assert_allclose(out, render.composite(w, color), atol=1e-6)


def test_penalties_match_reference():
    offsets, sigma, delta = packed_rays(LENGTHS)
    t = np.concatenate([np.cumsum(delta[a:b]) for a, b in zip(offsets[:-1], offsets[1:])])
    w, _ = render.volume_weights(sigma, delta, offsets)
    np.testing.assert_allclose(render.near_field_penalty(w, t, 0.6, offsets), ref_penalty(w, t, offsets, "near", 0.6),
                               atol=1e-6)
    np.testing.assert_allclose(render.far_background_penalty(w, t, 0.8, 0.3, offsets),
                               ref_penalty(w, t, offsets, "far", 0.8, 0.3), atol=1e-6)
    with pytest.raises(ValueError, match="positive"):
        render.near_field_penalty(w, t, 0.0, offsets)


# ---- gradients: torch autograd of the float32 kernels vs float64 central differences -------------

def finite_difference(loss, arrays, eps=1e-6):
    return [central_difference(loss, a, eps) for a in arrays]


def torch_grads(fn, arrays):
    tensors = [torch.tensor(a, dtype=torch.float32, requires_grad=True) for a in arrays]
    fn(*tensors).backward()
    return [t.grad.numpy() for t in tensors]


@pytest.mark.parametrize("min_t", [0.0, 0.3])
def test_weight_gradients(min_t):
    offsets, sigma, delta = packed_rays(LENGTHS)
    sigma[1] = -0.5  # a clamped density: zero gradient
    gw, gt = RNG.normal(size=len(sigma)), RNG.normal(size=len(sigma))

    def loss():
        w, t = ref_weights(sigma, delta, offsets, min_t=min_t)
        return (gw * w).sum() + (gt * t).sum()

    expected = finite_difference(loss, [sigma, delta])

    def fn(s, d):
        w, t = render.volume_weights(s, d, torch.tensor(offsets), min_transmittance=min_t)
        return (torch.tensor(gw, dtype=torch.float32) * w).sum() + (torch.tensor(gt, dtype=torch.float32) * t).sum()

    for got, want in zip(torch_grads(fn, [sigma, delta]), expected):
        np.testing.assert_allclose(got, want, atol=2e-4, rtol=1e-3)


def test_alpha_gradients():
    offsets, _, _ = packed_rays(LENGTHS)
    alpha = RNG.uniform(0.05, 0.9, offsets[-1])
    colors = RNG.random((len(alpha), 3))
    expected = finite_difference(lambda: ref_composite(ref_weights(alpha, None, offsets, alpha=True)[0], colors,
                                                       offsets).sum(),
                                 [alpha, colors])
    got = torch_grads(lambda a, c: render.splat_composite(a, c, torch.tensor(offsets)).sum(), [alpha, colors])
    for g, e in zip(got, expected):
        np.testing.assert_allclose(g, e, atol=2e-4, rtol=1e-3)


def test_composite_gradients():
    offsets, sigma, _ = packed_rays(LENGTHS)
    w, v = RNG.random(len(sigma)), RNG.random((len(sigma), 2))
    g = RNG.normal(size=(len(LENGTHS), 2))
    expected = finite_difference(lambda: (g * ref_composite(w, v, offsets)).sum(), [w, v])
    weight = torch.tensor(g, dtype=torch.float32)
    got = torch_grads(lambda a, b: (weight * render.composite(a, b, torch.tensor(offsets))).sum(), [w, v])
    for x, e in zip(got, expected):
        np.testing.assert_allclose(x, e, atol=1e-4)


@pytest.mark.parametrize("mode", ["additive", "mixture"])
def test_two_field_gradients(mode):
    offsets, sa, d = packed_rays([4, 1, 3])
    sb = RNG.uniform(0.1, 2, len(sa))
    ca, cb = RNG.random((len(sa), 3)), RNG.random((len(sa), 3))
    arrays = [sa, ca, sb, cb, d]
    expected = finite_difference(lambda: ref_two_fields(*arrays, offsets, mode).sum(), arrays)
    got = torch_grads(lambda *t: render.composite_two_fields(*t, torch.tensor(offsets), mode=mode).sum(), arrays)
    for x, e in zip(got, expected):
        np.testing.assert_allclose(x, e, atol=2e-4, rtol=1e-3)


def test_penalty_gradients_across_switch_points():
    offsets = np.array([0, 6])
    w = RNG.random(6)
    t = np.array([0.1, 0.3, 0.55, 0.65, 0.9, 1.2])  # both sides of near = 0.6 and far = 0.8
    for kind, fn in (("near", lambda a, b: render.near_field_penalty(a, b, 0.6, torch.tensor(offsets)).sum()),
                     ("far", lambda a, b: render.far_background_penalty(a, b, 0.8, 0.25, torch.tensor(offsets)).sum())):
        args = (0.6,) if kind == "near" else (0.8, 0.25)
        expected = finite_difference(lambda: ref_penalty(w, t, offsets, kind, *args).sum(), [w, t])
        for x, e in zip(torch_grads(fn, [w, t]), expected):
            np.testing.assert_allclose(x, e, atol=2e-4, rtol=1e-3)


def test_gradient_with_respect_to_sigma_alone():
    sigma, delta = RNG.uniform(0.1, 2, (4, 6)), np.full((4, 6), 0.2)
    expected = finite_difference(lambda: ref_weights(sigma.ravel(), delta.ravel(), np.arange(5) * 6)[0].sum(),
                                 [sigma])[0]
    s = torch.tensor(sigma, dtype=torch.float32, requires_grad=True)
    render.volume_weights(s, torch.tensor(delta, dtype=torch.float32))[0].sum().backward()
    np.testing.assert_allclose(s.grad.numpy(), expected, atol=2e-4)


def test_warp_tape_gradient():
    sigma_np, delta_np = RNG.uniform(0.1, 2, (3, 5)), np.full((3, 5), 0.2)
    sigma = wp.array(sigma_np.astype(np.float32), dtype=wp.float32, requires_grad=True)
    delta = wp.array(delta_np.astype(np.float32), dtype=wp.float32, requires_grad=True)
    tape = wp.Tape()
    w, _ = render.volume_weights(sigma, delta, tape=tape)
    tape.backward(grads={w: wp.array(np.ones((3, 5), np.float32), dtype=wp.float32)})
    expected = finite_difference(lambda: ref_weights(sigma_np.ravel(), delta_np.ravel(), np.arange(4) * 5)[0].sum(),
                                 [sigma_np])[0]
    np.testing.assert_allclose(sigma.grad.numpy(), expected, atol=2e-4)


# ---- end to end: a sphere of constant density seen from several cameras ------------------------

def sphere_closed_form(origins, dirs, radius, sigma0):
    """Opacity and expected depth of rays through a constant-density sphere at the origin."""
    b = np.sum(origins * dirs, axis=1)
    disc = b * b - (np.sum(origins * origins, axis=1) - radius ** 2)
    hit = disc > 0
    t_in = -b - np.sqrt(np.maximum(disc, 0))
    length = np.where(hit, 2 * np.sqrt(np.maximum(disc, 0)), 0.0)
    opacity = 1 - np.exp(-sigma0 * length)
    depth = np.where(hit, t_in * opacity + (opacity / sigma0 - length * np.exp(-sigma0 * length)), 0.0)
    return opacity, depth


@pytest.mark.parametrize("camera", [[0, 0, 3.0], [2.0, 1.0, -1.5], [-1.2, -2.5, 0.4]])
def test_sphere_render_matches_closed_form(camera):
    radius, sigma0, near, far, samples = 0.8, 4.0, 0.5, 6.0, 2048
    origin = np.asarray(camera, dtype=float)
    forward = -origin / np.linalg.norm(origin)
    right = np.cross(forward, [0.3, 0.1, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    u, v = np.meshgrid(np.linspace(-0.35, 0.35, 12), np.linspace(-0.35, 0.35, 12))
    dirs = forward + u.reshape(-1, 1) * right + v.reshape(-1, 1) * up
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    origins = np.broadcast_to(origin, dirs.shape)
    edges = np.linspace(near, far, samples + 1)
    mids = 0.5 * (edges[:-1] + edges[1:])
    points = origins[:, None] + dirs[:, None] * mids[None, :, None]
    sigma = np.where(np.linalg.norm(points, axis=-1) < radius, sigma0, 0.0)
    delta = np.broadcast_to(np.diff(edges), sigma.shape)
    w, _ = render.volume_weights(sigma, delta)
    image = render.composite(w, np.broadcast_to(mids[None, :, None], sigma.shape + (1,)))
    opacity, depth = sphere_closed_form(origins, dirs, radius, sigma0)
    assert opacity.max() > 0.9 and (opacity == 0).any()
    np.testing.assert_allclose(w.sum(axis=1), opacity, atol=1e-2)
    np.testing.assert_allclose(image[:, 0], depth, atol=1e-2)


# ---- mesh extraction ------------------------------------------------------------------------------

def blob_grid(n=40):
    x = np.linspace(-1, 1, n)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    sphere = 50.0 / (1 + np.exp((np.sqrt(X ** 2 + Y ** 2 + Z ** 2) - 0.5) / 0.03))
    floater = 50.0 / (1 + np.exp((np.sqrt((X - 0.8) ** 2 + Y ** 2 + Z ** 2) - 0.1) / 0.03))
    colors = np.stack([np.ones_like(X), (Z + 1) / 2, (X + 1) / 2], axis=-1)
    return sphere + floater, colors


def test_mesh_extraction_keeps_the_largest_component_with_proximity_colours():
    density, colors = blob_grid()
    mesh = render.extract_mesh(density, 25.0, [-1, -1, -1], [1, 1, 1], colors=colors)
    radii = np.linalg.norm(mesh.vertices, axis=1)
    assert mesh.is_watertight and mesh.volume > 0
    np.testing.assert_allclose(radii, 0.5, atol=0.02)  # the floater at x = 0.8 is gone
    assert np.all(np.sum(mesh.vertex_normals * mesh.vertices, axis=1) > 0)
    c = mesh.visual.vertex_colors[:, :3] / 255.0
    np.testing.assert_allclose(c[:, 0], 1.0, atol=1 / 255)
    np.testing.assert_allclose(c[:, 1], (mesh.vertices[:, 2] + 1) / 2, atol=0.02)
    everything = render.extract_mesh(density, 25.0, [-1, -1, -1], [1, 1, 1], largest_component=False)
    assert len(everything.split(only_watertight=False)) == 2


def test_mesh_extraction_errors_and_empty_field():
    assert len(render.extract_mesh(np.zeros((5, 5, 5)), 1.0, [0, 0, 0], [1, 1, 1]).faces) == 0
    with pytest.raises(ValueError, match="density: expected"):
        render.extract_mesh(np.zeros((5, 5)), 1.0, [0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="colors: expected"):
        density, _ = blob_grid(20)
        render.extract_mesh(density, 25.0, [-1] * 3, [1] * 3, colors=np.zeros((20, 20, 3)))


# ---- every weight method (per ray, per ray in blocks) and compositing method ---------------------------------

METHODS = list(render.volume.COMPOSITE_METHODS)
WEIGHT_METHODS = list(render.volume.WEIGHT_METHODS)
LONG_RAY = 2 * render.volume.RAY_BLOCK + 22  # three chunks of the tiled kernels


@pytest.mark.parametrize("method", WEIGHT_METHODS)
@pytest.mark.parametrize("min_t", [0.0, 0.3])
def test_weight_methods_match_reference_on_packed_rays_with_empty_ones(method, min_t):
    offsets, sigma, delta = packed_rays([5, 0, 1, 8, 0, 3, 40, LONG_RAY])
    sigma[[2, 7]] = [0.0, 25.0]  # a zero and a saturating density
    w, t = render.volume_weights(sigma, delta, offsets, min_transmittance=min_t, method=method)
    rw, rt = ref_weights(sigma, delta, offsets, min_t=min_t)
    np.testing.assert_allclose(w, rw, atol=1e-6)
    np.testing.assert_allclose(t, rt, atol=1e-6)
    alpha = RNG.uniform(0.0, 1.0, offsets[-1])
    alpha[3] = 1.0  # fully opaque: everything behind it on its ray is hidden
    wa, ta = render.volume_weights(alpha, None, offsets, alpha=True, min_transmittance=min_t, method=method)
    rwa, rta = ref_weights(alpha, None, offsets, alpha=True, min_t=min_t)
    np.testing.assert_allclose(wa, rwa, atol=1e-6)
    np.testing.assert_allclose(ta, rta, atol=1e-6)


@pytest.mark.parametrize("method", WEIGHT_METHODS)
@pytest.mark.parametrize("min_t", [0.0, 0.3])
def test_weight_method_gradients_match_finite_differences(method, min_t):
    offsets, sigma, delta = packed_rays([5, 0, 1, 8, 3, LONG_RAY])
    sigma[1] = -0.5  # a clamped density: zero gradient
    gw, gt = RNG.normal(size=len(sigma)), RNG.normal(size=len(sigma))

    def loss():
        w, t = ref_weights(sigma, delta, offsets, min_t=min_t)
        return (gw * w).sum() + (gt * t).sum()

    expected = finite_difference(loss, [sigma, delta])

    def fn(s, d):
        w, t = render.volume_weights(s, d, torch.tensor(offsets), min_transmittance=min_t, method=method)
        return (torch.tensor(gw, dtype=torch.float32) * w).sum() + (torch.tensor(gt, dtype=torch.float32) * t).sum()

    for got, want in zip(torch_grads(fn, [sigma, delta]), expected):
        np.testing.assert_allclose(got, want, atol=2e-4, rtol=1e-3)
    alpha = RNG.uniform(0.05, 0.9, offsets[-1])
    expected = finite_difference(lambda: (gw * ref_weights(alpha, None, offsets, alpha=True, min_t=min_t)[0]).sum()
                                 + (gt * ref_weights(alpha, None, offsets, alpha=True, min_t=min_t)[1]).sum(), [alpha])

    def fa(a):
        w, t = render.volume_weights(a, None, torch.tensor(offsets), alpha=True, min_transmittance=min_t, method=method)
        return (torch.tensor(gw, dtype=torch.float32) * w).sum() + (torch.tensor(gt, dtype=torch.float32) * t).sum()

    np.testing.assert_allclose(torch_grads(fa, [alpha])[0], expected[0], atol=2e-4, rtol=1e-3)


@pytest.mark.parametrize("method", WEIGHT_METHODS)
def test_a_density_of_exactly_zero_still_learns(method):
    """d w / d sigma at sigma = 0 is the one-sided derivative of the formula (delta times the downstream terms),
    as a torch reference gives: a density grid initialised at zero must receive gradients."""
    delta = torch.full((3, 6), 0.1)
    sigma = torch.zeros((3, 6), requires_grad=True)
    gw = torch.tensor(RNG.normal(size=(3, 6)), dtype=torch.float32)
    (gw * render.volume_weights(sigma, delta, method=method)[0]).sum().backward()
    reference = torch.zeros((3, 6), requires_grad=True)
    tau = reference * delta
    w = torch.exp(-(torch.cumsum(tau, dim=1) - tau)) * (1.0 - torch.exp(-tau))
    (gw * w).sum().backward()
    assert sigma.grad.abs().min() > 0
    np.testing.assert_allclose(sigma.grad.numpy(), reference.grad.numpy(), atol=1e-6)


@pytest.mark.parametrize("method", METHODS)
def test_composite_methods_match_reference_with_gradients(method):
    offsets, _, _ = packed_rays([5, 0, 1, 8, 3])
    w, v = RNG.random(offsets[-1]), RNG.random((offsets[-1], 3))
    np.testing.assert_allclose(render.composite(w, v, offsets, method=method), ref_composite(w, v, offsets), atol=1e-6)
    g = RNG.normal(size=(len(offsets) - 1, 3))
    expected = finite_difference(lambda: (g * ref_composite(w, v, offsets)).sum(), [w, v])
    weight = torch.tensor(g, dtype=torch.float32)
    got = torch_grads(lambda a, b: (weight * render.composite(a, b, torch.tensor(offsets), method=method)).sum(),
                      [w, v])
    for x, e in zip(got, expected):
        np.testing.assert_allclose(x, e, atol=1e-4)


def test_per_ray_outputs_of_a_launch_split_over_cores():
    lengths = RNG.integers(1, 4, 9000)  # enough rays for a CPU launch to be split over the cores
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    w, v = RNG.random(offsets[-1]), RNG.random((offsets[-1], 2))
    np.testing.assert_allclose(render.composite(w, v, offsets), ref_composite(w, v, offsets), atol=1e-5)
    t = RNG.uniform(0.0, 2.0, offsets[-1])
    np.testing.assert_allclose(render.near_field_penalty(w, t, 0.6, offsets), ref_penalty(w, t, offsets, "near", 0.6),
                               atol=1e-5)


def ref_distortion(w, t, delta, offsets):
    """Mip-NeRF 360 eq. 15 by its double sum."""
    out = []
    for a, b in zip(offsets[:-1], offsets[1:]):
        wi, ti = w[a:b], t[a:b]
        out.append((wi[:, None] * wi[None] * np.abs(ti[:, None] - ti[None])).sum() + (wi ** 2 * delta[a:b]).sum() / 3)
    return np.array(out)


def test_distortion_matches_its_double_sum_with_empty_and_one_sample_rays_and_gradients():
    offsets = np.array([0, 5, 5, 6, 11])  # an empty ray and a one-sample ray among them
    w = RNG.random(11)
    delta = RNG.uniform(0.05, 0.2, 11)
    t = np.concatenate([np.cumsum(delta[a:b]) for a, b in zip(offsets[:-1], offsets[1:])])
    layout = render.RayLayout.packed(offsets.astype(np.int32), 11, "cpu")

    def distortion(a, b):
        return render.distortion_penalty(a, b, torch.tensor(delta), layout)

    np.testing.assert_allclose(distortion(torch.tensor(w), torch.tensor(t)).numpy(),
                               ref_distortion(w, t, delta, offsets), rtol=1e-10, atol=1e-12)
    assert distortion(torch.tensor(w), torch.tensor(t))[1] == 0.0  # the empty ray
    expected = [central_difference(lambda: ref_distortion(w, t, delta, offsets).sum(), x) for x in (w, t)]
    for x, e in zip(torch_grads(lambda a, b: distortion(a, b).sum(), [w, t]), expected):
        np.testing.assert_allclose(x, e, atol=1e-6, rtol=1e-6)
    # one short interval (a surface) costs less than the same weight spread along the ray (fog)
    surface = np.array([0, 0, 0.9, 0, 0]) + 1e-9
    fog = np.full(5, 0.18)
    one = render.RayLayout.packed(np.array([0, 5], np.int32), 5, "cpu")
    ts, ds = torch.tensor(t[:5]), torch.tensor(delta[:5])
    assert render.distortion_penalty(torch.tensor(surface), ts, ds, one) < \
        render.distortion_penalty(torch.tensor(fog), ts, ds, one)


def test_opacity_entropy_is_zero_for_clear_and_opaque_rays():
    values = render.opacity_entropy(torch.tensor([0.0, 0.5, 1.0, 0.2], dtype=torch.float64)).numpy()
    np.testing.assert_allclose(values[[0, 2]], 0.0, atol=2e-3)
    np.testing.assert_allclose(values[1], np.log(2.0))
    np.testing.assert_allclose(values[3], -(0.2 * np.log(0.2) + 0.8 * np.log(0.8)))
