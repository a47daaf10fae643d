"""Composing a library of expert ProMPs to approximate unseen trajectories (Pham et al. (cleaning tasks) §3.6).

- ``best_single``: the expert whose mean trajectory is closest to the target in the least-squares sense.
- ``blend``: the convex combination of expert means (weights ≥ 0, summing to 1) closest to the target, with a
  ridge on the weights; solved exactly by enumerating the supports of the simplex (every face's equality-
  constrained minimiser, the best feasible one wins), batched over targets.
- ``product_of_experts``: the product of the experts' weight-space Gaussians with activations α (Paraschos et al.
  2013 co-activation), a new ProMP; uniform activations by default.
"""

from __future__ import annotations

from dataclasses import replace
from itertools import product

import torch

from pchands_warp.core.errors import InputError
from pchands_warp.primitives.promp import ProMP
from pchands_warp.primitives.tensors import as_tensor, output

MAX_BLEND_EXPERTS = 12  # 2^E − 1 supports are enumerated


def best_single(experts, targets):
    """Expert means ``[E, T, k]``, targets ``[..., T, k]`` -> (index ``[...]``, composed ``[..., T, k]``)."""
    numpy = not isinstance(targets, torch.Tensor)
    y = as_tensor("targets", targets)
    m = as_tensor("experts", experts, y)
    error = ((y[..., None, :, :] - m) ** 2).sum((-1, -2))  # [..., E]
    index = error.argmin(-1)
    return output(index, numpy), output(m[index], numpy)


def _supports(e: int, like: torch.Tensor) -> torch.Tensor:
    """Every non-empty subset of ``e`` experts as a mask ``[2^e − 1, e]``."""
    return torch.tensor(list(product((0.0, 1.0), repeat=e))[1:], dtype=like.dtype, device=like.device)


def blend(experts, targets, ridge: float = 1e-3):
    """Convex blend of expert means ``[E, T, k]`` closest to targets ``[..., T, k]``.

    Minimises (1/n)‖Σₑ wₑ mₑ − y‖² + λ‖w‖² over w ≥ 0, Σ w = 1 (n = T·k; λ = ``ridge`` times the mean of
    (1/n)‖mₑ‖², so it does not depend on the units). Returns (weights ``[..., E]``, composed ``[..., T, k]``).
    """
    numpy = not isinstance(targets, torch.Tensor)
    y = as_tensor("targets", targets)
    m = as_tensor("experts", experts, y)
    e = m.shape[0]
    if not 1 <= e <= MAX_BLEND_EXPERTS:
        raise InputError(f"blend takes 1 to {MAX_BLEND_EXPERTS} experts, got {e}")
    flat_m = m.reshape(e, -1)
    n = flat_m.shape[1]
    gram = flat_m @ flat_m.T / n
    gram = gram + ridge * torch.diagonal(gram).mean() * torch.eye(e, dtype=y.dtype, device=y.device)
    rhs_b = y.reshape(*y.shape[:-2], n) @ flat_m.T / n  # [..., E]
    masks = _supports(e, y)  # [S, E]
    # KKT of each face: [G 1; 1ᵀ 0] restricted to the support, identity rows pin the other weights at 0
    kkt = torch.zeros(len(masks), e + 1, e + 1, dtype=y.dtype, device=y.device)
    outer = masks[:, :, None] * masks[:, None, :]
    kkt[:, :e, :e] = gram * outer + torch.diag_embed(1.0 - masks)
    kkt[:, :e, e] = masks
    kkt[:, e, :e] = masks
    rhs = torch.zeros(*rhs_b.shape[:-1], len(masks), e + 1, dtype=y.dtype, device=y.device)
    rhs[..., :e] = rhs_b[..., None, :] * masks
    rhs[..., e] = 1.0
    w = torch.einsum("sij,...sj->...si", torch.linalg.inv(kkt), rhs)[..., :e]  # [..., S, E]
    objective = torch.einsum("...si,ij,...sj->...s", w, gram, w) - 2.0 * (w * rhs_b[..., None, :]).sum(-1)
    objective = torch.where((w >= -1e-12).all(-1), objective, torch.full_like(objective, float("inf")))
    best = objective.argmin(-1)
    weights = torch.gather(w, -2, best[..., None, None].expand(*best.shape, 1, e))[..., 0, :].clamp_min(0.0)
    composed = torch.einsum("...e,etk->...tk", weights, m)
    return output(weights, numpy), output(composed, numpy)


def product_of_experts(experts: ProMP, activations=None, jitter: float = 1e-6) -> ProMP:
    """The product of the experts along the last batch dimension of ``experts`` (``[..., E]``), a ProMP.

    Precision Λ = Σₑ αₑ Σₑ⁻¹ and mean μ = Λ⁻¹ Σₑ αₑ Σₑ⁻¹ μₑ; αₑ = 1/E unless ``activations [E]`` are given.
    Each Σₑ gets ``jitter`` times its mean diagonal added first, since demonstration covariances are singular.
    """
    cov, mean = experts.weight_cov, experts.weight_mean
    e, size = mean.shape[-2], mean.shape[-1]
    eye = torch.eye(size, dtype=mean.dtype, device=mean.device)
    alpha = torch.full((e,), 1.0 / e, dtype=mean.dtype, device=mean.device) if activations is None else \
        as_tensor("activations", activations, mean).reshape(e)
    regular = cov + jitter * torch.diagonal(cov, dim1=-2, dim2=-1).mean(-1)[..., None, None] * eye
    precision = torch.linalg.inv(regular) * alpha[:, None, None]
    total = precision.sum(-3)
    combined = torch.linalg.solve(total, torch.einsum("...eij,...ej->...i", precision, mean))
    return replace(experts, weight_mean=combined, weight_cov=torch.linalg.inv(total))
