"""The evaluations of Pham et al. (cleaning tasks) on a data set: reconstruction (Table 3), error against the number of
bases (Table 4), cross-task composition (Table 5), and the fit time of PCA + ProMP against ProMP in joint space (§4.2).

Errors are measured in the z-scored joint space of the library's PCA (every joint divided by its standard
deviation over the library segments), as the paper's percentages are: for each demonstration the mean squared
error over all phases and joints, then averaged over the demonstrations of a task, and over tasks.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from pchands_warp.core.errors import InputError
from pchands_warp.core.timing import best_of
from pchands_warp.primitives.compose import best_single, blend, product_of_experts
from pchands_warp.primitives.data import CleaningData
from pchands_warp.primitives.model import DEFAULT_SAMPLES, fit_synergy_promps, pad_by_task
from pchands_warp.primitives.pca import PCA
from pchands_warp.primitives.promp import ProMP

BASIS_COUNTS = (2, 3, 4, 5, 10, 15, 20, 25, 30, 35, 40)  # Pham et al. (cleaning tasks) Table 4
PLATEAU = 0.01  # the plateau starts where the error is within 1 % of the error at the most bases


def _per_demo(pred: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Mean squared error ``[N]`` of predictions against demonstrations, both ``[N, T, d]``."""
    return ((pred - z) ** 2).mean(axis=(-1, -2))


def _prepared(data: CleaningData, joints, samples: int):
    data = data.select(joints) if joints is not None else data
    return data, data.resampled(samples)


def reconstruction(data: CleaningData, library, joints=None, n_basis: int = 20, variance: float = 0.9,
                   samples: int = DEFAULT_SAMPLES) -> dict:
    """Per library task, the MSE of the mean trajectory of PCA + ProMP, of a ProMP in joint space and of the
    empirical mean against every demonstration; their overall means and residual standard deviations."""
    data, Y = _prepared(data, joints, samples)
    return _reconstruction(Y, data.task, list(library), n_basis, variance)


def _reconstruction(Y: np.ndarray, labels, library: list[str], n_basis: int, variance: float) -> dict:
    pca, promps = fit_synergy_promps(Y, labels, library, library, variance=variance, n_basis=n_basis)
    z = pca.standardise(Y)
    z_tasks, mask = pad_by_task(z, labels, library)  # [E, N, T, d]
    T = Y.shape[1]
    predictions = {
        "pca_promp": pca.standardise(pca.decode(promps.mean(T))),
        "promp": ProMP.fit(z_tasks, n_basis=n_basis, mask=mask).mean(T),
        "empirical": (z_tasks * mask[..., None, None]).sum(1) / mask.sum(1)[:, None, None],
    }
    rows, residual = {}, {}
    for method, pred in predictions.items():
        err = (pred[:, None] - z_tasks)[mask]  # [demos, T, d]
        per_demo = (err ** 2).mean(axis=(-1, -2))
        owner = np.repeat(np.arange(len(library)), mask.sum(1))
        rows[method] = {t: float(per_demo[owner == i].mean()) for i, t in enumerate(library)}
        residual[method] = float(err.std())
    return {"tasks": library, "n_components": pca.n_components,
            "mse": rows, "overall": {m: float(np.mean(list(r.values()))) for m, r in rows.items()},
            "residual_std": residual}


def error_vs_basis(data: CleaningData, library, joints=None, counts=BASIS_COUNTS, variance: float = 0.9,
                   samples: int = DEFAULT_SAMPLES) -> dict:
    """Overall reconstruction MSE of PCA + ProMP and of ProMP in joint space for each number of bases M, and the
    smallest M of the plateau of each (within ``PLATEAU`` of the error at the largest M)."""
    data, Y = _prepared(data, joints, samples)
    rows = [_reconstruction(Y, data.task, list(library), m, variance)["overall"] for m in counts]
    out = {"n_basis": list(counts)}
    for method in ("pca_promp", "promp"):
        errors = np.array([r[method] for r in rows])
        out[method] = errors.tolist()
        out[f"{method}_plateau"] = int(np.array(counts)[np.argmax(errors <= errors[-1] * (1 + PLATEAU))])
    return out


def composition(data: CleaningData, library, joints=None, n_basis: int = 20, variance: float = 0.9,
                samples: int = DEFAULT_SAMPLES, ridge: float = 1e-3) -> dict:
    """Every demonstration of every task outside the library, approximated from the library's experts in the PCA
    space (best single expert, convex blend of expert means, product of experts with uniform activations),
    decoded and compared in the z-scored joint space: MSE and RMSE per task, blend weights, chosen experts."""
    data, Y = _prepared(data, joints, samples)
    library = list(library)
    held_out = [t for t in data.tasks if t not in library]
    if not held_out:
        raise InputError(f"{data.source}: every task is in the library; composition needs held-out tasks")
    pca, experts = fit_synergy_promps(Y, data.task, library, library, variance=variance, n_basis=n_basis)
    T = Y.shape[1]
    means = experts.mean(T)  # [E, T, k]
    poe = product_of_experts(experts).mean(T)  # [T, k]
    out = {"library": library, "tasks": {}}
    for task in held_out:
        rows = data.indices(task)
        z = pca.standardise(Y[rows])
        target = pca.encode(Y[rows])
        chosen, single = best_single(means, target)
        weights, mixed = blend(means, target, ridge=ridge)
        row = {}
        for method, s in (("best_single", single), ("blend", mixed), ("poe", np.broadcast_to(poe, target.shape))):
            mse = _per_demo(pca.standardise(pca.decode(s)), z)
            row[method] = {"mse": float(mse.mean()), "rmse": float(np.sqrt(mse).mean())}
        row["blend_weights"] = dict(zip(library, weights.mean(0).round(3).tolist()))
        row["best_single_expert"] = library[int(np.bincount(chosen, minlength=len(library)).argmax())]
        out["tasks"][task] = row
    out["overall"] = {m: {k: float(np.mean([r[m][k] for r in out["tasks"].values()])) for k in ("mse", "rmse")}
                      for m in ("best_single", "blend", "poe")}
    return out


def variance_curve(data: CleaningData, library, joints=None, samples: int = DEFAULT_SAMPLES) -> dict:
    """Cumulative explained variance of the PCA on the library's segments, and the components for 80/90/95 %."""
    data, Y = _prepared(data, joints, samples)
    pca = PCA.fit(Y[np.isin(data.task, list(library))], n_components=len(data.joint_names))
    cumulative = np.cumsum(pca.explained_variance_ratio)
    return {"cumulative": cumulative.tolist(),
            **{f"k{int(100 * v)}": int(np.sum(cumulative < v - 1e-12)) + 1 for v in (0.8, 0.9, 0.95)}}


def fit_times(data: CleaningData, library, joints=None, n_basis: int = 20, variance: float = 0.9,
              samples: int = DEFAULT_SAMPLES, repeats: int = 5) -> dict:
    """Best-of-``repeats`` seconds to fit every task's ProMP on PC scores (PCA included) and in joint space."""
    data, Y = _prepared(data, joints, samples)
    Yt = torch.as_tensor(Y)

    def pca_promp():
        fit_synergy_promps(Yt, data.task, data.tasks, list(library), variance=variance, n_basis=n_basis)

    def joint_space():
        padded, mask = pad_by_task(Yt, data.task, data.tasks)
        ProMP.fit(padded, n_basis=n_basis, mask=mask)

    return {"pca_promp_s": best_of(pca_promp, repeats, budget_s=math.inf),
            "promp_joint_space_s": best_of(joint_space, repeats, budget_s=math.inf), "tasks": len(data.tasks)}
