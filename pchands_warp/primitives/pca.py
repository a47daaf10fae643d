"""PCA of z-scored joint angles: the synergy space of Pham et al. (cleaning tasks) §3.4 and §4.1.

Every joint is centred and divided by its standard deviation over the data (population std; a joint that never
moves keeps scale 1), then the principal directions are the eigenvectors of their covariance (the joints'
correlation matrix).
Scores s = ((q − mean) / scale) Vₖᵀ; the decode q = mean + scale · (s Vₖ) is the inverse on the k-dimensional
subspace. Each component is signed so that its largest loading is positive.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from pchands_warp.core.errors import InputError
from pchands_warp.primitives.tensors import as_tensor, output


@dataclass(frozen=True)
class PCA:
    mean: torch.Tensor  # [d] per joint, radians
    scale: torch.Tensor  # [d] per joint standard deviation, radians
    components: torch.Tensor  # [k, d] orthonormal rows in the z-scored joint space
    variance: torch.Tensor  # [d] variance along every principal direction (z-scored units), descending
    numpy: bool = False

    @classmethod
    def fit(cls, X, n_components: int | None = None, variance: float = 0.9) -> PCA:
        """Fit on joint samples ``X [..., d]`` (leading dimensions pooled). Keeps ``n_components`` if given, else
        the fewest components whose cumulative explained variance reaches ``variance``."""
        numpy = not isinstance(X, torch.Tensor)
        X = as_tensor("X", X)
        d = X.shape[-1]
        flat = X.reshape(-1, d)
        if len(flat) < 2:
            raise InputError(f"X: PCA needs at least two samples, got {len(flat)}")
        mean = flat.mean(0)
        std = flat.std(0, correction=0)
        scale = torch.where(std > 1e-12, std, torch.ones_like(std))
        z = (flat - mean) / scale
        values, vectors = torch.linalg.eigh(z.T @ z / (len(flat) - 1))  # the correlation matrix, ascending
        var, vt = values.flip(0).clamp_min(0.0), vectors.flip(1).T
        if n_components is None:
            if not 0 < variance <= 1:
                raise InputError(f"variance threshold must be in (0, 1], got {variance}")
            ratio = torch.cumsum(var, 0) / var.sum()
            n_components = int((ratio < variance - 1e-12).sum()) + 1
        if not 1 <= n_components <= d:
            raise InputError(f"n_components must be between 1 and {d}, got {n_components}")
        comps = vt[:n_components]
        signs = torch.sign(comps.gather(1, comps.abs().argmax(1, keepdim=True)))
        return cls(mean, scale, comps * signs, var, numpy)

    @property
    def n_components(self) -> int:
        return self.components.shape[0]

    @property
    def explained_variance_ratio(self):
        """``[d]``: the share of the z-scored variance along each principal direction."""
        return output(self.variance / self.variance.sum(), self.numpy)

    def standardise(self, q):
        """z-scored joints ``[..., d]``."""
        return output((as_tensor("q", q, self.mean) - self.mean) / self.scale, not isinstance(q, torch.Tensor))

    def encode(self, q):
        """Joint angles ``[..., d]`` (radians) -> scores ``[..., k]``."""
        z = (as_tensor("q", q, self.mean) - self.mean) / self.scale
        return output(z @ self.components.T, not isinstance(q, torch.Tensor))

    def decode(self, s):
        """Scores ``[..., k]`` -> joint angles ``[..., d]`` (radians)."""
        q = self.mean + (as_tensor("s", s, self.mean) @ self.components) * self.scale
        return output(q, not isinstance(s, torch.Tensor))

    @property
    def decode_matrix(self) -> torch.Tensor:
        """D ``[d, k]`` with q = mean + D s: joint j of a decode is the linear observation D[j] of the scores."""
        return self.components.T * self.scale[:, None]
