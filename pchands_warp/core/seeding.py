"""Seeded torch work without touching the process's random state."""

from __future__ import annotations

import contextlib


@contextlib.contextmanager
def torch_seeded(seed: int):
    """Run the block with torch's global generators seeded by ``seed`` and restore them after, for what takes no
    generator argument (``nn.Module`` initialisation); the caller's random state is left as it was."""
    import torch

    with torch.random.fork_rng(devices=range(torch.cuda.device_count()) if torch.cuda.is_initialized() else []):
        torch.manual_seed(seed)
        yield
