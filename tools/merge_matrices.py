"""Merge success matrices run in parts (e.g. one process per group of manipulators) into one matrix.json + png.

    python tools/merge_matrices.py OUT_DIR part1/matrix.json part2/matrix.json ... [--overwrite]

The parts must share the task, worlds, seed, solver, grasp method and screening, and no pair may be in two of
them; rows follow the parts' order, columns the union of their objects in first-seen order. OUT_DIR must be new
or empty (``--overwrite`` replaces its matrix); both files are written together or not at all.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pchands_warp.io.files import check_output_dir
from pchands_warp.tasks.matrix import FORMAT, save_matrix

SHARED = ("task", "worlds", "seed", "solver", "grasp", "screen")


def read_part(path: Path) -> dict:
    try:
        part = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ValueError(f"{path}: not a readable matrix.json ({err})") from None
    if not isinstance(part, dict) or part.get("format") != FORMAT or not part.get("complete"):
        raise ValueError(f"{path}: expected a complete {FORMAT} matrix")
    missing = [k for k in SHARED if k not in part]
    if missing:
        raise ValueError(f"{path}: matrix.json lacks {', '.join(missing)}")
    return part


def merge(parts: list[tuple[dict, Path]]) -> dict:
    first, first_path = parts[0]
    merged = {**{k: first[k] for k in ("format", *SHARED)}, "manipulators": [], "objects": [], "cells": [],
              "complete": True}
    seen = {}
    for part, path in parts:
        differ = [k for k in SHARED if part[k] != first[k]]
        if differ:
            raise ValueError(f"{path}: differs from {first_path} in {', '.join(differ)}")
        for cell in part["cells"]:
            pair = (cell["manipulator"], cell["object"])
            if pair in seen:
                raise ValueError(f"{path}: {pair[0]} x {pair[1]} is also in {seen[pair]}")
            seen[pair] = path
        merged["manipulators"] += [m for m in part["manipulators"] if m not in merged["manipulators"]]
        merged["objects"] += [o for o in part["objects"] if o not in merged["objects"]]
        merged["cells"] += part["cells"]
    return merged


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("parts", type=Path, nargs="+")
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args(argv)
    try:
        out = check_output_dir(args.out, inputs=args.parts, overwrite=args.overwrite)
        merged = merge([(read_part(p), p) for p in args.parts])
    except (ValueError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    save_matrix(merged, out)
    print(f"{out / 'matrix.json'}: {len(merged['cells'])} pairs")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
