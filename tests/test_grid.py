"""Trilinear grid sampling against a numpy reference and float64 finite differences; boundaries; bad input."""

import numpy as np
import pytest
import torch
import warp as wp
from numdiff import central_difference

from pchands_warp.render import sample_grid

RNG = np.random.default_rng(0)
LOWER, UPPER = np.array([-1.0, 0.0, 0.5]), np.array([1.0, 2.0, 1.5])


def ref_sample(grid, points, lower=LOWER, upper=UPPER):
    """Trilinear interpolation of node values, points clamped into the box (float64)."""
    nodes = np.array(grid.shape[:3])
    x = np.clip((points - lower) / ((upper - lower) / (nodes - 1)), 0, nodes - 1)
    i = np.minimum(np.floor(x).astype(int), nodes - 2)
    f = x - i
    out = np.zeros((len(points), grid.shape[3]))
    for corner in np.ndindex(2, 2, 2):
        w = np.prod([f[:, a] if corner[a] else 1 - f[:, a] for a in range(3)], axis=0)
        out += w[:, None] * grid[i[:, 0] + corner[0], i[:, 1] + corner[1], i[:, 2] + corner[2]]
    return out


def test_values_match_reference_inside_outside_and_on_nodes():
    grid = RNG.normal(size=(4, 5, 3, 2))
    points = RNG.uniform(LOWER - 0.3, UPPER + 0.3, (200, 3))
    np.testing.assert_allclose(sample_grid(grid, points, LOWER, UPPER), ref_sample(grid, points), atol=1e-5)
    nodes = np.array([LOWER, UPPER, [1.0, 0.0, 0.5], [-1 / 3, 1.0, 1.0]])  # box corners, an interior node
    np.testing.assert_allclose(sample_grid(grid, nodes, LOWER, UPPER),
                               [grid[0, 0, 0], grid[-1, -1, -1], grid[-1, 0, 0], grid[1, 2, 1]], atol=1e-5)
    linear = np.stack(np.meshgrid(*[np.linspace(lo, hi, n) for lo, hi, n in zip(LOWER, UPPER, (4, 5, 3))],
                                  indexing="ij"), -1)
    inside = RNG.uniform(LOWER, UPPER, (50, 3))
    np.testing.assert_allclose(sample_grid(linear, inside, LOWER, UPPER), inside, atol=1e-5)  # exact on linear fields


def test_gradients_match_finite_differences():
    grid = RNG.normal(size=(3, 4, 3, 2))
    points = np.concatenate([RNG.uniform(LOWER + 0.05, UPPER - 0.05, (12, 3)), [[5.0, 1.1, 0.8]]])  # one clamped in x
    seed = RNG.normal(size=(len(points), 2))
    g = torch.tensor(grid, dtype=torch.float32, requires_grad=True)
    p = torch.tensor(points, dtype=torch.float32, requires_grad=True)
    (torch.tensor(seed, dtype=torch.float32) * sample_grid(g, p, LOWER, UPPER)).sum().backward()

    def loss():
        return float((seed * ref_sample(grid, points)).sum())

    np.testing.assert_allclose(g.grad.numpy(), central_difference(loss, grid), atol=1e-4)
    np.testing.assert_allclose(p.grad.numpy(), central_difference(loss, points), atol=1e-3)


def test_warp_tape_gradient_and_no_grad_split_agree():
    grid = RNG.normal(size=(6, 6, 6, 3)).astype(np.float32)
    points = RNG.uniform(LOWER, UPPER, (9000, 3)).astype(np.float32)  # a no-grad launch splits over the cores
    g = wp.array(grid, dtype=wp.float32, requires_grad=True)
    tape = wp.Tape()
    values = sample_grid(g, wp.array(points, dtype=wp.vec3), LOWER, UPPER, tape=tape)
    np.testing.assert_allclose(values.numpy(), sample_grid(grid, points, LOWER, UPPER), atol=1e-6)
    tape.backward(grads={values: wp.ones_like(values)})
    # every sample hands out trilinear weights summing to one, per channel
    np.testing.assert_allclose(g.grad.numpy().sum(axis=(0, 1, 2)), len(points), rtol=1e-4)


def test_empty_points_and_bad_input():
    grid = np.zeros((2, 2, 2, 1))
    assert sample_grid(grid, np.zeros((0, 3)), LOWER, UPPER).shape == (0, 1)
    with pytest.raises(ValueError, match=r"grid: expected shape \[nx, ny, nz, C\]"):
        sample_grid(np.zeros((2, 2, 2)), np.zeros((1, 3)), LOWER, UPPER)
    with pytest.raises(ValueError, match=r"points: expected shape \[N, 3\]"):
        sample_grid(grid, np.zeros((1, 2)), LOWER, UPPER)
    with pytest.raises(ValueError, match="upper > lower"):
        sample_grid(grid, np.zeros((1, 3)), UPPER, LOWER)
    with pytest.raises(ValueError, match="at least 2 nodes"):
        sample_grid(np.zeros((1, 2, 2, 1)), np.zeros((1, 3)), LOWER, UPPER)
    with pytest.raises(ValueError, match="points: contains NaN"):
        sample_grid(grid, np.full((1, 3), np.nan), LOWER, UPPER)
