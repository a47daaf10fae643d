"""Argument helpers shared by the commands: one spelling per option, one parser per value kind."""

from __future__ import annotations

import argparse
import math

DEVICE_HELP = "cpu, cuda or cuda:N (default: $PCHANDS_DEVICE, else CUDA when present)"


def add_device(p: argparse.ArgumentParser, repeat: bool = False) -> None:
    if repeat:
        p.add_argument("--device", action="append", help=DEVICE_HELP + "; repeatable")
    else:
        p.add_argument("--device", help=DEVICE_HELP)


def add_overwrite(p: argparse.ArgumentParser) -> None:
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs (never an input of the run)")


def floats(text: str, n: int, what: str) -> tuple[float, ...]:
    """``n`` comma-separated finite numbers."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"{what}: expected {n} comma-separated numbers, got '{text}'") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{what}: expected {n} comma-separated finite numbers, got '{text}'")
    return values


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got '{text}'") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


def shape(text: str) -> tuple[int, int]:
    """RAYSxSAMPLES, e.g. 4096x128."""
    try:
        rays, samples = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected RAYSxSAMPLES such as 4096x128, got '{text}'") from None
    if rays < 1 or samples < 1:
        raise argparse.ArgumentTypeError(f"expected positive RAYSxSAMPLES, got '{text}'")
    return rays, samples
