"""The memory bandwidth a kernel row is measured against: a device-to-device copy timed in the same run, so
every row that moves arrays prints the bytes one call must move and which fraction of the card's reachable
bandwidth that is."""

from __future__ import annotations

import warp as wp

from pchands_warp.core.timing import best_of

COPY_BYTES = 1 << 28  # 256 MiB: far beyond any cache


def copy_bandwidth(device: str, repeats: int = 5) -> float:
    """Bytes per second (read + write) of a plain ``wp.copy`` of ``COPY_BYTES`` on ``device``."""
    source = wp.zeros(COPY_BYTES // 4, dtype=wp.float32, device=device)
    target = wp.empty_like(source)

    def run():
        wp.copy(target, source)
        wp.synchronize_device(device)

    return 2 * COPY_BYTES / best_of(run, repeats)


def bandwidth(moved: float, seconds: float, peak: float) -> dict:
    """The row fields of a call that moved ``moved`` bytes in ``seconds``, against ``peak`` bytes/s."""
    return {"bytes": moved, "gb_per_s": moved / seconds / 1e9, "of_peak": moved / seconds / peak}


PEAK_NOTE = "% peak = of the bandwidth a device-to-device copy reaches, timed first in the same run"
