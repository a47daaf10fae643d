"""The main job on the bundled data: FK + anchors over every bundled manipulator, a table and a PNG."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from pchands_warp.io.library import bundled_manipulators, load_manipulator
from pchands_warp.kinematics.fk import fk_many

PLOT_CONFIGS = 3


def fk_report(out_dir, samples: int = 1000, seed: int = 0, device: str | None = None) -> dict[str, Path]:
    """Write ``fk_table.md`` (per-manipulator shape, timing and anchor extent) and ``anchors.png``."""
    from matplotlib.figure import Figure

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
        aperture = 1e3 * np.linalg.norm(r.anchors[:, [7, 11, 15, 19]] - r.anchors[:, None, 3], axis=-1).mean()
        rows.append(f"| {m.name} | {m.n_fingers} | {m.dof} | {m.n_bodies} | {'yes' if m.has_anchors else 'no'} | "
                    f"{extent:.1f} | {aperture:.1f} |")
    total = samples * len(manipulators)
    rows.append("")
    rows.append(f"{total} configurations of {len(manipulators)} manipulators in one launch: {elapsed * 1e3:.1f} ms "
                f"({total / elapsed:,.0f} configs/s) on {device or 'the default device'}.")
    table = out_dir / "fk_table.md"
    table.write_text("\n".join(rows) + "\n")

    cols = 4
    fig = Figure(figsize=(4 * cols, 4 * int(np.ceil(len(manipulators) / cols))))
    for k, (m, r) in enumerate(zip(manipulators, results)):
        ax = fig.add_subplot(int(np.ceil(len(manipulators) / cols)), cols, k + 1, projection="3d")
        for c in range(PLOT_CONFIGS):
            a = r.anchors[c]
            ax.scatter(a[:, 0], a[:, 1], a[:, 2], s=8, label=f"q{c}")
            for finger in range(5):
                chain = a[4 * finger:4 * finger + 4]
                ax.plot(chain[:, 0], chain[:, 1], chain[:, 2], lw=1, color=f"C{c}")
        ax.set_title(f"{m.name} ({m.n_fingers} fingers, {m.dof} dof)", fontsize=9)
        points = r.anchors[:PLOT_CONFIGS].reshape(-1, 3)
        centre, half = 0.5 * (points.max(0) + points.min(0)), 0.5 * np.ptp(points, axis=0).max()
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_box_aspect((1, 1, 1))
        ax.tick_params(labelsize=6)
    fig.tight_layout()
    png = out_dir / "anchors.png"
    fig.savefig(png, dpi=80)
    return {"table": table, "plot": png}


def lift_report(out_dir, seed: int = 0, overwrite: bool = False) -> dict[str, Path]:
    """The lift task in one CPU world: ``lift.usda`` (playback), ``lift.npz``, ``lift.json`` and ``lift_height.png``."""
    import json

    from matplotlib.figure import Figure

    from pchands_warp.io.files import save_png_atomically, save_text_atomically
    from pchands_warp.tasks import lift

    out_dir = Path(out_dir)
    result = lift(worlds=1, seed=seed, device="cpu", progress=True, out=out_dir / "lift", overwrite=overwrite)
    save_text_atomically(out_dir / "lift.json", json.dumps(result, indent=2) + "\n")
    with np.load(out_dir / "lift.npz") as traces:
        t, z, q = traces["time"], traces["object_com"][:, 0, 0, 2], traces["joint_q"][:, 0, 0]
    fig = Figure(figsize=(6, 3.2))
    ax = fig.subplots()
    ax.plot(t, 100 * (z - z[0]), label="can centre of mass rise (cm)")
    ax.plot(t, 10 * q, label="gripper joint (rad x 10)")
    ax.axhline(100 * 0.08, ls="--", c="grey", lw=0.8, label="success: 8 cm")
    ax.set_xlabel("time (s)")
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
    print(f"report: {paths['table']} and {paths['plot']}")
    if not args.no_sim:
        lift = lift_report(out, overwrite=args.overwrite)
        r = lift["result"]
        print(f"lift ({r['manipulator']}, {r['object']}, 1 world on the CPU): success {r['success_rate']:.0%}, "
              f"can rose {100 * r['mean_final_rise_m']:.1f} cm -> {lift['stage']} (playback), {lift['plot']}, "
              f"{lift['json']}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.cli.common import add_device, add_overwrite, positive_int

    p = sub.add_parser("demo", help="the main job on the bundled data: FK + anchors report, and a lift simulation")
    p.add_argument("--out", type=Path, default=Path("out/demo"))
    p.add_argument("--samples", type=positive_int, default=1000)
    add_device(p)
    p.add_argument("--no-sim", action="store_true", help="skip the lift simulation")
    add_overwrite(p)
    p.set_defaults(run=cmd_demo)
