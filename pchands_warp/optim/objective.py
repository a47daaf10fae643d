"""Weighted sums of differentiable terms over torch parameters, minimised by ``torch.optim``.

A *term* maps the parameters (a dict of named tensors, or a dataclass of them: ``tensors``) to per-candidate
energies ``[B]`` (or one scalar); an ``Objective`` sums them with weights, ``minimize`` runs Adam or L-BFGS on the
sum over candidates (the candidates are independent problems) and logs every term. On CUDA one Adam iteration can
be captured as a CUDA graph and replayed (``cuda_graph=True``): the kernel-backed terms launch on torch's stream and
allocate only through graph-safe allocators, so forward, backward and step replay without Python.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from pchands_warp.core.autodiff import torch_allocations
from pchands_warp.core.errors import InputError

TermFn = Callable[[object], torch.Tensor]
METHODS = ("adam", "lbfgs")


@dataclass
class Objective:
    """``terms``: name -> (weight, fn(params) -> energies [B] or scalar)."""

    terms: dict[str, tuple[float, TermFn]]

    def __post_init__(self):
        for name, entry in self.terms.items():
            if not (isinstance(entry, tuple) and len(entry) == 2 and callable(entry[1])):
                raise InputError(f"term '{name}': expected (weight, fn(params) -> energies), got {entry!r}")

    def evaluate(self, params) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        """(total [B] = sum_k w_k E_k, {name: E_k [B]}) at ``params``; zero-weight terms are still evaluated
        (they are logged) but do not enter the total."""
        energies = {name: fn(params) for name, (_, fn) in self.terms.items()}
        total = sum(weight * energies[name] for name, (weight, _) in self.terms.items() if weight != 0.0)
        return total, energies


def tensors(params) -> dict[str, torch.Tensor]:
    """The named tensors of ``params``: a mapping of them, or a dataclass instance of them (its fields, in order,
    those that are None left out)."""
    if dataclasses.is_dataclass(params) and not isinstance(params, type):
        return {f.name: getattr(params, f.name) for f in dataclasses.fields(params)
                if getattr(params, f.name) is not None}
    return dict(params)


def _detached(params):
    """``params`` of the same kind (dict or dataclass) with every tensor detached and copied."""
    values = {k: v.detach().clone() for k, v in tensors(params).items()}
    return dataclasses.replace(params, **values) if dataclasses.is_dataclass(params) else values


@dataclass
class Result:
    params: object  # final values (detached), of the kind given: dict[str, torch.Tensor] or a dataclass of tensors
    total: torch.Tensor  # [B] final weighted sum
    energies: dict[str, torch.Tensor]  # final per-term energies [B] (unweighted)
    history: dict[str, list[float]] = field(default_factory=dict)  # per logged step: "step", "total", each term
    seconds: float = 0.0


def _log(history: dict, step: int, total: torch.Tensor, energies: dict) -> None:
    history.setdefault("step", []).append(step)
    history.setdefault("total", []).append(float(total.detach().mean()))
    for name, value in energies.items():
        history.setdefault(name, []).append(float(value.detach().double().mean()))


def _check_params(params) -> None:
    for name, p in tensors(params).items():
        if not isinstance(p, torch.Tensor) or not p.is_leaf or not p.requires_grad:
            raise InputError(f"params['{name}']: expected a leaf torch tensor with requires_grad=True")


def minimize(objective: Objective, params, method: str = "adam", steps: int = 200,
             lr: float = 1e-2, log_every: int = 10, lr_schedule: Callable[[int], float] | None = None,
             cuda_graph: bool = False, callback: Callable[[int, dict], None] | None = None,
             progress: bool = False) -> Result:
    """Minimise ``objective`` over ``params`` (leaf tensors, updated in place: a dict of them or a dataclass of them,
``tensors``; the terms receive ``params`` as given) for ``steps`` iterations.

    ``lr_schedule(step) -> factor`` scales Adam's learning rate; ``callback(step, params)`` runs after each
    step (e.g. projections; not with ``cuda_graph``). Terms are logged every ``log_every`` steps (a device sync).
    """
    from tqdm import tqdm

    if method not in METHODS:
        raise InputError(f"expected one of {METHODS}, got '{method}'", parameter="method")
    if steps < 0 or log_every < 1:
        raise InputError(f"steps must be >= 0 and log_every >= 1, got {steps} and {log_every}")
    _check_params(params)
    if cuda_graph and (method != "adam" or callback is not None):
        raise InputError("only Adam without a callback can be captured (the step must replay as is)",
                         parameter="cuda_graph")
    values = list(tensors(params).values())
    history: dict[str, list[float]] = {}
    start = time.perf_counter()
    bar = tqdm(total=steps, desc=f"optimise ({method})", unit="step", disable=None if progress else True)
    if method == "lbfgs":
        optimiser = torch.optim.LBFGS(values, lr=lr, max_iter=1, line_search_fn="strong_wolfe")

        def closure():
            optimiser.zero_grad(set_to_none=False)
            total, _ = objective.evaluate(params)
            loss = total.sum()
            loss.backward()
            return loss

        for step in range(steps):
            optimiser.step(closure)
            if callback is not None:
                with torch.no_grad():
                    callback(step, params)
            if step % log_every == 0 or step == steps - 1:
                with torch.no_grad():
                    _log(history, step, *objective.evaluate(params))
            bar.update()
    elif cuda_graph:
        _minimize_graphed(objective, params, values, steps, lr, log_every, lr_schedule, history, bar)
    else:
        optimiser = torch.optim.Adam(values, lr=lr)
        for step in range(steps):
            if lr_schedule is not None:
                for group in optimiser.param_groups:
                    group["lr"] = lr * lr_schedule(step)
            optimiser.zero_grad(set_to_none=False)
            total, energies = objective.evaluate(params)
            total.sum().backward()
            optimiser.step()
            if callback is not None:
                with torch.no_grad():
                    callback(step, params)
            if step % log_every == 0 or step == steps - 1:
                _log(history, step, total, energies)
            bar.update()
    bar.close()
    with torch.no_grad():
        total, energies = objective.evaluate(params)
    return Result(_detached(params), total.detach(),
                  {k: v.detach() for k, v in energies.items()}, history, time.perf_counter() - start)


def _minimize_graphed(objective, params, values, steps, lr, log_every, lr_schedule, history, bar) -> None:
    """Adam with one iteration captured as a CUDA graph (torch.cuda.graph) and replayed ``steps`` times."""
    if not all(v.is_cuda for v in values):
        raise InputError("cuda_graph: every parameter must be a CUDA tensor")
    with torch_allocations(str(values[0].device)):
        _capture_and_replay(objective, params, values, steps, lr, log_every, lr_schedule, history, bar)


def _capture_and_replay(objective, params, values, steps, lr, log_every, lr_schedule, history, bar) -> None:
    lr_tensor = torch.tensor(lr, device=values[0].device)
    optimiser = torch.optim.Adam(values, lr=lr_tensor, capturable=True)
    side = torch.cuda.Stream()
    side.wait_stream(torch.cuda.current_stream())
    snapshot = [v.detach().clone() for v in values]
    with torch.cuda.stream(side):  # warm-up: allocate Adam's state and every kernel module before capture
        for _ in range(2):
            optimiser.zero_grad(set_to_none=False)
            objective.evaluate(params)[0].sum().backward()
            optimiser.step()
    torch.cuda.current_stream().wait_stream(side)
    with torch.no_grad():
        for v, s in zip(values, snapshot):
            v.copy_(s)
        for state in optimiser.state.values():
            for key in ("exp_avg", "exp_avg_sq"):
                state[key].zero_()
            state["step"].zero_()
    graph = torch.cuda.CUDAGraph()
    with torch.cuda.graph(graph, stream=side):  # the warm-up's stream: autograd nodes a term keeps stay on it
        optimiser.zero_grad(set_to_none=False)
        total, energies = objective.evaluate(params)
        total.sum().backward()
        optimiser.step()
    for step in range(steps):
        if lr_schedule is not None:
            lr_tensor.fill_(lr * lr_schedule(step))
        graph.replay()
        if step % log_every == 0 or step == steps - 1:
            _log(history, step, total, energies)
        bar.update()
