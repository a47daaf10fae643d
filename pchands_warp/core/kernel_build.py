"""Building the kernel modules before their first launch: ``pchands warmup`` fills Warp's kernel cache, and
``pchands profile compile`` times each module's build from source (for a device, or for a CUDA architecture on a
machine without a GPU, through Warp's ahead-of-time compiler).

Each family is one module; the Hessian kernels have their own, so energy + gradient users never build them.
Independent modules build in parallel threads (Warp's builder runs concurrently, as ``wp.force_load`` does).
"""

from __future__ import annotations

import importlib
import os
import tempfile
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass

import warp as wp

from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.core.errors import InputError

KERNEL_MODULES = ("fk", "collision", "transmittance", "elasticity", "elasticity_hessian")


@dataclass(frozen=True)
class ModuleBuild:
    """One module built for one target (a device such as ``cuda:0``, or an architecture such as ``sm_90``)."""

    module: str
    target: str
    seconds: float
    kernels: int

    def to_json(self) -> dict:
        return asdict(self)


def kernel_module(name: str):
    """The Python module ``pchands_warp.kernels.<name>``; an unknown name is an error listing the known ones."""
    if name not in KERNEL_MODULES:
        raise InputError(f"modules: unknown kernel module '{name}'; expected one of {', '.join(KERNEL_MODULES)}")
    return importlib.import_module(f"pchands_warp.kernels.{name}")


def _default_workers() -> int:
    return min(4, os.cpu_count() or 1)


def _timed(name: str, target: str, build) -> ModuleBuild:
    module = kernel_module(name)
    start = time.perf_counter()
    build(module)
    return ModuleBuild(name, target, time.perf_counter() - start, len(wp.get_module(module.__name__).kernels))


def _in_parallel(names: Iterable[str], target: str, build, workers: int | None) -> Iterator[ModuleBuild]:
    """The builds as they finish; the names are checked now, before any build starts (not at the first row)."""
    names = list(names)
    for name in names:
        kernel_module(name)
    return _builds(names, target, build, workers)


def _builds(names: list[str], target: str, build, workers: int | None) -> Iterator[ModuleBuild]:
    with ThreadPoolExecutor(max_workers=max(1, workers or _default_workers())) as pool:
        futures = [pool.submit(_timed, name, target, build) for name in names]
        for future in as_completed(futures):
            yield future.result()


def warm_modules(device: str | None = None, modules: Iterable[str] = KERNEL_MODULES,
                 workers: int | None = None) -> Iterator[ModuleBuild]:
    """Compile (or find in Warp's kernel cache) and load each kernel module on ``device``; one ``ModuleBuild`` per
    module, as each finishes. A module already in the cache loads in milliseconds."""
    init_warp()
    device = resolve_device(device)
    return _in_parallel(modules, device, lambda module: wp.load_module(module, device=device, max_workers=0),
                        workers)


def cold_builds(device: str | None = None, arch: int | None = None, modules: Iterable[str] = KERNEL_MODULES,
                workers: int | None = None) -> Iterator[ModuleBuild]:
    """Build each module from source into a temporary folder (the kernel cache is neither read nor written): what a
    fresh machine pays. ``arch`` (e.g. 90) builds CUDA code for that architecture, no GPU needed; else for
    ``device``."""
    init_warp()
    if arch is not None:
        supported = cuda_architectures()
        if arch not in supported:
            raise InputError(f"expected a CUDA compute capability Warp's compiler builds for "
                             f"({', '.join(map(str, supported))}), got {arch}", parameter="arch")
        target, options = f"sm_{arch}", {"arch": [arch]}
    else:
        target = resolve_device(device)
        options = {"device": target}

    def build(module):
        with tempfile.TemporaryDirectory(prefix="pchands-build-") as folder:
            wp.compile_aot_module(module, module_dir=folder, **options)

    return _in_parallel(modules, target, build, workers)


def cuda_architectures() -> list[int]:
    """The compute capabilities Warp's bundled CUDA compiler (NVRTC) builds for."""
    from warp._src.context import runtime  # Warp lists them nowhere public

    return sorted(runtime.nvrtc_supported_archs)
