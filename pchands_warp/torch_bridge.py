"""torch.autograd bridge: FK as a torch Function whose backward replays the Warp tape."""

from __future__ import annotations

import torch
import warp as wp

from .kinematics import KinematicsModel, _fk_warp


class _FK(torch.autograd.Function):
    @staticmethod
    def forward(ctx, q: torch.Tensor, model: KinematicsModel):
        q_wp = wp.from_torch(q.detach().float().contiguous(), requires_grad=True)
        tape = wp.Tape()
        with tape:
            outputs = _fk_warp(model, q_wp, True)
        ctx.tape, ctx.q_wp, ctx.outputs = tape, q_wp, [x for x in outputs if x is not None]
        return tuple(wp.to_torch(x) for x in ctx.outputs)

    @staticmethod
    def backward(ctx, *grads):
        seeds = {}
        for out, g in zip(ctx.outputs, grads):
            if g is not None:
                seeds[out] = wp.from_torch(g.contiguous().float(), dtype=out.dtype)
        ctx.tape.backward(grads=seeds)
        grad_q = wp.to_torch(ctx.q_wp.grad).clone()
        ctx.tape.zero()
        return grad_q, None


def fk_autograd(model: KinematicsModel, q: torch.Tensor):
    """(body_pos, body_quat, points or None) as torch tensors in q's autograd graph."""
    outputs = _FK.apply(q, model)
    return outputs if len(outputs) == 3 else (*outputs, None)
