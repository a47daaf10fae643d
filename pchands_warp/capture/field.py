"""A density + colour field on dense voxel grids (torch leaves), sampled trilinearly by ``render.sample_grid``.

Raw density ``[nx, ny, nz, 1]`` and raw colour ``[nx, ny, nz, 3]`` live at the nodes of a box; a point's
values are interpolated first and activated after (post-activation keeps surfaces sharper than a voxel):
sigma = softplus(raw density) * density_unit (1/m), colour = sigmoid(raw colour). Two grids, so density alone
can be looked up where colour is not needed (the early-termination pass).
"""

from __future__ import annotations

import numpy as np

from pchands_warp.capture.options import INITIAL_RAW_DENSITY
from pchands_warp.core.errors import InputError
from pchands_warp.render import sample_grid
from pchands_warp.render.grid import box_spacing


class DensityField:
    """``density [nx, ny, nz, 1]`` and ``color [nx, ny, nz, 3]`` (torch tensors requiring grad) over
    ``lower``–``upper``; ``density_unit`` (1/m) scales softplus(raw density) into sigma."""

    def __init__(self, density, color, lower, upper, density_unit: float):
        self.density, self.color = density, color
        self.lower, self.upper, self.spacing = box_spacing(tuple(density.shape), lower, upper)
        self.density_unit = float(density_unit)

    @classmethod
    def empty(cls, lower, upper, voxel: float, density_unit: float, device: str,
              raw_density: float = INITIAL_RAW_DENSITY) -> DensityField:
        """A uniform grey fog of ``raw_density`` with nodes about ``voxel`` metres apart over the box."""
        import torch

        shape = grid_shape(np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64), voxel)
        density = torch.full((*shape, 1), float(raw_density), dtype=torch.float32, device=device)
        color = torch.zeros((*shape, 3), dtype=torch.float32, device=device)
        return cls(density.requires_grad_(True), color.requires_grad_(True), lower, upper, density_unit)

    @property
    def parameters(self) -> list:
        return [self.density, self.color]

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.density.shape[:3])

    @property
    def voxel(self) -> float:
        return float(self.spacing.max())

    def sigma(self, points):
        """Density ``[N]`` (1/m) at world ``points [N, 3]`` (torch; differentiable w.r.t. the grid)."""
        import torch

        raw = sample_grid(self.density, points, self.lower, self.upper)[:, 0]
        return torch.nn.functional.softplus(raw) * self.density_unit

    def rgb(self, points):
        """Colour ``[N, 3]`` in [0, 1] at world ``points [N, 3]``."""
        return sample_grid(self.color, points, self.lower, self.upper).sigmoid()

    def node_density(self):
        """sigma at the nodes ``[nx, ny, nz]`` (1/m, no grad)."""
        import torch

        with torch.no_grad():
            return torch.nn.functional.softplus(self.density[..., 0]) * self.density_unit

    def node_colors(self):
        """RGB in [0, 1] at the nodes ``[nx, ny, nz, 3]`` (no grad)."""
        return self.color.detach().sigmoid()

    def node_points(self):
        """World positions of the nodes ``[nx * ny * nz, 3]`` (torch, in the grids' row-major order)."""
        import torch

        axes = [torch.linspace(float(lo), float(hi), n, device=self.density.device)
                for lo, hi, n in zip(self.lower, self.upper, self.shape)]
        return torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, 3)

    def occupancy(self, step: float, alpha: float, dilate: int = 1):
        """Cells ``[nx - 1, ny - 1, nz - 1]`` (bool) where a corner node's opacity over ``step`` metres exceeds
        ``alpha``, grown by ``dilate`` cells: samples elsewhere are skipped as empty space."""
        import torch

        opaque = (1.0 - torch.exp(-self.node_density() * step)) > alpha
        cells = torch.nn.functional.max_pool3d(opaque[None, None].float(), kernel_size=2, stride=1)
        if dilate:
            cells = torch.nn.functional.max_pool3d(cells, kernel_size=2 * dilate + 1, stride=1, padding=dilate)
        return cells[0, 0] > 0

    def resampled(self, lower, upper, voxel: float) -> DensityField:
        """A new field over ``lower``–``upper`` with nodes about ``voxel`` apart holding this one's raw values
        interpolated there (coarse to fine; outside this box, the nearest boundary values)."""
        import torch

        lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        shape = grid_shape(lower, upper, voxel)
        empty = torch.zeros((*shape, 1), device=self.density.device)
        points = DensityField(empty, empty, lower, upper, self.density_unit).node_points()
        with torch.no_grad():
            grids = [sample_grid(g.detach(), points, self.lower, self.upper).reshape(*shape, g.shape[3])
                     for g in (self.density, self.color)]
        return DensityField(*(g.clone().requires_grad_(True) for g in grids), lower, upper, self.density_unit)

    def occupied_box(self, alpha: float, margin: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The bounding box of nodes whose opacity over one voxel exceeds ``alpha``, grown by ``margin`` metres
        and clipped to this field's box; None when no node is that opaque."""
        import torch

        index = torch.nonzero((1.0 - torch.exp(-self.node_density() * self.voxel)) > alpha)
        if not len(index):
            return None
        lo, hi = index.min(dim=0).values.cpu().numpy(), index.max(dim=0).values.cpu().numpy()
        return (np.maximum(self.lower + lo * self.spacing - margin, self.lower),
                np.minimum(self.lower + hi * self.spacing + margin, self.upper))


def grid_shape(lower: np.ndarray, upper: np.ndarray, voxel: float) -> tuple[int, int, int]:
    """Nodes per axis so that neighbours are at most ``voxel`` apart (at least 2)."""
    if not voxel > 0:
        raise InputError(f"expected a positive size in metres, got {voxel}", parameter="voxel")
    return tuple(int(max(2, np.ceil((hi - lo) / voxel - 1e-9) + 1)) for lo, hi in zip(lower, upper))
