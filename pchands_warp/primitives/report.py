"""What a primitives model shows: the tables of Pham et al. (cleaning tasks) in form (components for 90 % variance,
reconstruction, error against the number of bases, composition of held-out tasks, fit times) and their figures, and the
figures of a wipe replay. Figures are drawn on ``matplotlib.figure.Figure`` (no pyplot, no backend change)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from pchands_warp.io.files import save_png_atomically, save_text_atomically
from pchands_warp.primitives import evaluate
from pchands_warp.primitives.data import FLEXION_JOINTS, CleaningData
from pchands_warp.primitives.model import PrimitiveModel

# Pham et al. (cleaning tasks) §4.1: components for 80 / 90 / 95 % of the variance
SEED_COMPONENTS = {"20 DOF": {80: 5, 90: 7, 95: 9}, "15 DOF": {80: 3, 90: 5, 95: 7}}
METHODS = {"pca_promp": "PCA + ProMP", "promp": "ProMP in joint space", "empirical": "empirical mean"}
COMPOSITIONS = {"best_single": "best single", "blend": "convex blend", "poe": "product of experts"}


def configurations(model: PrimitiveModel) -> dict[str, list[str]]:
    """The joint sets the tables compare: the model's own and, where it has more, the 15 flexion joints."""
    out = {f"{len(model.joint_names)} DOF": list(model.joint_names)}
    if set(FLEXION_JOINTS) < set(model.joint_names):
        out["15 DOF"] = list(FLEXION_JOINTS)
    return out


def evaluate_model(model: PrimitiveModel, data: CleaningData) -> dict:
    """Every table of the report, per joint configuration, with the model's library and settings."""
    settings = {"library": model.library, "variance": model.meta["variance"], "samples": model.meta["samples"]}
    n_basis = model.promps.basis.n_basis
    out = {"library": model.library, "n_basis": n_basis, "configurations": {}}
    for name, joints in configurations(model).items():
        row = {"variance": evaluate.variance_curve(data, model.library, joints, settings["samples"]),
               "reconstruction": evaluate.reconstruction(data, joints=joints, n_basis=n_basis, **settings),
               "error_vs_basis": evaluate.error_vs_basis(data, joints=joints, **settings),
               "fit_times": evaluate.fit_times(data, joints=joints, n_basis=n_basis, **settings)}
        if any(t not in model.library for t in data.tasks):
            row["composition"] = evaluate.composition(data, joints=joints, n_basis=n_basis, **settings)
        out["configurations"][name] = row
    return out


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + ["| " + " | ".join(r) + " |" for r in rows]


def format_tables(result: dict) -> str:
    """The report's tables in Markdown."""
    configs = result["configurations"]
    names = list(configs)
    lines = ["## Components for a share of the variance (PCA on the library's z-scored joints)", ""]
    seed = [n for n in names if n in SEED_COMPONENTS]
    lines += _table(["share", *names, *(f"Pham et al., {n}" for n in seed)],
                    [[f"{v} %", *(str(configs[n]["variance"][f"k{v}"]) for n in names),
                      *(str(SEED_COMPONENTS[n][v]) for n in seed)] for v in (80, 90, 95)])
    lines += ["", f"## Reconstruction of the library tasks (MSE, z-scored joints; M = {result['n_basis']})", ""]
    for n in names:
        rec = configs[n]["reconstruction"]
        lines += [f"{n}, {rec['n_components']} PCs:", ""]
        rows = [[t, *(f"{rec['mse'][m][t]:.4f}" for m in METHODS)] for t in rec["tasks"]]
        rows.append(["overall", *(f"{rec['overall'][m]:.4f}" for m in METHODS)])
        rows.append(["residual std", *(f"{rec['residual_std'][m]:.3f}" for m in METHODS)])
        lines += _table(["task", *METHODS.values()], rows) + [""]
    lines += ["## Reconstruction MSE against the number of bases M", ""]
    counts = configs[names[0]]["error_vs_basis"]["n_basis"]
    header = ["M"] + [f"{METHODS[m]}, {n}" for n in names for m in ("pca_promp", "promp")]
    rows = [[str(c)] + [f"{configs[n]['error_vs_basis'][m][i]:.4f}" for n in names for m in ("pca_promp", "promp")]
            for i, c in enumerate(counts)]
    rows.append(["plateau from"] + [str(configs[n]["error_vs_basis"][f"{m}_plateau"]) for n in names
                                    for m in ("pca_promp", "promp")])
    lines += _table(header, rows) + [""]
    for n in names:
        comp = configs[n].get("composition")
        if comp is None:
            continue
        lines += [f"## Held-out tasks from the library of {len(comp['library'])} experts ({n}; MSE / RMSE, z-scored)",
                  ""]
        rows = [[t, *(f"{r[m]['mse']:.3f} / {r[m]['rmse']:.3f}" for m in COMPOSITIONS), r["best_single_expert"],
                 ", ".join(f"{k} {v:.2f}" for k, v in r["blend_weights"].items() if v >= 0.05)]
                for t, r in comp["tasks"].items()]
        rows.append(["overall", *(f"{comp['overall'][m]['mse']:.3f} / {comp['overall'][m]['rmse']:.3f}"
                                  for m in COMPOSITIONS), "", ""])
        lines += _table(["task", *COMPOSITIONS.values(), "best single expert (most often)",
                         "mean blend weights ≥ 0.05"],
                        rows) + [""]
    lines += ["## Fitting every task's ProMP (best of 5, this machine)", ""]
    lines += _table(["configuration", "PCA + ProMP (s)", "ProMP in joint space (s)"],
                    [[n, *(f"{configs[n]['fit_times'][k]:.4f}" for k in ("pca_promp_s", "promp_joint_space_s"))]
                     for n in names])
    return "\n".join(lines) + "\n"


def variance_figure(result: dict, path) -> Path:
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for n, row in result["configurations"].items():
        c = np.array(row["variance"]["cumulative"])
        line, = ax.plot(np.arange(1, len(c) + 1), 100 * c, marker="o", ms=3,
                        label=f"{n} (90 % at k = {row['variance']['k90']})")
        ax.axvline(row["variance"]["k90"], color=line.get_color(), ls=":", lw=1)
    ax.axhline(90, color="red", ls="--", lw=1, label="90 %")
    ax.set(title="Cumulative explained variance (library tasks, z-scored joints)", xlabel="principal components k",
           ylabel="explained variance (%)", ylim=(0, 101))
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.legend()
    return save_png_atomically(fig, Path(path))


def basis_figure(result: dict, path) -> Path:
    fig = Figure(figsize=(6.4, 4.2), layout="constrained")
    ax = fig.add_subplot()
    for n, row in result["configurations"].items():
        e = row["error_vs_basis"]
        for m, style in (("pca_promp", "-"), ("promp", "--")):
            line, = ax.plot(e["n_basis"], e[m], style, marker="o", ms=3, label=f"{METHODS[m]}, {n}")
            ax.axvline(e[f"{m}_plateau"], color=line.get_color(), ls=":", lw=1)
    ax.set(title="Reconstruction error against the number of bases (dotted: plateau)", xlabel="Gaussian bases M",
           ylabel="MSE (z-scored joints, dimensionless)")
    ax.legend()
    return save_png_atomically(fig, Path(path))


def composition_figure(result: dict, path) -> Path | None:
    rows = [(n, row["composition"]) for n, row in result["configurations"].items() if "composition" in row]
    if not rows:
        return None
    fig = Figure(figsize=(9.0, 3.6 * len(rows)), layout="constrained")
    for i, (n, comp) in enumerate(rows):
        ax = fig.add_subplot(len(rows), 1, i + 1)
        tasks = list(comp["tasks"])
        x = np.arange(len(tasks))
        for j, (m, label) in enumerate(COMPOSITIONS.items()):
            ax.bar(x + (j - 1) * 0.27, [comp["tasks"][t][m]["mse"] for t in tasks], 0.27, label=label)
        ax.set_xticks(x, [t.replace("_", " ") for t in tasks], rotation=20, ha="right", fontsize=8)
        ax.set(title=f"Held-out tasks from {len(comp['library'])} library experts, {n}", ylabel="MSE (z-scored joints)")
        ax.legend(fontsize=8)
    return save_png_atomically(fig, Path(path))


def primitive_figure(model: PrimitiveModel, data: CleaningData, path, joints=("index_mcp", "index_pip",
                                                                              "thumb_ip")) -> Path:
    """Per library task and joint: the demonstrations (grey), the decoded ProMP mean (red) and ±2σ (blue)."""
    joints = [j for j in joints if j in model.joint_names] or model.joint_names[:3]
    T = model.meta["samples"]
    Y = data.select(model.joint_names).resampled(T)
    phase = np.linspace(0.0, 1.0, T)
    d = model.pca.decode_matrix.numpy()
    fig = Figure(figsize=(3.2 * len(joints), 2.2 * len(model.library)), layout="constrained")
    fig.suptitle("Decoded ProMP per library task: demonstrations (grey), mean (red), ±2σ (blue)")
    for r, task in enumerate(model.library):
        promp = model.promp(task)
        mean = model.joints(promp.mean(T))
        std = np.sqrt(np.einsum("jk,tkl,jl->tj", d, promp.cov(T), d))
        for c, joint in enumerate(joints):
            ax = fig.add_subplot(len(model.library), len(joints), r * len(joints) + c + 1)
            j = model.joint_names.index(joint)
            demos = ax.plot(phase, Y[data.indices(task), :, j].T, color="0.7", lw=0.6)
            band = ax.fill_between(phase, mean[:, j] - 2 * std[:, j], mean[:, j] + 2 * std[:, j], color="tab:blue",
                                   alpha=0.3)
            line, = ax.plot(phase, mean[:, j], color="red", lw=1.5)
            if r == c == 0:
                ax.legend([demos[0], line, band], ["demonstrations", "ProMP mean", "±2σ"], fontsize=6)
            ax.set_title(f"{task.replace('_', ' ')}: {joint}", fontsize=8)
            ax.set_xlabel("phase", fontsize=8)
            ax.set_ylabel("angle (rad)", fontsize=8)
            ax.tick_params(labelsize=7)
    return save_png_atomically(fig, Path(path))


def write_report(model: PrimitiveModel, data: CleaningData, out) -> dict[str, Path]:
    """``report.md`` (tables), ``report.json`` and the PNGs in ``out``; returns their paths."""
    out = Path(out)
    result = evaluate_model(model, data)
    paths = {"table": save_text_atomically(out / "report.md", format_tables(result)),
             "json": save_text_atomically(out / "report.json", json.dumps(result, indent=1) + "\n"),
             "variance": variance_figure(result, out / "variance.png"),
             "bases": basis_figure(result, out / "error_vs_bases.png"),
             "primitives": primitive_figure(model, data, out / "primitives.png")}
    composed = composition_figure(result, out / "composition.png")
    if composed is not None:
        paths["composition"] = composed
    return paths


def wipe_figure(runs: dict[str, dict], records: dict[str, Path], path, via=()) -> Path:
    """Normal force of each fingertip against time for each run (nominal, conditioned …), via phases marked."""
    from pchands_warp.tasks.wipe import WIPE_STROKES

    tips = next(iter(runs.values()))["fingertips"]
    cycle = next(iter(runs.values()))["cycle_s"]
    fig = Figure(figsize=(8.0, 1.9 * len(tips)), layout="constrained")
    fig.suptitle("Fingertip normal force while wiping (world 0)")
    axes = [fig.add_subplot(len(tips), 1, i + 1) for i in range(len(tips))]
    for name, record in records.items():
        with np.load(record) as r:
            labels = [str(x).rsplit("/", 1)[1] for x in r["link_labels"]]
            start = r["time"][-1] - WIPE_STROKES * cycle  # the strokes end the record
            for ax, tip in zip(axes, tips):
                ax.plot(r["time"], r["contact_force"][:, 0, labels.index(tip), 2], lw=1, label=name)
    for ax, tip in zip(axes, tips):
        for phase in sorted({v[0] for v in via}):
            for k in range(WIPE_STROKES):
                ax.axvline(start + (k + phase) * cycle, color="red", ls=":", lw=1)
        ax.set_ylabel(f"{tip} (N)", fontsize=8)
        ax.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel(f"time (s); wiping from {start:.1f} s" + (", red: via phases" if via else ""))
    return save_png_atomically(fig, Path(path))
