"""The conditional VAE of PCHands (Puang et al. 2025): anchors and a manipulator one-hot in, a 10-d latent, anchors out.

Trained with the weighted L1 reconstruction and KL of Puang et al. 2025, plus our transfer-coherence term
(``Coherence``): one latent decoded on every manipulator should give the same standardised grip aperture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from pchands_warp.model.anchors import aperture

LATENT = 10
HIDDEN = 256
COHERENCE_LATENTS = 128  # latents of each batch decoded on every manipulator for the coherence term


def _mlp(n_in: int, n_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(n_in, HIDDEN), nn.SiLU(), nn.Linear(HIDDEN, HIDDEN), nn.SiLU(), nn.Linear(HIDDEN,
                                                                                                             n_out))


class CVAE(nn.Module):
    """q(z | x, c) = N(μ, σ²) and p(x | z, c); x = 66 normalised anchor coordinates, c = manipulator one-hot."""

    def __init__(self, n_manipulators: int, latent: int = LATENT):
        super().__init__()
        self.n_manipulators, self.latent = n_manipulators, latent
        self.encoder = _mlp(66 + n_manipulators, 2 * latent)
        self.decoder = _mlp(latent + n_manipulators, 66)

    def encode(self, x: torch.Tensor, c: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, log_var = self.encoder(torch.cat([x, c], dim=1)).chunk(2, dim=1)
        return mu, log_var.clamp(-12.0, 8.0)

    def decode(self, z: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        return self.decoder(torch.cat([z, c], dim=1))


@dataclass
class Coherence:
    """Transfer coherence: one latent decoded on every manipulator gives the same standardised grip aperture.

    ``norm_mean``/``norm_std`` [3] undo the anchor normalisation; ``aperture_mean``/``aperture_std`` [M] are each
    manipulator's aperture statistics over the data set; ``weight`` scales the term against the reconstruction.
    """

    norm_mean: np.ndarray
    norm_std: np.ndarray
    aperture_mean: np.ndarray
    aperture_std: np.ndarray
    weight: float

    def loss(self, model: CVAE, z: torch.Tensor) -> torch.Tensor:
        """Mean over ``z`` of the variance across manipulators of the standardised aperture of decode(z, c)."""
        n, m = len(z), model.n_manipulators
        c = torch.eye(m).repeat_interleave(n, dim=0)
        x = model.decode(z.repeat(m, 1), c).view(m * n, 22, 3)
        anchors = x * torch.as_tensor(self.norm_std, dtype=x.dtype) + torch.as_tensor(self.norm_mean, dtype=x.dtype)
        opening = aperture(anchors)
        mean = torch.as_tensor(self.aperture_mean, dtype=x.dtype)[:, None]
        std = torch.as_tensor(self.aperture_std, dtype=x.dtype)[:, None]
        return ((opening.view(m, n) - mean) / std).var(dim=0).mean()


def loss_terms(model: CVAE, x, c, weights, generator) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Weighted L1 reconstruction (Puang et al. 2025), KL(q(z|x,c) ‖ N(0, I)) (batch means) and the sampled latents."""
    mu, log_var = model.encode(x, c)
    z = mu + torch.randn(mu.shape, generator=generator) * torch.exp(0.5 * log_var)
    recon = ((model.decode(z, c) - x).abs().view(len(x), 22, 3) * weights[None, :, None]).mean(dim=(1, 2)).mean()
    kl = (-0.5 * (1 + log_var - mu ** 2 - log_var.exp()).sum(dim=1)).mean()
    return recon, kl, z


def train(model: CVAE, x: np.ndarray, labels: np.ndarray, weights: np.ndarray, epochs: int, seed: int,
          beta: float = 1e-3, batch: int = 512, lr: float = 1e-3, coherence: Coherence | None = None,
          progress: bool = False) -> list[float]:
    """Adam on the CVAE; deterministic for a seed (CPU). Returns the mean loss per epoch."""
    from tqdm import tqdm

    generator = torch.Generator().manual_seed(seed)
    xt = torch.as_tensor(x, dtype=torch.float32)
    ct = nn.functional.one_hot(torch.as_tensor(labels, dtype=torch.int64), model.n_manipulators).float()
    wt = torch.tensor(np.asarray(weights), dtype=torch.float32)  # a copy: ANCHOR_WEIGHTS is read-only
    optimiser = torch.optim.Adam(model.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=max(epochs, 1))
    history = []
    for _ in tqdm(range(epochs), desc="cvae", unit="epoch", disable=None if progress else True):
        order = torch.randperm(len(xt), generator=generator)
        total = 0.0
        for start in range(0, len(xt), batch):
            idx = order[start:start + batch]
            recon, kl, z = loss_terms(model, xt[idx], ct[idx], wt, generator)
            loss = recon + beta * kl
            if coherence is not None:
                loss = loss + coherence.weight * coherence.loss(model, z.detach()[:COHERENCE_LATENTS])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += loss.item() * len(idx)
        schedule.step()
        history.append(total / len(xt))
    return history
