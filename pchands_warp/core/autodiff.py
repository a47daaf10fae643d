"""One differentiable path for every kernel-backed term: an *op* launches Warp kernels on Warp arrays through a
``Recorder``; ``apply`` runs it on numpy, torch or Warp inputs and returns the same kind.

- torch tensors that require grad run inside a ``torch.autograd.Function`` that records the op on its own,
  explicit ``wp.Tape`` and replays it in ``backward`` (zero-copy both ways);
- Warp arrays with ``requires_grad`` record onto the caller's tape, passed explicitly as ``tape=``;
- numpy arrays, and anything without gradients, run with no tape at all.

An op records its kernels with ``Recorder.launch`` (their Warp-generated adjoints run on ``tape.backward``) or
a hand-written backward with ``Recorder.backward``. Launches never go onto a tape implicitly, so a term gives
the same gradients inside or outside a ``with wp.Tape()`` block.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import contextmanager, nullcontext

import warp as wp

from pchands_warp.core.arrays import check_finite, common_kind, export, to_warp
from pchands_warp.core.errors import InputError


class Recorder:
    """Where an op's launches and backward passes go: an explicit ``wp.Tape``, or nowhere (``tape=None``)."""

    def __init__(self, tape: wp.Tape | None, device: str):
        self.tape, self.device = tape, device

    @property
    def differentiable(self) -> bool:
        return self.tape is not None

    def launch(self, kernel, dim, inputs: list, outputs: list, block_dim: int = 256) -> None:
        """Launch ``kernel`` and, when differentiating, record it so its generated adjoint runs in backward."""
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=self.device, record_tape=False,
                  block_dim=block_dim)
        if self.tape is not None:
            self.tape.record_launch(kernel, dim, 0, inputs, outputs, self.device, block_dim)

    def backward(self, fn: Callable[[], None], arrays: list) -> None:
        """Record a hand-written backward pass that reads the outputs' ``.grad`` and accumulates the inputs'."""
        if self.tape is not None:
            self.tape.record_func(fn, [a for a in arrays if a is not None and a.grad is not None])

    def alloc(self, shape, dtype, zero: bool = False) -> wp.array:
        """An output array; zeroed and with a gradient buffer when differentiating (adjoints accumulate)."""
        if self.tape is not None:
            return wp.zeros(shape, dtype=dtype, device=self.device, requires_grad=True)
        return (wp.zeros if zero else wp.empty)(shape, dtype=dtype, device=self.device)


Op = Callable[..., Sequence[wp.array]]


def torch_stream(device: str):
    """Launch Warp work on torch's current stream of a CUDA device (ordered with torch's own kernels, and
    captured with them into CUDA graphs); nothing to do on the CPU. While that stream is capturing, it is not
    made to wait on Warp's stream (a capture may not wait on work outside it)."""
    if not device.startswith("cuda"):
        return nullcontext()
    import torch

    stream = torch.cuda.current_stream(torch.device(device))
    return wp.ScopedStream(wp.stream_from_torch(stream), sync_enter=not torch.cuda.is_current_stream_capturing())


@contextmanager
def torch_allocations(device: str):
    """Inside the block Warp allocates on ``device`` (CUDA) from torch's caching allocator on torch's current
    stream, so arrays made while torch captures a CUDA graph come from the graph's private pool (replays reuse
    them); after it Warp's built-in allocator is back (an array keeps the allocator that made it, so one made
    inside is freed correctly later)."""
    import torch

    class TorchAllocator:
        def allocate(self, size_in_bytes: int) -> int:
            return torch.cuda.caching_allocator_alloc(size_in_bytes, torch.device(device),
                                                      torch.cuda.current_stream(torch.device(device)))

        def deallocate(self, ptr: int, size_in_bytes: int) -> None:
            torch.cuda.caching_allocator_delete(ptr)

    wp.set_device_allocator(device, TorchAllocator())
    try:
        yield
    finally:
        wp.set_device_allocator(device, None)


def _torch_function():
    import torch

    class WarpOp(torch.autograd.Function):
        @staticmethod
        def forward(ctx, op, dtypes, device, nondiff, *tensors):
            tape = wp.Tape()
            arrays = []
            with torch_stream(device):
                for t, dtype in zip(tensors, dtypes):
                    a = to_warp("input", t, dtype, device)
                    if t.requires_grad and t.is_floating_point():
                        a.requires_grad = True
                    arrays.append(a)
                outputs = list(op(Recorder(tape, device), *arrays))
            ctx.tape, ctx.arrays, ctx.outputs, ctx.device = tape, arrays, outputs, device
            ctx.input_dtypes = [t.dtype for t in tensors]
            results = tuple(export(o, "torch") for o in outputs)
            ctx.mark_non_differentiable(*[results[i] for i in nondiff])
            return results

        @staticmethod
        def backward(ctx, *grads):
            seeds = {}
            for o, g in zip(ctx.outputs, grads):
                if g is not None and o.requires_grad:
                    seeds[o] = to_warp("grad", g, o.dtype, str(o.device))
            with torch_stream(ctx.device):
                ctx.tape.zero()  # a second backward (retain_graph) starts from clean adjoints
                if seeds:
                    ctx.tape.backward(grads=seeds)
            # clones: the buffers are reused by a later backward of the same graph
            result = [export(a.grad, "torch").to(dt, copy=True) if a.requires_grad and seeds else None
                      for a, dt in zip(ctx.arrays, ctx.input_dtypes)]
            return (None, None, None, None, *result)

    return WarpOp


_WARP_OP = None


def apply(op: Op, inputs: dict, dtypes: dict, device: str, tape: wp.Tape | None = None,
          nondiff: Sequence[int] = (), check: bool = True) -> tuple:
    """Run ``op(recorder, *warp_arrays)`` on named ``inputs`` of one kind; outputs come back as that kind.

    ``dtypes`` gives each input's Warp dtype (a vector dtype takes the last axis); ``nondiff`` lists outputs
    that carry no gradient (e.g. a closed-form gradient returned beside an energy). Host inputs are checked
    for NaN and infinity when ``check``.
    """
    global _WARP_OP
    kind = common_kind(**inputs)
    if check:
        for name, x in inputs.items():
            check_finite(name, x)
    if kind == "torch":
        import torch

        if torch.is_grad_enabled() and any(t.requires_grad for t in inputs.values()):
            if _WARP_OP is None:
                _WARP_OP = _torch_function()
            return _WARP_OP.apply(op, tuple(dtypes[n] for n in inputs), device, tuple(nondiff), *inputs.values())
    arrays = [to_warp(name, x, dtypes[name], device) for name, x in inputs.items()]
    differentiate = kind == "warp" and any(a.requires_grad for a in arrays)
    if differentiate and tape is None:
        names = [n for n, a in zip(inputs, arrays) if a.requires_grad]
        raise InputError(f"{', '.join(names)}: Warp arrays with requires_grad need the tape that records this "
                         "call: pass tape=<your wp.Tape>")
    with torch_stream(device) if kind == "torch" else nullcontext():
        outputs = op(Recorder(tape if differentiate else None, device), *arrays)
    return tuple(export(o, kind) for o in outputs)
