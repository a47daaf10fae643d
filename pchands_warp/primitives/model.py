"""A library of cleaning primitives: one PCA synergy space and one ProMP per task on its PC scores
(Pham et al. (cleaning tasks) §3.4–3.5).

``PrimitiveModel.fit`` time-normalises every segment, fits the PCA on the segments of the library tasks (the
paper's five training tasks where the data has them), projects every segment onto it and fits one ProMP per task
on the score trajectories in one batched call. Joint via points are linear observations of the scores
(q_j = mean_j + D_j s), so conditioning a joint stays exact in the score space.

Files: one ``.pt`` of tensors with JSON metadata (``torch.load(weights_only=True)``, no pickles), written whole.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.io.files import atomic_path, check_output
from pchands_warp.primitives.basis import Basis
from pchands_warp.primitives.data import LIBRARY, CleaningData
from pchands_warp.primitives.options import PrimitiveFitOptions
from pchands_warp.primitives.pca import PCA
from pchands_warp.primitives.promp import ProMP

FORMAT = "pchands_warp.primitives/1"
DEFAULT_SAMPLES = PrimitiveFitOptions.samples  # phases per time-normalised segment


def pad_by_task(Y, labels: list[str], tasks: list[str]):
    """Segments ``[N, T, d]`` (numpy or torch) grouped by task: ``[n_tasks, N_max, T, d]``, zero padded, and the
    mask ``[n_tasks, N_max]`` of real segments."""
    groups = [np.flatnonzero(np.array(labels) == t) for t in tasks]
    width = max(len(g) for g in groups)
    index = np.stack([np.pad(g, (0, width - len(g))) for g in groups])  # padding repeats segment 0, then masked
    mask = np.arange(width) < np.array([len(g) for g in groups])[:, None]
    if isinstance(Y, torch.Tensor):
        keep = torch.as_tensor(mask, device=Y.device)
        return Y[torch.as_tensor(index, device=Y.device)] * keep[..., None, None], keep
    return np.asarray(Y)[index] * mask[..., None, None], mask


def fit_synergy_promps(Y: np.ndarray, labels: list[str], tasks: list[str], library: list[str], variance: float = 0.9,
                       n_components: int | None = None, n_basis: int = 20, width: float | None = None,
                       ridge: float | None = None) -> tuple[PCA, ProMP]:
    """PCA on the library's segments of ``Y [N, T, d]``, then one ProMP per task of ``tasks`` on the scores,
    batched ``[n_tasks]`` (``labels [N]`` names each segment's task)."""
    pca = PCA.fit(Y[np.isin(labels, library)], n_components=n_components, variance=variance)
    scores, mask = pad_by_task(pca.encode(Y), labels, tasks)
    return pca, ProMP.fit(scores, n_basis=n_basis, width=width, ridge=ridge, mask=mask)


@dataclass
class PrimitiveModel:
    joint_names: list[str]
    tasks: list[str]  # one ProMP per task, in this order
    library: list[str]  # the expert tasks: the PCA is fitted on their segments
    pca: PCA
    promps: ProMP  # batch [n_tasks], on PC scores, over the phase (duration 1)
    durations: np.ndarray  # [n_tasks] mean segment duration, seconds
    meta: dict = field(default_factory=dict)  # data source and digest, fit settings

    @classmethod
    def fit(cls, data: CleaningData, joints=None, library=None, variance: float = PrimitiveFitOptions.variance,
            n_components: int | None = None, n_basis: int = PrimitiveFitOptions.n_basis, width: float | None = None,
            ridge: float | None = None, samples: int = DEFAULT_SAMPLES) -> PrimitiveModel:
        """Fit on ``data`` (restricted to ``joints`` if given); ``library`` defaults to the paper's five training
        tasks where present, else every task. See the module docstring."""
        digest = data.digest()  # of the data as given, before any joint selection
        data = data.select(joints) if joints is not None else data
        library = list(library) if library is not None else [t for t in LIBRARY if t in data.tasks] or data.tasks
        missing = [t for t in library if t not in data.tasks]
        if missing:
            raise InputError(f"{data.source}: library task(s) {', '.join(missing)} not in the data")
        pca, promps = fit_synergy_promps(data.resampled(samples), data.task, data.tasks, library, variance=variance,
                                         n_components=n_components, n_basis=n_basis, width=width, ridge=ridge)
        durations = np.array([data.durations[data.indices(t)].mean() for t in data.tasks])
        meta = {"data_source": data.source, "data_digest": digest, "samples": samples, "variance": variance,
                "ridge": ridge}
        return cls(list(data.joint_names), data.tasks, library, pca, promps, durations, meta)

    def index(self, task: str) -> int:
        if task not in self.tasks:
            raise InputError(f"no task '{task}' in this model (it has: {', '.join(self.tasks)})")
        return self.tasks.index(task)

    def promp(self, task: str) -> ProMP:
        """The ProMP of ``task`` on PC scores, its duration the task's mean segment duration."""
        i = self.index(task)
        return replace(self.promps[i], duration=float(self.durations[i]))

    def joints(self, scores):
        """Scores ``[..., k]`` -> joint angles ``[..., d]`` (rad)."""
        return self.pca.decode(scores)

    def condition_joints(self, promp: ProMP, via, std: float = 0.01) -> ProMP:
        """``promp`` (on scores) conditioned on joint via points ``[(phase, joint name, radians), …]`` at once,
        each with standard deviation ``std`` (rad)."""
        if not via:
            return promp
        rows = []
        for phase, joint, _ in via:
            if joint not in self.joint_names:
                raise InputError(f"via point: no joint '{joint}' in this model (it has: {', '.join(self.joint_names)})")
            if not 0.0 <= phase <= 1.0:
                raise InputError(f"via point: phase must be in [0, 1], got {phase}")
            rows.append(self.joint_names.index(joint))
        observe = self.pca.decode_matrix[rows][:, None, :]  # [K, 1, k]
        y = torch.tensor([[value] for _, _, value in via], dtype=self.pca.mean.dtype) - self.pca.mean[rows, None]
        return promp.condition([phase for phase, _, _ in via], y, std ** 2, observe=observe)

    # --- files -----------------------------------------------------------------------------------------------------
    def save(self, path, overwrite: bool = False) -> Path:
        """The model as one ``.pt`` (tensors and JSON metadata, no pickles), whole or not at all."""
        meta = {"format": FORMAT, "joint_names": self.joint_names, "tasks": self.tasks, "library": self.library,
                "n_basis": self.promps.basis.n_basis, "width": self.promps.basis.width, **self.meta}
        arrays = {"pca_mean": self.pca.mean, "pca_scale": self.pca.scale, "pca_components": self.pca.components,
                  "pca_variance": self.pca.variance, "weight_mean": self.promps.weight_mean,
                  "weight_cov": self.promps.weight_cov, "durations": torch.as_tensor(self.durations)}
        path = check_output(path, ".pt", overwrite=overwrite)
        with atomic_path(path) as tmp:
            torch.save({"meta": json.dumps(meta), "arrays": {k: v.detach().cpu() for k, v in arrays.items()}}, tmp)
        return path

    @classmethod
    def load(cls, path) -> PrimitiveModel:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such model file")
        try:
            payload = torch.load(path, weights_only=True)
            meta, a = json.loads(payload["meta"]), payload["arrays"]
        except (OSError, RuntimeError, KeyError, TypeError, ValueError, EOFError, pickle.UnpicklingError) as err:
            raise FileFormatError(f"{path}: not a primitives model file (expected a .pt written by "
                             f"`pchands primitives fit`; "
                             f"{type(err).__name__})") from err
        if meta.get("format") != FORMAT:
            raise FileFormatError(f"{path}: format '{meta.get('format')}' is not {FORMAT}")
        pca = PCA(a["pca_mean"], a["pca_scale"], a["pca_components"], a["pca_variance"], numpy=True)
        promps = ProMP(a["weight_mean"], a["weight_cov"], pca.n_components, Basis(meta["n_basis"], meta["width"]),
                       numpy=True)
        keep = {k: v for k, v in meta.items() if k not in ("format", "joint_names", "tasks", "library", "n_basis",
                                                           "width")}
        return cls(meta["joint_names"], meta["tasks"], meta["library"], pca, promps, a["durations"].numpy(), keep)
