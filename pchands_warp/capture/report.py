"""The picture of a reconstruction: held-out views as rows of captured | rendered | error."""

from __future__ import annotations

import numpy as np

from pchands_warp.capture import metrics as image_metrics
from pchands_warp.io.files import write_png


def save_view_grid(renders, scores: dict, file: str) -> None:
    """One row per held-out view: the captured image, the render, and |error| (mean over RGB) as a heat map."""
    from matplotlib.figure import Figure

    rows = len(renders)
    fig = Figure(figsize=(9.0, 3.0 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, 3, squeeze=False)
    heat = None
    for row, r in zip(axes, renders):
        error = np.abs(r.image - r.truth).mean(axis=-1)
        row[0].imshow(np.clip(r.truth, 0, 1))
        row[1].imshow(np.clip(r.image, 0, 1))
        heat = row[2].imshow(error, cmap="magma", vmin=0.0, vmax=0.25)
        row[0].set_ylabel(f"{r.view.name}\ny (px)")
        row[1].set_title(f"render: {image_metrics.psnr(r.image, r.truth):.2f} dB, "
                         f"SSIM {image_metrics.ssim(r.image, r.truth):.3f}", fontsize=9)
        for ax in row:
            ax.set_xlabel("x (px)")
    axes[0, 0].set_title("captured (held out)", fontsize=9)
    axes[0, 2].set_title("|error| (mean over RGB)", fontsize=9)
    fig.colorbar(heat, ax=axes[:, 2], label="absolute error (linear RGB)", shrink=0.8)
    summary = ", ".join(f"{k} {scores[k]:.3g}" for k in ("psnr", "ssim", "chamfer_mm", "seconds")
                        if scores.get(k) is not None)
    fig.suptitle(f"Held-out views: captured | rendered | error ({summary})", fontsize=10)
    write_png(fig, file, dpi=90)
