"""The `pchands` command: subcommands from the cli modules, process-wide configuration, exit codes.

Exit codes: 0 success; 1 problems found (``scene show``), or a bug: any exception that is not a user error,
printed with its traceback and a last line ``pchands <command>: internal error (a bug): <type>: <message>``;
2 a user error, one line ``pchands <command>: <message>`` naming the file or option and what was expected
(``--verbose`` adds the traceback); 3 a simulation diverged.

A user error is an ``InputError`` (``pchands_warp.core.errors``: what the user gave is wrong; a message naming a
function parameter is worded with the command's flag for it, ``--screen-worlds`` for ``screen_worlds``) or what
the operating system refuses about a file (``OSError``), a damaged archive (``zipfile.BadZipFile``, ``EOFError``).
A plain ``ValueError`` is a bug like any other exception.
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
from pchands_warp.core.errors import InputError

USER_ERRORS = (InputError, OSError, zipfile.BadZipFile, EOFError)  # bad input, and files the OS will not use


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
    memory pool's release threshold (``keep_device_memory``), the resource limits (``$PCHANDS_MEMORY_LIMIT_GB``,
    ``$PCHANDS_MAX_SIM_SECONDS``: ``core.limits.Limits.from_environment``), a non-interactive plotting backend,
    CoACD's and trimesh's log levels (trimesh warns whenever even surface sampling returns fewer points than
    asked, which the samplers here expect)."""
    import logging

    import warp as wp

    from pchands_warp.core.device import init_warp, keep_device_memory, kernel_cache_dir
    from pchands_warp.core.limits import Limits, set_limits

    set_limits(Limits.from_environment())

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


def command_flags(parser: argparse.ArgumentParser, args: argparse.Namespace) -> dict[str, str]:
    """Each ``dest`` of the (sub)command ``args`` ran, and of the options above it, mapped to its first long option
    (``screen_worlds`` -> ``--screen-worlds``; the innermost command's where two share a dest): how an
    ``InputError``'s parameter is worded."""
    flags: dict[str, str] = {}
    while parser is not None:
        level: dict[str, str] = {}
        chosen = None
        for action in parser._actions:
            long = [o for o in action.option_strings if o.startswith("--")]
            if long:
                level.setdefault(action.dest, long[0])
            if isinstance(action, argparse._SubParsersAction):
                chosen = action.choices.get(getattr(args, action.dest, None) or "")
        flags.update(level)
        parser = chosen
    return flags


def user_message(err: BaseException, flags: dict[str, str]) -> str:
    """One line for a user error: an ``InputError`` worded with the command's flags, an OS error's file."""
    if isinstance(err, InputError):
        return err.worded(flags)
    if isinstance(err, OSError) and err.filename:
        return f"{err.filename}: {err.strerror or err}"
    return str(err) or type(err).__name__


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        configure(args.verbose)
        return args.run(args)
    except USER_ERRORS as err:
        if args.verbose:
            traceback.print_exc()
        print(f"pchands {args.command}: {user_message(err, command_flags(parser, args))}", file=sys.stderr)
        return 2
    except Exception as err:  # a bug: its traceback, then one line saying so
        traceback.print_exc()
        print(f"pchands {args.command}: internal error (a bug): {type(err).__name__}: {err}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
