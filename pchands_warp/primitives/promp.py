"""Probabilistic movement primitives over the phase [0, 1] (Paraschos et al. 2013; Pham et al. (cleaning tasks) §3.5),
batched in torch.

A ProMP is a Gaussian over basis weights, w ~ N(μ_w, Σ_w), with y_j(φ) = Φ(φ) w_j for every dimension j
(Pham et al. (cleaning tasks) eq. 1). Weights are laid out dimension-major — the M weights of dimension 0, then
dimension 1, … — as movement_primitives does: ``weight_mean [*B, d·M]``, ``weight_cov [*B, d·M, d·M]``, where ``*B`` are
batch dimensions (one ProMP per task of a library, for instance). Everything is closed form and runs on the device
of the tensors it was fitted from; a ProMP fitted from numpy answers in numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

from pchands_warp.core.errors import InputError
from pchands_warp.primitives.basis import Basis
from pchands_warp.primitives.tensors import as_tensor, output

BASES = ("gaussian", "movement_primitives")
DEFAULT_RIDGE = {"gaussian": 1e-6, "movement_primitives": 1e-12}  # movement_primitives' ``weights(lmbda=1e-12)``


@dataclass(frozen=True)
class ProMP:
    weight_mean: torch.Tensor  # [*B, d·M]
    weight_cov: torch.Tensor  # [*B, d·M, d·M]
    n_dims: int
    basis: Basis
    duration: float = 1.0  # seconds from phase 0 to phase 1
    numpy: bool = False  # fitted from numpy: results come back as numpy

    # --- fitting ------------------------------------------------------------------------------------------------
    @classmethod
    def fit(cls, Y, n_basis: int = 20, width: float | None = None, ridge: float | None = None,
            basis: str = "gaussian", mask=None, duration: float = 1.0) -> ProMP:
        """Fit from demonstrations ``Y [*B, N, T, d]`` sampled uniformly over the phase [0, 1].

        Per demonstration the weights are the ridge solution w = (ΦᵀΦ + λI)⁻¹ Φᵀ y (Pham et al. (cleaning tasks) §3.5);
        μ_w is their mean and Σ_w their sample covariance (``np.cov``, N − 1) over the N demonstrations, per batch
        entry. ``mask [*B, N]`` (bool) marks which demonstrations exist where batch entries have fewer.
        ``basis="gaussian"``: ``width`` (σ, phase units; default movement_primitives' width) and ``ridge``
        (default 1e-6) are free. ``basis="movement_primitives"``: its conventions exactly (width from the 0.7
        overlap, ridge 1e-12), for users switching from it.
        """
        if basis not in BASES:
            raise InputError(f"basis must be one of {', '.join(BASES)}, got '{basis}'")
        if basis == "movement_primitives" and (width is not None or ridge is not None):
            raise InputError("basis='movement_primitives' fixes width and ridge; use basis='gaussian' to set them")
        numpy = not isinstance(Y, torch.Tensor)
        Y = as_tensor("Y", Y)
        if Y.ndim < 3:
            raise InputError(f"Y: expected shape [*B, N, T, d], got {list(Y.shape)}")
        *batch, n, steps, d = Y.shape
        b = Basis.make(n_basis, width)
        lam = DEFAULT_RIDGE[basis] if ridge is None else float(ridge)
        phi = b.values(torch.linspace(0.0, 1.0, steps, dtype=Y.dtype, device=Y.device))  # [T, M]
        gram = phi.T @ phi + lam * torch.eye(b.n_basis, dtype=Y.dtype, device=Y.device)
        projection = torch.linalg.solve(gram, phi.T)  # [M, T]
        w = torch.einsum("mt,...ntj->...njm", projection, Y).reshape(*batch, n, d * b.n_basis)
        m = torch.ones(*batch, n, dtype=Y.dtype, device=Y.device) if mask is None else \
            torch.as_tensor(mask, device=Y.device).to(Y.dtype).expand(*batch, n)
        count = m.sum(-1)
        if bool((count < 2).any()):
            raise InputError("every ProMP needs at least two demonstrations")
        mean = (m[..., None] * w).sum(-2) / count[..., None]
        centred = (w - mean[..., None, :]) * m[..., None]
        cov = centred.transpose(-1, -2) @ centred / (count - 1)[..., None, None]
        return cls(mean, cov, d, b, float(duration), numpy)

    # --- shape and selection ------------------------------------------------------------------------------------
    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.weight_mean.shape[:-1])

    def __getitem__(self, index) -> ProMP:
        """The ProMP(s) at ``index`` of the batch dimensions (e.g. one task of a library)."""
        return replace(self, weight_mean=self.weight_mean[index], weight_cov=self.weight_cov[index])

    def _out(self, x: torch.Tensor):
        return output(x, self.numpy)

    def _phases(self, T) -> torch.Tensor:
        like = self.weight_mean
        if isinstance(T, int):
            return torch.linspace(0.0, 1.0, T, dtype=like.dtype, device=like.device)
        return as_tensor("phase", T, like).reshape(-1)

    def _rows(self, phase: torch.Tensor, derivative: int) -> torch.Tensor:
        """Φ ``[K, M]`` (positions) or dΦ/dt = dΦ/dφ / duration (velocities, per second) at ``phase [K]``."""
        if derivative == 0:
            return self.basis.values(phase)
        if derivative == 1:
            return self.basis.derivatives(phase) / self.duration
        raise InputError(f"derivative must be 0 (positions) or 1 (velocities), got {derivative}")

    def _weights(self, w: torch.Tensor) -> torch.Tensor:
        return w.reshape(*w.shape[:-1], self.n_dims, self.basis.n_basis)

    # --- trajectories ---------------------------------------------------------------------------------------------
    def mean(self, T=100, derivative: int = 0):
        """Mean trajectory ``[*B, T, d]`` at T phases evenly over [0, 1], or at the phases of an array ``T``;
        ``derivative=1``: its velocity per second."""
        phi = self._rows(self._phases(T), derivative)
        return self._out(torch.einsum("tm,...jm->...tj", phi, self._weights(self.weight_mean)))

    def cov(self, T=100, derivative: int = 0):
        """Covariance of the state at each phase, ``[*B, T, d, d]`` (Φ(φ) Σ_w Φ(φ)ᵀ per phase)."""
        phi = self._rows(self._phases(T), derivative)
        m = self.basis.n_basis
        sigma = self.weight_cov.reshape(*self.batch_shape, self.n_dims, m, self.n_dims, m)
        return self._out(torch.einsum("tm,...jmkn,tn->...tjk", phi, sigma, phi))

    def var(self, T=100, derivative: int = 0):
        """Variance ``[*B, T, d]`` of every dimension at each phase (the diagonal of ``cov``, clipped at 0)."""
        phi = self._rows(self._phases(T), derivative)
        m = self.basis.n_basis
        sigma = self.weight_cov.reshape(*self.batch_shape, self.n_dims, m, self.n_dims, m)
        diag = torch.diagonal(sigma, dim1=-4, dim2=-2)  # [*B, M, M, d]
        return self._out(torch.einsum("tm,...mnj,tn->...tj", phi, diag, phi).clamp_min(0.0))

    def mean_trajectory(self, t):
        """movement_primitives' name: the mean ``[len(t), d]`` at phases ``t`` (batch dimensions first)."""
        return self.mean(t)

    def var_trajectory(self, t):
        """movement_primitives' name: the variance ``[len(t), d]`` at phases ``t`` (batch dimensions first)."""
        return self.var(t)

    def sample(self, n: int, T=100, seed: int = 0):
        """``n`` trajectories ``[*B, n, T, d]`` from the weight distribution (seeded; Σ_w may be singular)."""
        like = self.weight_mean
        values, vectors = torch.linalg.eigh(self.weight_cov)
        root = vectors * values.clamp_min(0.0).sqrt()[..., None, :]  # Σ_w = root rootᵀ
        g = torch.Generator(device=like.device).manual_seed(int(seed))
        z = torch.randn(*self.batch_shape, n, like.shape[-1], generator=g, dtype=like.dtype, device=like.device)
        w = self.weight_mean[..., None, :] + z @ root.transpose(-1, -2)
        return self._out(torch.einsum("tm,...sjm->...stj", self.basis.values(self._phases(T)), self._weights(w)))

    # --- adaptation ------------------------------------------------------------------------------------------------
    def condition(self, phase, y, cov=None, observe=None, derivative: int = 0) -> ProMP:
        """Condition on observations at one or several phases at once (Paraschos et al. 2013 eqs. 5–6).

        ``phase``: a scalar or ``[K]``; ``y``: ``[o]`` or ``[K, o]`` (batch dimensions first broadcast with the
        ProMP's) with o = d, or the rows of ``observe`` (``[o, d]``, or ``[K, o, d]`` one per phase: a linear map
        of the state, e.g. one joint of a PCA decode); ``cov``: None (exact), a variance, ``[o, o]`` or
        ``[K, o, o]``; ``derivative=1`` observes velocities per second (start and end states with velocities are
        two calls). Returns a new ProMP:
        μ' = μ + Σ Hᵀ (R + H Σ Hᵀ)⁻¹ (y − H μ), Σ' = Σ − Σ Hᵀ (R + H Σ Hᵀ)⁻¹ H Σ.
        """
        like = self.weight_mean
        phases = as_tensor("phase", phase, like).reshape(-1)  # never a count: condition(1, y) is the end state
        k = len(phases)
        a = torch.eye(self.n_dims, dtype=like.dtype, device=like.device) if observe is None else \
            as_tensor("observe", observe, like)
        a = a.expand(k, *a.shape) if a.ndim == 2 else a
        if a.ndim != 3 or a.shape[0] != k or a.shape[2] != self.n_dims:
            raise InputError(f"expected [o, {self.n_dims}] or [{k}, o, {self.n_dims}], got {list(a.shape)}",
                             parameter="observe")
        o = a.shape[1]
        y = as_tensor("y", y, like)
        y = y[..., None, :] if _is_scalar(phase) and y.ndim >= 1 else y
        if y.ndim < 2 or tuple(y.shape[-2:]) != (k, o):
            raise InputError(f"expected shape [{k}, {o}] for {k} phase(s) and {o} observed value(s), "
                             f"got {list(y.shape)}", parameter="y")
        y = y.reshape(*y.shape[:-2], k * o)
        h = torch.einsum("km,krj->krjm", self._rows(phases, derivative), a).reshape(k * o, -1)  # [K·o, d·M]
        r = self._noise(cov, k, o)
        hs = h @ self.weight_cov  # [*B, K·o, d·M]
        s = hs @ h.T + r
        gain_t = torch.linalg.solve(s, hs)  # (R + HΣHᵀ)⁻¹ H Σ
        innovation = y - self.weight_mean @ h.T
        mean = self.weight_mean + torch.einsum("...k,...kw->...w", innovation, gain_t)
        cov = self.weight_cov - hs.transpose(-1, -2) @ gain_t
        return replace(self, weight_mean=mean, weight_cov=cov)

    def _noise(self, cov, k: int, o: int) -> torch.Tensor:
        """The observation covariance R ``[K·o, K·o]``: block diagonal over the K via points."""
        like = self.weight_mean
        if cov is None:
            return torch.zeros(k * o, k * o, dtype=like.dtype, device=like.device)
        c = as_tensor("cov", cov, like)
        if c.ndim == 0:
            c = c * torch.eye(o, dtype=like.dtype, device=like.device)
        if c.shape == (o, o):
            c = c.expand(k, o, o)
        if c.shape != (k, o, o):
            raise InputError(f"expected a variance, [{o}, {o}] or [{k}, {o}, {o}], got {list(c.shape)}",
                             parameter="cov")
        return torch.block_diag(*c)

    def time_scaled(self, factor: float) -> ProMP:
        """The same distribution over the phase, executed ``factor`` times slower (duration × factor)."""
        if not factor > 0:
            raise InputError(f"time-scaling factor must be > 0, got {factor}")
        return replace(self, duration=self.duration * float(factor))


def _is_scalar(x) -> bool:
    return isinstance(x, (int, float)) or (hasattr(x, "ndim") and x.ndim == 0)
