"""What a synergy model shows (Puang et al. 2025, experiments): PC1 against grip aperture, reconstruction, joint
recovery, transfer, and pictures of a PC1 sweep (a PNG grid and a time-sampled USD stage)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pchands_warp.io.files import save_png_atomically, save_stage_atomically, save_text_atomically
from pchands_warp.io.stage import add_posed_manipulator, new_stage, set_time_range, valid_identifier
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS, aperture
from pchands_warp.synergy.model import SynergyModel
from pchands_warp.synergy.options import SynergyReportOptions, SynergySweepOptions

SWEEP_REBOUND = 0.05  # a sweep is monotonic if it never reopens by more than 5 % of its aperture range



def _rank(x: np.ndarray) -> np.ndarray:
    return np.argsort(np.argsort(x)).astype(float)


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(_rank(a), _rank(b))[0, 1])


def _rebound(openings: np.ndarray) -> float:
    """The largest reopening along a closing sweep: max over i < j of openings[j] − openings[i], at least 0."""
    return float(max(0.0, np.max(openings - np.minimum.accumulate(openings))))


def metrics(model: SynergyModel, samples: int = SynergyReportOptions.samples, seed: int = 1, sweep_points: int = 9,
            span: float = 1.5, ik_samples: int = 100) -> dict:
    """Per manipulator: corr(PC1, aperture), sweep monotonicity, reconstruction (k = 2, 10) and fingertip recovery
    errors in mm, and the rank agreement of its sweep apertures with the other manipulators' (transfer)."""
    sweep = model.pc1_sweep(sweep_points, span)
    rows, sweeps = {}, {}
    for name in model.names:
        m = model.manipulators[model.index(name)]
        q = m.sample(samples, seed=seed)
        anchors = model.aligned_anchors(name, q)
        s = model.encode_anchors(name, anchors, 10)
        recon = {k: 1e3 * float(np.linalg.norm(model.decode_anchors(name, s[:, :k]) - anchors, axis=-1).mean())
                 for k in (2, 10)}
        decoded = model.decode_anchors(name, s[:ik_samples])
        q_back = model.decode(name, s[:ik_samples])
        tips = list(FINGERTIPS)
        recovery = 1e3 * float(np.linalg.norm(model.aligned_anchors(name, q_back)[:, tips] - decoded[:, tips],
                                              axis=-1).mean())
        sweeps[name] = aperture(model.decode_anchors(name, sweep))
        rebound = _rebound(sweeps[name])
        rows[name] = {"corr_pc1_aperture": float(np.corrcoef(s[:, 0], aperture(anchors))[0, 1]),
                      "sweep_monotonic": bool(rebound <= SWEEP_REBOUND * np.ptp(sweeps[name])),
                      "sweep_rebound_mm": 1e3 * rebound, "sweep_aperture_cm": (100 * sweeps[name]).round(2).tolist(),
                      "recon_mm_k2": recon[2], "recon_mm_k10": recon[10], "fingertip_recovery_mm": recovery,
                      "within_limits": bool(np.all((q_back >= m.lower - 1e-9) & (q_back <= m.upper + 1e-9)))}
    mean_sweep = np.mean(list(sweeps.values()), axis=0)
    for name in model.names:
        rows[name]["transfer_rank_agreement"] = spearman(sweeps[name], mean_sweep)
    return {"explained_variance_ratio": model.explained_variance_ratio.round(4).tolist(),
            "alignment_residual_mm": model.history.get("alignment_residual_mm", []),
            "sweep_sigma": np.linspace(-span, span, sweep_points).tolist(), "manipulators": rows}


def format_metrics(result: dict) -> str:
    lines = ["| manipulator | corr(PC1, aperture) | PC1 sweep monotonic (largest reopening) | recon k=2 (mm) | "
             "recon k=10 (mm) | "
             "fingertip recovery (mm) | transfer rank agreement |", "|---|---|---|---|---|---|---|"]
    for name, r in result["manipulators"].items():
        monotonic = "yes" if r["sweep_monotonic"] else "no"
        lines.append(f"| {name} | {r['corr_pc1_aperture']:+.2f} | {monotonic} ({r['sweep_rebound_mm']:.1f} mm) | "
                     f"{r['recon_mm_k2']:.1f} | {r['recon_mm_k10']:.1f} | {r['fingertip_recovery_mm']:.1f} | "
                     f"{r['transfer_rank_agreement']:+.2f} |")
    evr = np.cumsum(result["explained_variance_ratio"])
    lines.append("")
    lines.append("cumulative explained variance: " + ", ".join(f"k={k + 1}: {v:.2f}" for k, v in enumerate(evr)))
    return "\n".join(lines)


def sweep_figure(model: SynergyModel, path, names: list[str] | None = None, points: int = 7, span: float = 1.5,
                 pc: int = SynergySweepOptions.pc, device: str | None = None) -> Path:
    """A PNG grid: one row per manipulator (one camera each), one column per point of the sweep along ``pc``;
    the hands decoded there, shaded and coloured by finger, their grip aperture (Puang et al. 2025) in mm below."""
    from matplotlib.figure import Figure

    from pchands_warp.render.hand_views import draw_view, finger_legend_handles, render_poses

    names = names or model.names
    s = np.zeros((points, pc))
    s[:, pc - 1] = np.linspace(-span, span, points) * np.sqrt(model.pca_variance[pc - 1])
    fig = Figure(figsize=(1.3 * points + 0.8, 1.45 * len(names) + 0.9), layout="constrained")
    axes = fig.subplots(len(names), points, squeeze=False)
    for row, name in enumerate(names):
        m = model.manipulators[model.index(name)]
        q = model.decode(name, s).astype(np.float32)
        openings = 1e3 * aperture(fk(m, q, device="cpu").anchors)
        for col, view in enumerate(render_poses(m, q, width=160, height=160, device=device)):
            ax = axes[row, col]
            draw_view(ax, view, anchors=False, scale_bar=col == 0)
            ax.set_xlabel(f"{openings[col]:.0f} mm", fontsize=6, labelpad=1)
            if col == 0:
                ax.set_ylabel(name.replace("_", " "), fontsize=6)
            if row == 0:
                ax.set_title(f"{s[col, pc - 1] / np.sqrt(model.pca_variance[pc - 1]):+.1f}σ", fontsize=7)
    fig.suptitle(f"Decoded along PC{pc} (columns: latent value in standard deviations; under each hand: grip "
                 "aperture, thumb tip to fingertips)", fontsize=8)
    fig.legend(handles=finger_legend_handles(anchors=False), loc="outside lower center", ncols=6, fontsize=6,
               frameon=False)
    return save_png_atomically(fig, path, dpi=120)


def sweep_stage(model: SynergyModel, path, names: list[str] | None = None, points: int = 25, span: float = 1.5,
                pc: int = SynergySweepOptions.pc, spacing: float = 0.3) -> Path:
    """A time-sampled USD stage: each manipulator (a copy of its stage, side by side) posed by the decoded joint
    angles along the sweep, one time code per sweep point."""
    from pxr import Sdf, UsdGeom


    names = names or model.names
    s = np.zeros((points, pc))
    s[:, pc - 1] = np.linspace(-span, span, points) * np.sqrt(model.pca_variance[pc - 1])
    stage = new_stage(physics=False)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Sweep").GetPrim())
    set_time_range(stage, points, 10)
    for k, name in enumerate(names):
        m = model.manipulators[model.index(name)]
        result = fk(m, model.decode(name, s).astype(np.float32), device="cpu")
        add_posed_manipulator(stage, Sdf.Path(f"/Sweep/{valid_identifier(name)}"), m, result.body_pos,
                              result.body_quat, [spacing * k, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    return save_stage_atomically(stage, path)


def write_report(model: SynergyModel, out_dir, samples: int = SynergyReportOptions.samples) -> dict[str, Path]:
    """``synergy_metrics.json`` + ``synergy_metrics.md``, ``explained_variance.png``, ``pc1_sweep.png``,
    ``pc1_sweep.usda``."""
    from matplotlib.figure import Figure


    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = metrics(model, samples=samples)
    save_text_atomically(out / "synergy_metrics.json", json.dumps(result, indent=2) + "\n")
    save_text_atomically(out / "synergy_metrics.md", format_metrics(result) + "\n")
    fig = Figure(figsize=(4, 3))
    ax = fig.subplots()
    evr = np.asarray(result["explained_variance_ratio"])
    ax.bar(np.arange(1, len(evr) + 1), evr, label="per component")
    ax.plot(np.arange(1, len(evr) + 1), np.cumsum(evr), "k-o", ms=3, label="cumulative")
    ax.set_xlabel("principal component of the CVAE latent")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_png_atomically(fig, out / "explained_variance.png")
    return {"json": out / "synergy_metrics.json", "table": out / "synergy_metrics.md",
            "variance": out / "explained_variance.png", "sweep_png": sweep_figure(model, out / "pc1_sweep.png"),
            "sweep_usd": sweep_stage(model, out / "pc1_sweep.usda")}
