"""The main job on the bundled data: FK + anchors over every bundled manipulator, a table and a PNG."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pchands_warp.core.options import check_fields
from pchands_warp.io.library import bundled_manipulators, load_manipulator
from pchands_warp.kinematics.fk import fk_many
from pchands_warp.model.anchors import aperture


@dataclass(frozen=True)
class DemoOptions:
    """The demo's settings, owned here once (``fk_report``, ``pchands demo``)."""

    samples: int = field(default=1000, metadata={"help": "configurations per manipulator", "min": 1})

    def __post_init__(self):
        check_fields(self)


def fk_report(out_dir, samples: int = DemoOptions.samples, seed: int = 0, device: str | None = None) -> dict[str, Path]:
    """Write ``fk_table.md`` (per-manipulator shape, timing and anchor extent) and ``anchors.png``."""
    from pchands_warp.io.files import save_text_atomically

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = bundled_manipulators()
    manipulators = [load_manipulator(n) for n in names]
    batches = [(m, m.sample(samples, seed=seed)) for m in manipulators]
    fk_many(batches[:1], device=device)  # compile/load the kernel outside the timing
    start = time.perf_counter()
    results = fk_many(batches, device=device)
    elapsed = time.perf_counter() - start

    rows = ["| manipulator | fingers | dof | bodies | anchors | anchor extent (mm) | mean tip–thumb distance (mm) |",
            "|---|---|---|---|---|---|---|"]
    for m, r in zip(manipulators, results):
        extent = 1e3 * np.ptp(r.anchors.reshape(-1, 3), axis=0).max()
        tips = 1e3 * aperture(r.anchors).mean()
        rows.append(f"| {m.name} | {m.n_fingers} | {m.dof} | {m.n_bodies} | {'yes' if m.has_anchors else 'no'} | "
                    f"{extent:.1f} | {tips:.1f} |")
    total = samples * len(manipulators)
    rows.append("")
    rows.append(f"{total} configurations of {len(manipulators)} manipulators in one launch: {elapsed * 1e3:.1f} ms "
                f"({total / elapsed:,.0f} configs/s) on {device or 'the default device'}.")
    table = out_dir / "fk_table.md"
    save_text_atomically(table, "\n".join(rows) + "\n")

    png = anchors_figure(manipulators, [0.5 * (m.lower + m.upper) for m in manipulators], out_dir / "anchors.png",
                         device=device)
    return {"table": table, "plot": png}


def anchors_figure(manipulators, configurations, path, cols: int = 4, device: str | None = None) -> Path:
    """Each manipulator at one configuration (its mid-range one in the demo): shaded links coloured by finger,
    its 22 anchors as dots."""
    from matplotlib.figure import Figure

    from pchands_warp.io.files import save_png_atomically
    from pchands_warp.render.hand_views import draw_view, finger_legend_handles, render_poses

    rows = int(np.ceil(len(manipulators) / cols))
    fig = Figure(figsize=(2.4 * cols, 2.5 * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat:
        ax.set_axis_off()
    for ax, m, q in zip(axes.flat, manipulators, configurations):
        ax.set_axis_on()
        draw_view(ax, render_poses(m, q[None], width=240, height=240, device=device)[0])
        ax.set_title(f"{m.name}\n{m.n_fingers} fingers, {m.dof} dof", fontsize=7)
    fig.suptitle("Bundled manipulators, every joint at mid-range: links coloured by finger, anchors as dots",
                 fontsize=9)
    fig.legend(handles=finger_legend_handles(), loc="outside lower center", ncols=7, fontsize=7, frameon=False)
    return save_png_atomically(fig, path, dpi=100)


SWEEP_MANIPULATORS = ("robotiq_2f85", "kinova_3f_right", "allegro_hand_right", "leap_hand_right", "shadow_hand_right",
                      "human_hand_right")


def sweep_picture(out_dir, device: str | None = None) -> Path:
    """``pc1_sweep.png``: the bundled synergy model's PC1 decoded on a gripper, a 3-finger and four hands."""
    from pchands_warp.synergy.model import SynergyModel
    from pchands_warp.synergy.report import sweep_figure

    return sweep_figure(SynergyModel.load("pchands17"), Path(out_dir) / "pc1_sweep.png", names=list(SWEEP_MANIPULATORS),
                        device=device)


def lift_report(out_dir, seed: int = 0, overwrite: bool = False) -> dict[str, Path]:
    """The lift task in one CPU world: ``lift.usda`` (playback), ``lift.npz``, ``lift.json`` and ``lift_height.png``
    (their paths), and the ``TaskResult`` under "result"."""
    import json

    from matplotlib.figure import Figure

    from pchands_warp.io.files import save_png_atomically, save_text_atomically
    from pchands_warp.tasks import lift

    out_dir = Path(out_dir)
    result = lift(worlds=1, seed=seed, device="cpu", progress=True, out=out_dir / "lift", overwrite=overwrite)
    save_text_atomically(out_dir / "lift.json", json.dumps(result.to_json(), indent=2) + "\n")
    with np.load(out_dir / "lift.npz") as traces:
        t, z, q = traces["time"], traces["object_com"][:, 0, 0, 2], traces["joint_q"][:, 0, 0]
    fig = Figure(figsize=(6, 3.2))
    ax = fig.subplots()
    ax.plot(t, 100 * (z - z[0]), label="can centre of mass rise (cm)")
    ax.plot(t, 10 * q, label="gripper joint (rad x 10)")
    ax.axhline(100 * 0.08, ls="--", c="grey", lw=0.8, label="success: 8 cm")
    ax.set(title=f"Lift: {result.manipulator} and {result.object} (1 world)", xlabel="time (s)",
           ylabel="rise (cm) / joint (rad x 10)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_png_atomically(fig, out_dir / "lift_height.png")
    return {"json": out_dir / "lift.json", "stage": out_dir / "lift.usda", "plot": out_dir / "lift_height.png",
            "result": result}


def cmd_demo(args) -> int:
    from pchands_warp.io.files import check_output_dir

    out = check_output_dir(args.out, overwrite=args.overwrite)
    paths = fk_report(out, samples=args.samples, device=args.device)
    print(Path(paths["table"]).read_text())
    sweep = sweep_picture(out, device=args.device)
    print(f"report: {paths['table']}, {paths['plot']} (the manipulators and their anchors) and {sweep} (the "
          "bundled synergy model's PC1 on six of them)")
    if not args.no_sim:
        lift = lift_report(out, overwrite=args.overwrite)
        r = lift["result"]
        print(f"lift ({r.manipulator}, {r.object}, 1 world on the CPU): success {r.success_rate:.0%}, "
              f"can rose {100 * r.metrics.mean_final_rise_m:.1f} cm -> {lift['stage']} (playback), {lift['plot']}, "
              f"{lift['json']}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.cli.common import add_device, add_fields, add_overwrite

    p = sub.add_parser("demo", help="the main job on the bundled data: FK + anchors report, and a lift simulation")
    p.add_argument("--out", type=Path, default=Path("out/demo"))
    add_fields(p, DemoOptions)
    add_device(p)
    p.add_argument("--no-sim", action="store_true", help="skip the lift simulation")
    add_overwrite(p)
    p.set_defaults(run=cmd_demo)
