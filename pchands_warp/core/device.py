"""The one place that picks a Warp device; CPU launches split over the cores.

Library code changes no process-wide Warp setting: the ``pchands`` command sets Warp's kernel cache
(``configure_warp``) and log level before anything runs; a Python user keeps Warp's own defaults.
"""

from __future__ import annotations

import functools
import os
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import warp as wp

from pchands_warp.core.errors import DeviceError

ENV_DEVICE = "PCHANDS_DEVICE"
POOL_KEEP = 0.25  # of each CUDA device's memory, kept by its pool between calls (``keep_device_memory``)
ENV_KERNEL_CACHE = "PCHANDS_KERNEL_CACHE"

_initialised = False


def kernel_cache_dir() -> Path:
    """Where Warp caches compiled kernels: ``$PCHANDS_KERNEL_CACHE``, else ``~/.cache/pchands_warp``.

    Warp keeps one subdirectory per Warp version below it.
    """
    configured = os.environ.get(ENV_KERNEL_CACHE)
    return Path(configured).expanduser() if configured else Path.home() / ".cache" / "pchands_warp"


def init_warp() -> None:
    """Initialise Warp once (with whatever configuration the caller set)."""
    global _initialised
    if not _initialised:
        wp.init()
        _initialised = True


def keep_device_memory(fraction: float = POOL_KEEP) -> None:
    """Let each CUDA device's memory pool keep up to ``fraction`` of the device's memory when arrays are freed.
    Warp's pools otherwise hand freed memory back at every synchronisation, so each call that allocates its
    outputs maps them afresh (for 1.8 GB of FK outputs that cost more than the kernels on an H200), where torch's
    caching allocator keeps it. Process-wide: the ``pchands`` command calls it; a Python user may."""
    init_warp()
    for device in wp.get_cuda_devices():
        if wp.is_mempool_enabled(device):
            wp.set_mempool_release_threshold(device, fraction)


def available_devices() -> list[str]:
    init_warp()
    return [str(d) for d in wp.get_devices()]


def resolve_device(device: str | None = None) -> str:
    """Device to run on: ``device`` if given, else ``$PCHANDS_DEVICE``, else ``cuda:0`` when present, else ``cpu``.

    Raises DeviceError naming the requested device and the ones that exist.
    """
    init_warp()
    requested = device or os.environ.get(ENV_DEVICE) or None
    if requested is None:
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    name = "cuda:0" if requested == "cuda" else str(requested)
    if name not in available_devices():
        available = f"available: {', '.join(available_devices())}"
        if device:
            raise DeviceError(f"device '{requested}' does not exist here; {available}", parameter="device")
        raise DeviceError(f"${ENV_DEVICE}: device '{requested}' does not exist here; {available}")
    return name


def device_of(x, device: str | None = None) -> str:
    """The device for a call on array ``x``: torch and Warp arrays keep theirs unless ``device`` says otherwise."""
    if device is None:
        if isinstance(x, wp.array):
            return str(x.device)
        if type(x).__module__.startswith("torch"):
            return "cpu" if x.device.type == "cpu" else f"cuda:{x.device.index or 0}"
    return resolve_device(device)


CPU_CHUNK_MIN = 2048  # below this many threads a CPU launch stays on one core


def cpu_cores() -> int:
    return len(os.sched_getaffinity(0))


def launch_ranges(device: str, n: int, split: bool = True) -> list[tuple[int, int]]:
    """Ranges of a launch of ``n`` threads: one per core on the CPU (Warp runs one CPU launch on one thread and
    releases the GIL, so ranges launched from a thread pool run in parallel), one range on CUDA."""
    parts = max(1, min(cpu_cores(), n // CPU_CHUNK_MIN)) if device == "cpu" and split else 1
    edges = np.linspace(0, n, parts + 1).astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


@functools.lru_cache(maxsize=1)
def _pool() -> ThreadPoolExecutor:
    return ThreadPoolExecutor(max_workers=cpu_cores(), thread_name_prefix="pchands-cpu")


def run_ranges(ranges: list[tuple[int, int]], launch) -> None:
    """``launch(lo, hi)`` for every range, in parallel when there are several."""
    if len(ranges) > 1:
        list(_pool().map(lambda r: launch(*r), ranges))
    elif ranges:
        launch(*ranges[0])
