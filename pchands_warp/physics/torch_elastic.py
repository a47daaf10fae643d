"""torch.autograd function for the per-tet elasticity energies: backward reuses the gradient kernel with
the upstream gradient as per-tet weights."""

from __future__ import annotations

import torch

from pchands_warp.physics.elastic import TetModel


class _Energy(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: torch.Tensor, model: TetModel, material: str, mu, lam):
        energy, grad = model.energy_grad(x, material, mu, lam)
        ctx.model, ctx.material, ctx.mu, ctx.lam, ctx.x = model, material, mu, lam, x.detach()
        grad_out = torch.tensor(grad.numpy(), dtype=x.dtype, device=x.device)
        ctx.mark_non_differentiable(grad_out)
        return torch.tensor(energy.numpy(), dtype=x.dtype, device=x.device), grad_out

    @staticmethod
    def backward(ctx, grad_energy, _grad_of_grad):
        weights = grad_energy.detach().cpu().numpy()
        _, grad = ctx.model.energy_grad(ctx.x, ctx.material, ctx.mu, ctx.lam, tet_weight=weights)
        return torch.tensor(grad.numpy(), dtype=grad_energy.dtype, device=grad_energy.device), None, None, None, None


def energy_autograd(model: TetModel, x: torch.Tensor, material: str, mu, lam):
    return _Energy.apply(x, model, material, mu, lam)
