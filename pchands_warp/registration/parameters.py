"""The registration's optimisation parameters: torch leaves batched over candidates, in the units that let one Adam
step size fit all (``register`` module docstring)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

from pchands_warp.optim import tensors


@dataclass(frozen=True)
class PoseParameters:
    """Leaves ``[B, ...]`` of ``B`` candidates: base ``position [B, 3]`` (cm), base ``rotation [B, 6]`` (6-D),
    joints ``q [B, dof]`` (rad) and, in stages that move them, the ``offsets [1, N, 3]`` (cm; None otherwise).
    ``optim.minimize`` takes it as is (``optim.objective.tensors``)."""

    position: torch.Tensor
    rotation: torch.Tensor
    q: torch.Tensor
    offsets: torch.Tensor | None = None

    def tensors(self) -> dict[str, torch.Tensor]:
        """The leaves by field name (the offsets only where given)."""
        return tensors(self)

    def _map(self, fn) -> PoseParameters:
        return replace(self, **{name: fn(value) for name, value in self.tensors().items()})

    def candidate(self, b: int) -> PoseParameters:
        """Candidate ``b`` alone (``[1, ...]``), as fresh leaves."""
        return self._map(lambda v: v.detach()[b:b + 1].clone().requires_grad_(True))

    def repeated(self, n: int) -> PoseParameters:
        """``n`` copies of these (one candidate) along the batch, as fresh leaves."""
        return self._map(lambda v: v.detach().repeat(n, *[1] * (v.dim() - 1)).requires_grad_(True))

    def with_offsets(self, offsets: torch.Tensor | None) -> PoseParameters:
        return replace(self, offsets=offsets)
