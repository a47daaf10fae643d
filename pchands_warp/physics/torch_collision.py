"""torch.autograd functions for the collision penalties: gradients from the kernels' closed forms."""

from __future__ import annotations

import torch

from pchands_warp.physics.collision import CollisionMesh


class _SignedDistance(torch.autograd.Function):
    @staticmethod
    def forward(ctx, points: torch.Tensor, vertices, mesh: CollisionMesh):
        q = mesh.query(points)
        ctx.mesh, ctx.query = mesh, q
        ctx.gradient = torch.tensor(q["gradient"].numpy(), dtype=points.dtype, device=points.device)
        return torch.tensor(q["distance"].numpy(), dtype=points.dtype, device=points.device)

    @staticmethod
    def backward(ctx, grad_d):
        point_grad = grad_d[:, None] * ctx.gradient
        vertex_grad = None
        if ctx.needs_input_grad[1]:
            vertex_grad = torch.tensor(ctx.mesh.vertex_gradient(ctx.query, point_grad.detach().cpu().numpy()),
                                       dtype=point_grad.dtype, device=point_grad.device)
        return point_grad, vertex_grad, None


def signed_distance_autograd(mesh: CollisionMesh, points: torch.Tensor) -> torch.Tensor:
    vertices = mesh.vertices_input if isinstance(mesh.vertices_input, torch.Tensor) else None
    return _SignedDistance.apply(points, vertices, mesh)


class _Penalty(torch.autograd.Function):
    @staticmethod
    def forward(ctx, points: torch.Tensor, vertices, mesh: CollisionMesh, mode: int, threshold: float, steepness: float):
        loss, grad, q = mesh.penalty_arrays(points, mode, threshold, steepness)
        ctx.mesh, ctx.query = mesh, q
        ctx.grad = torch.tensor(grad, dtype=points.dtype, device=points.device)
        grad_out = ctx.grad.clone()
        ctx.mark_non_differentiable(grad_out)
        return torch.tensor(loss, dtype=points.dtype, device=points.device), grad_out

    @staticmethod
    def backward(ctx, grad_loss, _grad_of_grad):
        point_grad = grad_loss * ctx.grad
        vertex_grad = None
        if ctx.needs_input_grad[1]:
            vertex_grad = torch.tensor(ctx.mesh.vertex_gradient(ctx.query, point_grad.detach().cpu().numpy()),
                                       dtype=point_grad.dtype, device=point_grad.device)
        return point_grad, vertex_grad, None, None, None, None


def penalty_autograd(mesh: CollisionMesh, points: torch.Tensor, mode: int, threshold: float, steepness: float):
    vertices = mesh.vertices_input if isinstance(mesh.vertices_input, torch.Tensor) else None
    return _Penalty.apply(points, vertices, mesh, mode, threshold, steepness)
