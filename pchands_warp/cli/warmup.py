"""`pchands warmup`: compile every kernel module on a device before its first use, one line per module."""

from __future__ import annotations

import time

from pchands_warp.cli.common import add_device, positive_int


def format_build_header() -> str:
    return f"{'module':<20} {'target':>8} {'kernels':>7} {'seconds':>8}"


def format_build(build) -> str:
    return f"{build.module:<20} {build.target:>8} {build.kernels:>7} {build.seconds:>8.2f}"


def print_builds(builds) -> None:
    """The header, each module's line as soon as it is built, then the wall time of them all."""
    start = time.perf_counter()
    print(format_build_header(), flush=True)
    for build in builds:
        print(format_build(build), flush=True)
    print(f"{'all (wall)':<20} {'':>8} {'':>7} {time.perf_counter() - start:>8.2f}", flush=True)


def cmd_warmup(args) -> int:
    from pchands_warp.core.kernel_build import warm_modules

    print_builds(warm_modules(args.device, args.modules, args.workers))
    return 0


def add_module_options(p) -> None:
    from pchands_warp.core.kernel_build import KERNEL_MODULES  # imports Warp: not at the parser's import

    p.add_argument("--modules", nargs="+", choices=KERNEL_MODULES, default=list(KERNEL_MODULES),
                   help="kernel modules (default: all)")
    p.add_argument("--workers", type=positive_int, help="modules built at once (default: min(4, cores))")


def add_commands(sub) -> None:
    p = sub.add_parser("warmup", help="compile every kernel module on a device into the kernel cache, seconds per "
                       "module (a cached module loads in milliseconds)")
    add_device(p)
    add_module_options(p)
    p.set_defaults(run=cmd_warmup)
