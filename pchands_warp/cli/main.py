"""The `pchands` command: subcommands from the cli modules, process-wide configuration, exit codes.

Exit codes: 0 success; 1 problems found (``scene show``) or a bug (with its traceback); 2 a user error, one line
naming the file or option and what was expected (``--verbose`` adds the traceback); 3 a simulation diverged.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import traceback
import zipfile

from pchands_warp.cli import (
    capture,
    demo,
    grasp,
    kinematics,
    primitives,
    profile,
    registration,
    retarget,
    scenes,
    synergy,
    warmup,
)

USER_ERRORS = (ValueError, OSError, zipfile.BadZipFile, EOFError)  # bad input, and files the OS will not write


@contextlib.contextmanager
def _native_stderr_silenced(silence: bool):
    """Drop what native code writes to stderr (Warp's initialisation reports a missing CUDA driver from C)."""
    if not silence:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def configure(verbose: bool) -> None:
    """Process-wide settings, made here and nowhere in the library: Warp's kernel cache and log level (a
    GPU-optional tool is quiet about a GPU it does not need; ``--verbose`` shows Warp's messages), each CUDA
    memory pool's release threshold (``keep_device_memory``), a non-interactive plotting backend, CoACD's and
    trimesh's log levels (trimesh warns whenever even surface sampling returns fewer points than asked, which
    the samplers here expect)."""
    import logging

    import warp as wp

    from pchands_warp.core.device import init_warp, keep_device_memory, kernel_cache_dir

    wp.config.kernel_cache_dir = str(kernel_cache_dir())
    wp.config.quiet = not verbose
    wp.config.log_level = wp.LOG_INFO if verbose else wp.LOG_ERROR
    with _native_stderr_silenced(not verbose):
        init_warp()
    keep_device_memory()
    os.environ.setdefault("MPLBACKEND", "Agg")
    logging.getLogger("trimesh").setLevel(logging.INFO if verbose else logging.ERROR)
    try:
        import coacd

        coacd.set_log_level("info" if verbose else "error")
    except ImportError:
        pass


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pchands", description="Batched kinematics, rendering, physics and "
                                     "simulation for hands and manipulators.")
    parser.add_argument("--verbose", action="store_true", help="Warp's messages, and tracebacks with errors")
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (kinematics, warmup, profile, scenes, grasp, registration, synergy, primitives, retarget, capture,
                   demo):
        module.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    configure(args.verbose)
    try:
        return args.run(args)
    except USER_ERRORS as err:
        if args.verbose:
            traceback.print_exc()
        message = str(err) if not isinstance(err, OSError) or not err.filename else \
            f"{err.filename}: {err.strerror or err}"
        print(f"pchands {args.command}: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
