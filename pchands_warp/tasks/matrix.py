"""The success matrix: the lift task on every manipulator x object pair, as ``matrix.json`` and a heat map.

Pairs whose object is wider than the manipulator can open (``grasp.reach.fit``) are not run and carry the
reason; a pair whose run fails (a diverged simulation, an impossible grasp) carries the error.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from pchands_warp.grasp.options import GraspChoice
from pchands_warp.grasp.reach import FIT_MARGIN, fit
from pchands_warp.grasp.target import GraspObject
from pchands_warp.io.files import save_all, save_text_atomically, write_png
from pchands_warp.io.library import as_manipulator
from pchands_warp.sim.options import TaskOptions
from pchands_warp.sim.runner import SimulationDiverged
from pchands_warp.tasks.carry import lift

FORMAT = "pchands_warp.success_matrix/1"


def run_pair(manipulator, obj, worlds: int, seed: int, solver: str, device, grasp: GraspChoice) -> dict:
    """One cell: fit check, then the lift task (its result's JSON less the manipulator and object, which the cell
    starts with; the wall time), or the reason it was not run, or the error of a run that failed (README, Scenes
    and simulation, "Task results, key by key")."""
    m = as_manipulator(manipulator)
    check = fit(m, GraspObject(obj))
    cell = {"manipulator": m.name, "object": str(obj), "fits": check.fits, "opening_m": check.opening,
            "narrowest_width_m": check.width}
    if not check.fits:
        return {**cell, "reason": check.reason}
    start = time.perf_counter()
    try:
        result = lift(m, obj, worlds=worlds, seed=seed, solver=solver, device=device, grasp=grasp)
    except (SimulationDiverged, ValueError) as err:
        return {**cell, "error": f"{type(err).__name__}: {err}", "seconds": time.perf_counter() - start}
    return {**cell, **{k: v for k, v in result.to_json().items() if k not in ("manipulator", "object")},
            "seconds": time.perf_counter() - start}


def success_matrix(manipulators, objects, worlds: int = TaskOptions.worlds, seed: int = TaskOptions.seed,
                   solver: str = TaskOptions.solver, device=None,
                   grasp: GraspChoice | None = None, out=None, progress: bool = False) -> dict:
    """Run every pair (rows ``manipulators``, columns ``objects``); with ``out`` (a folder) ``matrix.json`` is
    rewritten (whole) after every pair, so a long run shows how far it got, and ``matrix.png`` at the end."""
    from tqdm import tqdm

    names = [as_manipulator(m).name for m in manipulators]
    objects = [str(o) for o in objects]
    grasp = grasp or GraspChoice()
    matrix = {"format": FORMAT, "task": "lift", "worlds": worlds, "seed": seed, "solver": solver,
              "grasp": grasp.method, "screen": {"grasps": grasp.screen, "worlds": grasp.screen_worlds,
                                                   "rounds": grasp.screen_rounds, "confirm": grasp.confirm,
                                                   "batches": grasp.batches, "verify": grasp.verify},
              "manipulators": names, "objects": objects, "cells": [], "complete": False}
    pairs = [(m, o) for m in manipulators for o in objects]
    for manipulator, obj in tqdm(pairs, desc="success matrix", unit="pair", disable=None if progress else True):
        matrix["cells"].append(run_pair(manipulator, obj, worlds, seed, solver, device, grasp))
        if out is not None:
            save_text_atomically(Path(out) / "matrix.json", matrix_json(matrix))
    matrix["complete"] = True
    if out is not None:
        save_matrix(matrix, out)
    return matrix


def matrix_json(matrix: dict) -> str:
    return json.dumps(matrix, indent=1) + "\n"


def save_matrix(matrix: dict, out) -> list[Path]:
    """``matrix.json`` and ``matrix.png`` in the folder ``out``, written together or not at all."""
    out = Path(out)
    return save_all({out / "matrix.json": lambda tmp: Path(tmp).write_text(matrix_json(matrix)),
                     out / "matrix.png": lambda tmp: write_png(matrix_figure(matrix), tmp)})


def cell_label(cell: dict) -> str:
    if not cell["fits"]:
        return (f"no fit\n{1e3 * cell['narrowest_width_m']:.0f}>{1e3 * cell['opening_m']:.0f}"
                f"\u2212{1e3 * FIT_MARGIN:.0f} mm")  # the width against the opening less its clearance
    if "error" in cell:
        return "error"
    return f"{cell['success_rate']:.2f}"


def matrix_figure(matrix: dict):
    """Heat map: rows manipulators, columns objects, the success rate in each cell; pairs that cannot fit are
    grey with the width against the opening less its clearance, failed runs marked."""
    from matplotlib.figure import Figure

    rows, cols = matrix["manipulators"], matrix["objects"]
    rate = np.full((len(rows), len(cols)), np.nan)
    labels = [["" for _ in cols] for _ in rows]
    for cell in matrix["cells"]:
        i, j = rows.index(cell["manipulator"]), cols.index(cell["object"])
        labels[i][j] = cell_label(cell)
        if cell["fits"] and "success_rate" in cell:
            rate[i, j] = cell["success_rate"]
    fig = Figure(figsize=(1.6 * len(cols) + 3.5, 0.42 * len(rows) + 1.8))
    ax = fig.subplots()
    image = ax.imshow(np.ma.masked_invalid(rate), cmap="RdYlGn", vmin=0.0, vmax=1.0, aspect="auto")
    ax.set_facecolor("#d0d0d0")
    for i in range(len(rows)):
        for j in range(len(cols)):
            ax.text(j, i, labels[i][j], ha="center", va="center", fontsize=7)
    ax.set_xticks(range(len(cols)), cols, rotation=20, ha="right", fontsize=8)
    ax.set_yticks(range(len(rows)), rows, fontsize=8)
    ax.set_xlabel("object")
    ax.set_ylabel("manipulator")
    ax.set_title(f"lift success rate, {matrix['worlds']} jittered worlds per pair ({matrix['grasp']} grasps); "
                 "grey: object wider than the opening less its clearance", fontsize=9)
    fig.colorbar(image, ax=ax, label="success rate (fraction of worlds)")
    fig.tight_layout()
    return fig
