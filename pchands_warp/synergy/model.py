"""PCHands postural synergies (Puang et al. 2025): anchors -> CVAE -> PCA, end-effector alignment, encode, decode.

``SynergyModel.fit`` samples configurations of every manipulator (farthest-point from uniform candidates),
computes their 22 anchors in one FK launch, normalises each Cartesian axis to a unit Gaussian over the data
set, trains a conditional VAE (latent 10, weighted L1 + β KL + the transfer-coherence term of
``synergy_net.Coherence``) and fits PCA on the latent means, centred per manipulator: the synergy vector s is the
first k principal coordinates. PC1 is signed so that increasing s₁ closes the hand.

End-effector alignment (Puang et al. 2025): per round, s is swept along PC1, anchors are decoded for each manipulator
and for the reference set (Robotiq 2F-85, Google gripper, Kinova 3F, Armar hand), a rigid transform to the
reference mean is fitted by weighted SVD (fingertips and thumb weighted up), clipped (10°, 1 cm) and composed
into the manipulator's frame, and the CVAE is fine-tuned on the re-expressed anchors.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.core.transforms import quat_from_matrix, quat_multiply, quat_rotate
from pchands_warp.io.library import bundled_or_path, load_manipulator, recorded_path
from pchands_warp.kinematics.ik import solve_anchors
from pchands_warp.model.anchors import ANCHOR_WEIGHTS, aperture
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.synergy.data import Frame, raw_anchors, sample_configurations
from pchands_warp.synergy.options import SynergyFitOptions

REFERENCE_SET = ("robotiq_2f85", "google_gripper", "kinova_3f_right", "armar_hand_right")
FORMAT = "pchands_warp.synergy/2"
MAX_ROTATION_STEP = np.deg2rad(10.0)
MAX_TRANSLATION_STEP = 0.01
COHERENCE_WEIGHT = 3.0  # transfer-coherence term against the reconstruction (synergy_net.Coherence)


def weighted_rigid_fit(source: np.ndarray, target: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R [3, 3], t [3] minimising Σ w ‖R p + t − q‖² over points ``[N, 3]`` (weighted Kabsch, det R = +1)."""
    w = weights / weights.sum()
    ps, qs = w @ source, w @ target
    h = (source - ps).T @ ((target - qs) * w[:, None])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(vt.T @ u.T))
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return r, qs - r @ ps


def _clip_step(r: np.ndarray, t: np.ndarray) -> Frame:
    """The rigid step (R, t) as a Frame, its rotation angle and translation clipped to the per-round limits."""
    q = quat_from_matrix(r)
    q = q if q[3] >= 0 else -q
    angle = 2.0 * np.arccos(np.clip(q[3], -1.0, 1.0))
    if angle > MAX_ROTATION_STEP:
        axis = q[:3] / np.linalg.norm(q[:3])
        q = np.concatenate([axis * np.sin(MAX_ROTATION_STEP / 2), [np.cos(MAX_ROTATION_STEP / 2)]])
    norm = np.linalg.norm(t)
    return Frame(q, t * min(1.0, MAX_TRANSLATION_STEP / norm) if norm > 0 else t)


@dataclass
class SynergyModel:
    names: list[str]
    manipulators: list[Manipulator]
    net: object  # synergy_net.CVAE
    frames: list[Frame]
    norm_mean: np.ndarray  # [3]
    norm_std: np.ndarray  # [3]
    pca_mean: np.ndarray  # [M, latent]
    pca_components: np.ndarray  # [latent, latent], rows = principal directions
    pca_variance: np.ndarray  # [latent]
    k: int = 10
    history: dict = field(default_factory=dict)  # losses per epoch, alignment residuals per round

    # --- fitting -------------------------------------------------------------------------------------------
    @classmethod
    def fit(cls, manipulators, samples_per_manipulator: int = SynergyFitOptions.samples_per_manipulator,
            seed: int = SynergyFitOptions.seed, epochs: int = SynergyFitOptions.epochs,
            align_rounds: int = SynergyFitOptions.align_rounds, align_epochs: int = 10, k: int = 10,
            coherence: float = COHERENCE_WEIGHT, batch: int = 512, progress: bool = False) -> SynergyModel:
        """Fit on ``manipulators`` (names or ``Manipulator`` objects); see the module docstring."""
        from pchands_warp.core.seeding import torch_seeded
        from pchands_warp.synergy.net import CVAE, Coherence, train

        ms = [m if isinstance(m, Manipulator) else load_manipulator(m) for m in manipulators]
        names = [m.name for m in ms]
        if len(set(names)) != len(names):
            raise InputError(f"manipulators must be distinct, got {names}")
        configs = sample_configurations(ms, samples_per_manipulator, seed)
        raw = raw_anchors(ms, configs, device="cpu")
        with torch_seeded(seed):
            net = CVAE(len(ms))
        model = cls(names, ms, net, [Frame.identity() for _ in ms], np.zeros(3), np.ones(3),
                    np.zeros((len(ms), 10)), np.eye(10), np.ones(10), k, {"loss": [], "alignment_residual_mm": []})
        labels = np.repeat(np.arange(len(ms)), samples_per_manipulator)
        for round_ in range(align_rounds + 1):
            aligned = np.stack([f.apply(a) for f, a in zip(model.frames, raw)])
            flat = aligned.reshape(-1, 22, 3)
            model.norm_mean, model.norm_std = flat.reshape(-1, 3).mean(0), flat.reshape(-1, 3).std(0)
            x = ((flat - model.norm_mean) / model.norm_std).reshape(len(flat), 66)
            openings = aperture(flat).reshape(len(ms), -1)
            tie = Coherence(model.norm_mean, model.norm_std, openings.mean(1), openings.std(1) + 1e-9,
                            coherence) if coherence > 0 else None
            model.history["loss"] += train(model.net, x, labels, ANCHOR_WEIGHTS,
                                           epochs if round_ == 0 else align_epochs,
                                           seed + round_, batch=batch, coherence=tie, progress=progress)
            model._fit_pca(x, labels, openings.ravel())
            if round_ < align_rounds:
                residual = model._align_step()
                if residual is None:
                    break
                model.history["alignment_residual_mm"].append(residual)
        return model

    def _fit_pca(self, x: np.ndarray, labels: np.ndarray, openings: np.ndarray) -> None:
        mu = self._latent_means(x, labels)
        self.pca_mean = np.stack([mu[labels == i].mean(axis=0) for i in range(len(self.names))])
        centred = mu - self.pca_mean[labels]
        _, sv, vt = np.linalg.svd(centred, full_matrices=False)
        self.pca_components, self.pca_variance = vt, sv ** 2 / (len(mu) - 1)
        s1 = centred @ vt[0]
        if np.corrcoef(s1, openings)[0, 1] > 0:  # increasing s1 closes the hand
            self.pca_components[0] *= -1

    def _align_step(self) -> float | None:
        """One alignment round for every manipulator outside the reference set; the weighted RMS residual (mm)."""
        refs = [i for i, n in enumerate(self.names) if n in REFERENCE_SET]
        if not refs:
            return None
        sweep = self.pc1_sweep(11)
        ref_mean = np.mean([self.decode_anchors(self.names[i], sweep) for i in refs], axis=0).reshape(-1, 3)
        w = np.tile(ANCHOR_WEIGHTS, len(sweep))
        residuals = []
        for i, name in enumerate(self.names):
            if i in refs:
                continue
            source = self.decode_anchors(name, sweep).reshape(-1, 3)
            residuals.append(np.sqrt(np.average(np.sum((source - ref_mean) ** 2, axis=1), weights=w)))
            step = _clip_step(*weighted_rigid_fit(source, ref_mean, w))
            f = self.frames[i]
            self.frames[i] = Frame(quat_multiply(step.quat, f.quat), quat_rotate(step.quat, f.trans) + step.trans)
        return 1e3 * float(np.mean(residuals)) if residuals else 0.0

    # --- the maps ---------------------------------------------------------------------------------------------
    def index(self, manipulator) -> int:
        name = manipulator.name if isinstance(manipulator, Manipulator) else str(manipulator)
        if name not in self.names:
            raise InputError(f"manipulator '{name}' is not in this synergy model (it has: {', '.join(self.names)})")
        return self.names.index(name)

    def _one_hot(self, i: int, n: int):
        import torch

        return torch.nn.functional.one_hot(torch.full((n,), i, dtype=torch.int64), len(self.names)).float()

    def _latent_means(self, x: np.ndarray, labels: np.ndarray) -> np.ndarray:
        import torch

        with torch.no_grad():
            c = torch.nn.functional.one_hot(torch.as_tensor(labels, dtype=torch.int64), len(self.names)).float()
            return self.net.encode(torch.as_tensor(x, dtype=torch.float32), c)[0].double().numpy()

    def aligned_anchors(self, manipulator, q) -> np.ndarray:
        """Anchors ``[B, 22, 3]`` of ``q [B, dof]`` in the manipulator's aligned end-effector frame."""
        from pchands_warp.kinematics.fk import fk

        i = self.index(manipulator)
        return self.frames[i].apply(np.asarray(fk(self.manipulators[i], np.asarray(q, np.float32),
                                                  device="cpu").anchors,
                                               dtype=np.float64))

    def encode_anchors(self, manipulator, anchors: np.ndarray, k: int | None = None) -> np.ndarray:
        """Synergy vectors ``[B, k]`` of aligned anchors ``[B, 22, 3]``."""
        i, k = self.index(manipulator), k or self.k
        x = ((np.asarray(anchors, dtype=np.float64) - self.norm_mean) / self.norm_std).reshape(len(anchors), 66)
        mu = self._latent_means(x, np.full(len(x), i))
        return (mu - self.pca_mean[i]) @ self.pca_components[:k].T

    def encode(self, manipulator, q, k: int | None = None) -> np.ndarray:
        """q ``[B, dof]`` -> FK -> anchors -> CVAE encoder mean -> PCA -> s ``[B, k]``."""
        return self.encode_anchors(manipulator, self.aligned_anchors(manipulator, q), k)

    def decode_anchors(self, manipulator, s: np.ndarray) -> np.ndarray:
        """s ``[B, k']`` (k' ≤ 10, missing coordinates 0) -> inverse PCA -> decoder -> aligned anchors
        ``[B, 22, 3]``."""
        import torch

        i = self.index(manipulator)
        s = np.atleast_2d(np.asarray(s, dtype=np.float64))
        z = self.pca_mean[i] + s @ self.pca_components[:s.shape[1]]
        with torch.no_grad():
            x = self.net.decode(torch.as_tensor(z, dtype=torch.float32), self._one_hot(i, len(z))).double().numpy()
        return x.reshape(len(z), 22, 3) * self.norm_std + self.norm_mean

    def decode(self, manipulator, s: np.ndarray, iterations: int = 40) -> np.ndarray:
        """s ``[B, k]`` -> anchors -> joint angles ``[B, dof]`` by batched IK under the joint limits."""
        i = self.index(manipulator)
        targets = self.frames[i].inverse_apply(self.decode_anchors(manipulator, s))
        return solve_anchors(self.manipulators[i], targets, ANCHOR_WEIGHTS, iterations=iterations).q

    def pc1_sweep(self, n: int, span: float = 2.0) -> np.ndarray:
        """``[n, 1]`` synergy vectors from −span σ₁ (open) to +span σ₁ (closed) along PC1."""
        return np.linspace(-span, span, n)[:, None] * np.sqrt(self.pca_variance[0])

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        return self.pca_variance / self.pca_variance.sum()

    # --- files ---------------------------------------------------------------------------------------------------
    def save(self, path, overwrite: bool = False) -> Path:
        """One ``.pt`` of tensors and plain metadata (loads with ``torch.load(weights_only=True)``), written whole;
        an existing file is replaced only with ``overwrite``."""
        import torch

        from pchands_warp.io.files import atomic_path, check_output

        meta = {"format": FORMAT, "names": self.names, "sources": [recorded_path(m.source) for m in self.manipulators],
                "k": self.k, "history": self.history, "latent": self.net.latent}
        arrays = {"norm_mean": self.norm_mean, "norm_std": self.norm_std, "pca_mean": self.pca_mean,
                  "pca_components": self.pca_components, "pca_variance": self.pca_variance,
                  "frame_quat": np.stack([f.quat for f in self.frames]),
                  "frame_trans": np.stack([f.trans for f in self.frames])}
        payload = {"meta": json.dumps(meta), "state_dict": self.net.state_dict(),
                   "arrays": {k: torch.as_tensor(v) for k, v in arrays.items()}}
        path = check_output(path, ".pt", overwrite=overwrite)
        with atomic_path(path) as tmp:
            torch.save(payload, tmp)
        return path

    @classmethod
    def load(cls, path, manipulators=None) -> SynergyModel:
        """Read a model written by ``save``: a path, or the name of a bundled model (``"pchands17"``). Its
        manipulators are the bundled ones of the recorded names, or the loaded ``manipulators`` given here (the
        file's recorded sources are never opened: a model file cannot make this process read another file)."""
        import torch

        from pchands_warp.synergy.net import CVAE

        path = bundled_or_path(path, "synergy", "synergy model", ".pt")
        if not path.is_file():
            raise FileNotFoundError(f"{path}: not a synergy model file")
        try:
            payload = torch.load(path, weights_only=True)
            meta = json.loads(payload["meta"])
            found = meta.get("format")
        except Exception as err:  # torch and json raise many kinds on empty, truncated or foreign files
            raise FileFormatError(f"{path}: not a synergy model file ({type(err).__name__}: {err})") from err
        if found != FORMAT:
            raise FileFormatError(f"{path}: format '{found}' is not {FORMAT}")
        try:
            arrays, state = payload["arrays"], payload["state_dict"]
            names, k, latent = list(meta["names"]), int(meta["k"]), int(meta["latent"])
        except (KeyError, TypeError, ValueError) as err:
            raise FileFormatError(f"{path}: a model field is missing or malformed ({type(err).__name__}: "
                                  f"{err})") from err
        by_name = {m.name: m for m in (manipulators or [])}
        ms = [by_name[n] if n in by_name else _bundled(path, n) for n in names]
        a = _checked_arrays(path, arrays, len(ms), latent)
        net = CVAE(len(ms), latent)
        try:
            net.load_state_dict(state)
        except (RuntimeError, KeyError, TypeError) as err:
            raise FileFormatError(f"{path}: the network weights do not fit {len(ms)} manipulators and latent {latent} "
                             f"({type(err).__name__})") from err
        if not all(torch.isfinite(v).all() for v in net.state_dict().values()):
            raise FileFormatError(f"{path}: the network weights hold NaN or infinite values")
        frames = [Frame(q, t) for q, t in zip(a["frame_quat"], a["frame_trans"])]
        return cls(names, ms, net, frames, a["norm_mean"], a["norm_std"], a["pca_mean"], a["pca_components"],
                   a["pca_variance"], k, meta.get("history", {}))


def _bundled(path, name: str) -> Manipulator:
    try:
        return load_manipulator(name)
    except FileNotFoundError:
        raise InputError(f"{path}: manipulator '{name}' is not bundled; pass it loaded: "
                         f"SynergyModel.load(path, manipulators=[...])") from None


def _checked_arrays(path, arrays, n: int, latent: int) -> dict[str, np.ndarray]:
    """The model's arrays as float64, each of the shape the model needs and finite."""
    shapes = {"norm_mean": (3,), "norm_std": (3,), "pca_mean": (n, latent), "pca_components": (latent, latent),
              "pca_variance": (latent,), "frame_quat": (n, 4), "frame_trans": (n, 3)}
    out = {}
    for key, shape in shapes.items():
        if key not in arrays:
            raise FileFormatError(f"{path}: field '{key}' is missing")
        value = np.asarray(arrays[key].numpy(), dtype=np.float64)
        if value.shape != shape:
            raise FileFormatError(f"{path}: field '{key}' must have shape {list(shape)}, got {list(value.shape)}")
        if not np.all(np.isfinite(value)):
            raise FileFormatError(f"{path}: field '{key}' holds NaN or infinite values")
        out[key] = value
    return out
