"""A density + colour field on a dense voxel grid (torch leaves), sampled trilinearly by ``render.sample_grid``.

One grid ``[nx, ny, nz, 4]`` holds raw density and raw colour at the nodes of a box; a point's values are
interpolated first and activated after (post-activation keeps surfaces sharper than a voxel):
sigma = softplus(raw_density) * density_unit (1/m), colour = sigmoid(raw_colour).
"""

from __future__ import annotations

import numpy as np

from pchands_warp.render import sample_grid
from pchands_warp.render.grid import box_spacing

INITIAL_RAW_DENSITY = -7.0  # softplus(-7) ~ 1e-3: a faint, almost transparent start


class DensityField:
    """``grid [nx, ny, nz, 4]`` (a torch tensor requiring grad) over ``lower``–``upper`` on ``device``."""

    def __init__(self, grid, lower, upper, density_unit: float):
        self.grid = grid
        self.lower, self.upper, self.spacing = box_spacing(tuple(grid.shape), lower, upper)
        self.density_unit = float(density_unit)

    @classmethod
    def empty(cls, lower, upper, voxel: float, density_unit: float, device: str) -> DensityField:
        """A faint grey field with nodes about ``voxel`` metres apart over the box."""
        import torch

        lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        shape = grid_shape(lower, upper, voxel)
        grid = torch.zeros((*shape, 4), dtype=torch.float32, device=_torch_device(device))
        grid[..., 0] = INITIAL_RAW_DENSITY
        return cls(grid.requires_grad_(True), lower, upper, density_unit)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(self.grid.shape[:3])

    @property
    def voxel(self) -> float:
        return float(self.spacing.max())

    def query(self, points):
        """``(sigma [N], rgb [N, 3])`` at world ``points [N, 3]`` (torch, differentiable w.r.t. the grid)."""
        import torch

        values = sample_grid(self.grid, points, self.lower, self.upper)
        return torch.nn.functional.softplus(values[:, 0]) * self.density_unit, torch.sigmoid(values[:, 1:])

    def node_density(self):
        """sigma at the nodes ``[nx, ny, nz]`` (1/m, no grad)."""
        import torch

        with torch.no_grad():
            return torch.nn.functional.softplus(self.grid[..., 0]) * self.density_unit

    def node_colors(self):
        """RGB in [0, 1] at the nodes ``[nx, ny, nz, 3]`` (no grad)."""
        import torch

        with torch.no_grad():
            return torch.sigmoid(self.grid[..., 1:])

    def node_points(self):
        """World positions of the nodes ``[nx * ny * nz, 3]`` (torch, row-major like the grid)."""
        import torch

        axes = [torch.linspace(float(lo), float(hi), n, device=self.grid.device)
                for lo, hi, n in zip(self.lower, self.upper, self.shape)]
        return torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, 3)

    def occupancy(self, step: float, alpha: float, dilate: int = 1):
        """Cells ``[nx - 1, ny - 1, nz - 1]`` (bool) where any corner node's opacity over ``step`` metres
        exceeds ``alpha``, grown by ``dilate`` cells: samples elsewhere are skipped as empty."""
        import torch

        opaque = (1.0 - torch.exp(-self.node_density() * step)) > alpha
        cells = torch.nn.functional.max_pool3d(opaque[None, None].float(), kernel_size=2, stride=1)
        if dilate:
            cells = torch.nn.functional.max_pool3d(cells, kernel_size=2 * dilate + 1, stride=1, padding=dilate)
        return cells[0, 0] > 0

    def resampled(self, lower, upper, voxel: float) -> DensityField:
        """A new field over ``lower``–``upper`` with nodes about ``voxel`` apart, holding this one's raw values
        interpolated there (coarse to fine; outside this box the nearest boundary values)."""
        import torch

        lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        shape = grid_shape(lower, upper, voxel)
        target = DensityField(torch.zeros((*shape, 4), device=self.grid.device), lower, upper, self.density_unit)
        with torch.no_grad():
            values = sample_grid(self.grid.detach(), target.node_points(), self.lower, self.upper)
        return DensityField(values.reshape(*shape, 4).clone().requires_grad_(True), lower, upper,
                            self.density_unit)

    def occupied_box(self, alpha: float, margin: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The bounding box of nodes whose opacity over one voxel exceeds ``alpha``, grown by ``margin`` metres
        and clipped to this field's box; None when no node does."""
        import torch

        opaque = (1.0 - torch.exp(-self.node_density() * self.voxel)) > alpha
        index = torch.nonzero(opaque)
        if not len(index):
            return None
        lo, hi = index.min(dim=0).values.cpu().numpy(), index.max(dim=0).values.cpu().numpy()
        return (np.maximum(self.lower + lo * self.spacing - margin, self.lower),
                np.minimum(self.lower + hi * self.spacing + margin, self.upper))


def grid_shape(lower: np.ndarray, upper: np.ndarray, voxel: float) -> tuple[int, int, int]:
    """Nodes per axis so that neighbours are at most ``voxel`` apart (at least 2)."""
    if not voxel > 0:
        raise ValueError(f"voxel: expected a positive size in metres, got {voxel}")
    return tuple(int(max(2, np.ceil((hi - lo) / voxel) + 1)) for lo, hi in zip(lower, upper))


def _torch_device(device: str) -> str:
    return "cpu" if device == "cpu" else device
