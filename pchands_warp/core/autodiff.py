"""torch.autograd bridge: run a Warp function on a tape in forward, replay the tape in backward."""

from __future__ import annotations

from typing import Callable

import torch
import warp as wp


class _TapeFunction(torch.autograd.Function):
    @staticmethod
    def forward(ctx, fn: Callable, *tensors: torch.Tensor):
        inputs = [wp.from_torch(t.detach().float().contiguous(), requires_grad=t.requires_grad) for t in tensors]
        tape = wp.Tape()
        with tape:
            outputs = [o for o in fn(*inputs) if o is not None]
        ctx.tape, ctx.inputs, ctx.outputs = tape, inputs, outputs
        return tuple(wp.to_torch(o) for o in outputs)

    @staticmethod
    def backward(ctx, *grads):
        seeds = {o: wp.from_torch(g.contiguous().float(), dtype=o.dtype) for o, g in zip(ctx.outputs, grads) if g is not None}
        ctx.tape.backward(grads=seeds)
        result = [wp.to_torch(x.grad).clone() if x.requires_grad else None for x in ctx.inputs]
        ctx.tape.zero()
        return (None, *result)


def tape_apply(fn: Callable, *tensors: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``fn(*warp_arrays) -> warp arrays`` (None entries dropped) as a differentiable torch op.

    Every output must be produced by kernels launched with ``requires_grad=True`` arrays.
    """
    return _TapeFunction.apply(fn, *tensors)
