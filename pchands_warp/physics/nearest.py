"""Nearest points within a radius: a point set in a Warp hash grid built once, queried every iteration
(kernel ``nearest_index_within`` in ``kernels/collision.py``)."""

from __future__ import annotations

from contextlib import nullcontext

import warp as wp

from pchands_warp.core.arrays import check_finite, check_shape, export, kind_of, to_warp
from pchands_warp.core.autodiff import torch_stream
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import collision as kernels

GRID_CELLS = 128  # hash grid resolution per axis


class NearestPoints:
    """``points [M, 3]`` (numpy, torch or Warp) in a hash grid of cell size ``radius``, on a device."""

    def __init__(self, points, radius: float, device: str | None = None):
        if not radius > 0:
            raise InputError(f"must be positive, got {radius}", parameter="radius")
        self.device = device_of(points, device)
        self.n_points = check_shape("points", points, ("M", 3))[0]
        check_finite("points", points)
        self.radius = float(radius)
        self.points = wp.clone(to_warp("points", points, wp.vec3, self.device))
        self.grid = wp.HashGrid(GRID_CELLS, GRID_CELLS, GRID_CELLS, device=self.device)
        if self.n_points:
            self.grid.build(self.points, self.radius)

    def query(self, queries):
        """``(index [N], distance [N])`` of each query's nearest point within the radius (index -1 and
        distance = radius where there is none); same kind as ``queries``, not differentiable. Torch queries on
        CUDA run on torch's stream, so the query is captured with the torch work around it into a CUDA graph."""
        n = check_shape("queries", queries, ("N", 3))[0]
        check_finite("queries", queries)
        kind = kind_of(queries)
        with torch_stream(self.device) if kind == "torch" else nullcontext():
            index = wp.full(n, -1, dtype=wp.int32, device=self.device)
            distance = wp.full(n, self.radius, dtype=wp.float32, device=self.device)
            if n and self.n_points:
                wp.launch(kernels.nearest_index_within, dim=n, inputs=[self.grid.id, self.points, to_warp(
                    "queries", queries, wp.vec3, self.device), self.radius], outputs=[index, distance],
                    device=self.device)
        return export(index, kind), export(distance, kind)
