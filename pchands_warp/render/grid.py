"""Trilinear sampling of a voxel grid at points, differentiable (kernel ``sample_grid`` in
``kernels/transmittance.py``); the field lookup of grid-based density fields (``capture``)."""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_shape
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of, init_warp, launch_ranges, run_ranges
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import transmittance as kernels


def box_spacing(shape, lower, upper) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(lower, upper, spacing)`` of a node grid of ``shape [nx, ny, nz, ...]`` whose corner nodes sit on the
    box corners (the layout of ``render.extract_mesh``); raises InputError for a flat box or < 2 nodes."""
    lower, upper = np.asarray(lower, dtype=np.float64).reshape(-1), np.asarray(upper, dtype=np.float64).reshape(-1)
    if lower.shape != (3,) or upper.shape != (3,) or not np.all(np.isfinite(lower)) or \
            not np.all(np.isfinite(upper)) or np.any(upper <= lower):
        raise InputError(f"lower, upper: expected 3 finite numbers each with upper > lower, got {lower.tolist()} "
                         f"and {upper.tolist()}")
    nodes = np.asarray(shape[:3])
    if np.any(nodes < 2):
        raise InputError(f"grid: expected at least 2 nodes per axis, got {list(shape)}")
    return lower, upper, (upper - lower) / (nodes - 1)


def sample_grid(grid, points, lower, upper, *, device=None, tape: wp.Tape | None = None):
    """Values ``[N, C]`` of ``grid [nx, ny, nz, C]`` at ``points [N, 3]`` by trilinear interpolation.

    Node ``(i, j, k)`` sits at ``lower + (i, j, k) * (upper - lower) / (n - 1)``; points outside the box take the
    value at the nearest box point. numpy, torch or Warp in, the same kind out (torch and Warp zero-copy);
    differentiable w.r.t. the grid (each sample adds its trilinear weights times its output gradient to the 8
    nodes around it) and w.r.t. points inside the box, through torch autograd or ``tape=``. Without gradients
    the CPU launch is split over the cores.
    """
    init_warp()
    device = device_of(grid, device)
    shape = check_shape("grid", grid, ("nx", "ny", "nz", "C"))
    check_shape("points", points, ("N", 3))
    lower, _, spacing = box_spacing(shape, lower, upper)

    def op(rec: Recorder, grid_wp, points_wp):
        values = rec.alloc((points_wp.shape[0], shape[3]), wp.float32)
        model = [grid_wp, wp.vec3(*lower), wp.vec3(*(1.0 / spacing))]
        if rec.differentiable:
            rec.launch(kernels.sample_grid, points_wp.shape[0], [*model, points_wp], [values])
            return (values,)

        def launch(lo: int, hi: int) -> None:
            wp.launch(kernels.sample_grid, dim=hi - lo, inputs=[*model, points_wp[lo:hi]], outputs=[values[lo:hi]],
                      device=device, record_tape=False)

        run_ranges(launch_ranges(device, points_wp.shape[0]), launch)
        return (values,)

    return apply(op, {"grid": grid, "points": points}, {"grid": wp.float32, "points": wp.vec3}, device, tape=tape)[0]
