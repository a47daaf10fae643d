"""`pchands profile primitives`: the pipeline of Pham et al. (cleaning tasks), at its size, against movement_primitives
in the same run.

Ours, from the time-normalised segments: PCA on the library tasks, one ProMP per task on the PC scores (one
batched call), their mean trajectories, and the composition of every held-out demonstration (best single,
convex blend, product of experts). movement_primitives, as a user of it writes the paper's procedure: a numpy
PCA, then per task a ``ProMP`` whose weights come from ``weights`` per demonstration, ``np.cov`` over them and
``mean_trajectory`` — once on the PC scores and once in joint space. Ours is timed best of ``repeats``, the
baselines once (they take seconds).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Iterator

import numpy as np
import torch

from pchands_warp.core.timing import best_of
from pchands_warp.primitives.compose import best_single, blend, product_of_experts
from pchands_warp.primitives.data import LIBRARY, load_cleaning_data
from pchands_warp.primitives.model import DEFAULT_SAMPLES, fit_synergy_promps, pad_by_task
from pchands_warp.primitives.options import PrimitiveFitOptions
from pchands_warp.primitives.promp import ProMP
from pchands_warp.profiling.options import PrimitivesProfile


def _fit(Y: torch.Tensor, labels: list[str], tasks: list[str], library: list[str], n_basis: int):
    """PCA on the library, one ProMP per task on the scores, and their mean trajectories."""
    pca, promps = fit_synergy_promps(Y, labels, tasks, library, n_basis=n_basis)
    return pca, promps, promps.mean(Y.shape[1])


def _pipeline(Y: torch.Tensor, labels: list[str], tasks: list[str], library: list[str], n_basis: int) -> None:
    """``_fit``, then every held-out demonstration composed from the library's experts three ways."""
    pca, promps, means = _fit(Y, labels, tasks, library, n_basis)
    experts = [tasks.index(t) for t in library]
    targets = pca.encode(Y[torch.as_tensor(~np.isin(labels, library), device=Y.device)])
    best_single(means[experts], targets)
    blend(means[experts], targets)
    product_of_experts(promps[experts]).mean(Y.shape[1])


def _reference(Y: np.ndarray, labels: list[str], tasks: list[str], n_basis: int, library=None) -> None:
    """movement_primitives per task, on the scores of a numpy PCA of the library (``library`` given) or on ``Y``."""
    from movement_primitives.promp import ProMP as Reference

    if library is not None:
        X = Y[np.isin(labels, library)].reshape(-1, Y.shape[2])
        mean, std = X.mean(0), X.std(0)
        values, vectors = np.linalg.eigh(np.cov((X - mean) / std, rowvar=False))
        k = int(np.sum(np.cumsum(values[::-1]) / values.sum() < 0.9)) + 1
        Y = (Y - mean) / std @ vectors[:, ::-1][:, :k]
    t = np.linspace(0.0, 1.0, Y.shape[1])
    for task in tasks:
        demos = Y[np.array(labels) == task]
        ref = Reference(Y.shape[2], n_basis)
        w = np.stack([ref.weights(t.copy(), y) for y in demos])
        ref.from_weight_distribution(w.mean(0), np.cov(w, rowvar=False))
        ref.mean_trajectory(t.copy())


def profile_primitives(data=None, repeats: int = PrimitivesProfile.repeats, n_basis: int = PrimitiveFitOptions.n_basis,
                       device: str | None = None) -> Iterator[dict]:
    """Rows: loading and time normalisation, our pipeline and fits, and the movement_primitives baselines; yields
    each row as soon as it and the baseline it is compared with are measured (all of ours is timed first, then
    each baseline)."""
    from pchands_warp.core.device import resolve_device

    device = resolve_device(device)
    start = time.perf_counter()
    d = load_cleaning_data(data)
    Y_np = d.resampled(DEFAULT_SAMPLES)
    yield {"what": f"load + time-normalise {len(d)} segments (cubic spline)", "seconds": time.perf_counter() - start}
    library = [t for t in LIBRARY if t in d.tasks] or d.tasks
    Y = torch.as_tensor(Y_np, device=device)
    size = f"{len(d.tasks)} tasks x {len(d) // len(d.tasks)} demos x {DEFAULT_SAMPLES} x {Y.shape[2]}, M = {n_basis}"
    sync = torch.cuda.synchronize if Y.is_cuda else (lambda: None)

    def fit():
        _fit(Y, d.task, d.tasks, library, n_basis)
        sync()

    def pipeline():
        _pipeline(Y, d.task, d.tasks, library, n_basis)
        sync()

    def joint_space():
        padded, mask = pad_by_task(Y, d.task, d.tasks)
        ProMP.fit(padded, n_basis=n_basis, mask=mask).mean(Y.shape[1])
        sync()

    ours = {name: best_of(fn, repeats, budget_s=math.inf)
            for name, fn in (("fit", fit), ("pipeline", pipeline), ("joint", joint_space))}
    start = time.perf_counter()
    _reference(Y_np, d.task, d.tasks, n_basis, library)
    on_scores = time.perf_counter() - start
    yield {"what": f"ours ({device}): PCA + ProMP per task, mean trajectories; {size}", "seconds": ours["fit"],
           "vs": on_scores / ours["fit"]}
    yield {"what": f"ours ({device}): the same + composition of {int(np.sum(~np.isin(d.task, library)))} held-out "
           "demos", "seconds": ours["pipeline"], "vs": on_scores / ours["pipeline"]}
    yield {"what": "movement_primitives: numpy PCA + ProMP per task on the PC scores", "seconds": on_scores}
    start = time.perf_counter()
    _reference(Y_np, d.task, d.tasks, n_basis)
    in_joints = time.perf_counter() - start
    yield {"what": f"ours ({device}): ProMP per task in joint space, mean trajectories", "seconds": ours["joint"],
           "vs": in_joints / ours["joint"]}
    yield {"what": "movement_primitives: ProMP per task in joint space", "seconds": in_joints}


def format_primitives_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The rows as table lines, the header first, then one line per row as ``rows`` yields it; the speed-up is
    movement_primitives' time over ours on the same work."""
    yield f"{'what':<92} {'seconds':>9} {'speed-up':>9}"
    for r in rows:
        vs = f"{r['vs']:>8.0f}x" if "vs" in r else ""
        yield f"{r['what']:<92} {r['seconds']:>9.4f} {vs}"
