"""Merge success matrices run in parts (e.g. one process per group of manipulators) into one matrix.json + png.

    python tools/merge_matrices.py OUT_DIR part1/matrix.json part2/matrix.json ...

The parts must share the task, worlds, seed, solver and grasp method; rows follow the parts' order, columns the
union of their objects in first-seen order. OUT_DIR must not hold a matrix already (no output replaces another).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pchands_warp.io.files import save_png_atomically, save_text_atomically
from pchands_warp.tasks.matrix import FORMAT, matrix_figure

SHARED = ("task", "worlds", "seed", "solver", "grasp")


def merge(parts: list[dict]) -> dict:
    for part, path in parts:
        if part.get("format") != FORMAT or not part.get("complete"):
            raise ValueError(f"{path}: expected a complete {FORMAT} matrix")
    first = parts[0][0]
    for part, path in parts[1:]:
        differ = [k for k in SHARED if part[k] != first[k]]
        if differ:
            raise ValueError(f"{path}: differs from {parts[0][1]} in {', '.join(differ)}")
    merged = {**{k: first[k] for k in ("format", *SHARED)}, "manipulators": [], "objects": [], "cells": [],
              "complete": True}
    for part, _ in parts:
        merged["manipulators"] += [m for m in part["manipulators"] if m not in merged["manipulators"]]
        merged["objects"] += [o for o in part["objects"] if o not in merged["objects"]]
        merged["cells"] += part["cells"]
    return merged


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    out, paths = Path(argv[0]), [Path(p) for p in argv[1:]]
    if (out / "matrix.json").exists() or (out / "matrix.png").exists():
        print(f"{out}: already holds matrix.json or matrix.png", file=sys.stderr)
        return 2
    merged = merge([(json.loads(p.read_text()), p) for p in paths])
    save_text_atomically(out / "matrix.json", json.dumps(merged, indent=1) + "\n")
    save_png_atomically(matrix_figure(merged), out / "matrix.png")
    print(f"{out / 'matrix.json'}: {len(merged['cells'])} pairs")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
