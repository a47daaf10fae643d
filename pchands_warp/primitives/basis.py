"""Normalised Gaussian basis functions over the phase [0, 1] (Pham et al. (cleaning tasks) §3.5, eq. 1: y(φ) = Φ(φ) w).

M Gaussians with centres ``linspace(0, 1, M)`` and a common standard deviation σ (phase units), divided by their sum
at every phase. The default σ is movement_primitives' width, σ² = h = −1 / (8 M² ln 0.7) (neighbours overlap at 0.7).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from pchands_warp.core.errors import InputError

OVERLAP = 0.7


def default_width(n_basis: int) -> float:
    """σ = √h, h = −1 / (8 M² ln 0.7): the width movement_primitives gives M bases."""
    return math.sqrt(-1.0 / (8.0 * n_basis ** 2 * math.log(OVERLAP)))


@dataclass(frozen=True)
class Basis:
    n_basis: int
    width: float  # σ of every Gaussian, phase units

    @classmethod
    def make(cls, n_basis: int, width: float | None = None) -> Basis:
        if n_basis < 1:
            raise InputError(f"n_basis must be >= 1, got {n_basis}")
        if width is not None and not width > 0:
            raise InputError(f"basis width must be > 0, got {width}")
        return cls(int(n_basis), float(width) if width is not None else default_width(n_basis))

    def _gaussians(self, phase: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        centres = torch.linspace(0.0, 1.0, self.n_basis, dtype=phase.dtype, device=phase.device)
        offset = phase[..., None] - centres
        return torch.exp(-offset ** 2 / (2.0 * self.width ** 2)), offset

    def values(self, phase: torch.Tensor) -> torch.Tensor:
        """Φ ``[..., M]`` at phases ``[...]``: normalised Gaussians, each row sums to 1."""
        g, _ = self._gaussians(phase)
        return g / g.sum(-1, keepdim=True)

    def derivatives(self, phase: torch.Tensor) -> torch.Tensor:
        """dΦ/dφ ``[..., M]`` (quotient rule on the normalised Gaussians)."""
        g, offset = self._gaussians(phase)
        dg = -offset / self.width ** 2 * g
        total, dtotal = g.sum(-1, keepdim=True), dg.sum(-1, keepdim=True)
        return (dg * total - g * dtotal) / total ** 2
