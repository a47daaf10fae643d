"""`pchands synergy fit|report|sweep`."""

from __future__ import annotations

import json
from pathlib import Path

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args
from pchands_warp.core.errors import InputError


def cmd_fit(args) -> int:
    from pchands_warp.io.files import check_output
    from pchands_warp.io.library import bundled_manipulators
    from pchands_warp.synergy.model import SynergyModel
    from pchands_warp.synergy.options import SynergyFitOptions

    options = from_args(SynergyFitOptions, args)
    out = check_output(args.out, ".pt", overwrite=args.overwrite)
    model = SynergyModel.fit(args.manipulators or bundled_manipulators(),
                             samples_per_manipulator=options.samples_per_manipulator, seed=options.seed,
                             epochs=options.epochs, align_rounds=options.align_rounds, progress=True)
    model.save(out, overwrite=args.overwrite)
    print(f"{len(model.names)} manipulators x {options.samples_per_manipulator} configurations; alignment residual "
          "per round (mm): "
          f"{[round(r, 2) for r in model.history['alignment_residual_mm']]} -> {out}")
    return 0


def cmd_report(args) -> int:
    from pchands_warp.io.files import check_output_dir, save_text_atomically
    from pchands_warp.synergy.model import SynergyModel
    from pchands_warp.synergy.report import write_report

    model = SynergyModel.load(args.model)
    out = check_output_dir(args.out, inputs=[args.model], overwrite=args.overwrite)
    paths = write_report(model, out, samples=args.samples)
    print(paths["table"].read_text())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    if args.lift:
        from pchands_warp.tasks.synergy_lift import lift_along_pc1

        lifts = lift_along_pc1(model, args.lift, obj=args.object, worlds=args.lift_worlds, device=args.device)
        for name, r in lifts.items():
            print(f"lift along PC1, {name}, {args.object}, {r.worlds} world(s): success {r.success_rate:.0%}, "
                  f"rise {100 * r.metrics.mean_final_rise_m:.1f} cm (min {100 * r.metrics.min_final_rise_m:.1f})")
        save_text_atomically(out / "synergy_lift.json",
                             json.dumps({name: r.to_json() for name, r in lifts.items()}, indent=2) + "\n")
    return 0


def cmd_sweep(args) -> int:
    from pchands_warp.io.files import check_output_dir
    from pchands_warp.synergy.model import SynergyModel
    from pchands_warp.synergy.report import sweep_figure, sweep_stage

    model = SynergyModel.load(args.model)
    out = check_output_dir(args.out, inputs=[args.model], overwrite=args.overwrite)
    names = args.manipulators or model.names
    if not 1 <= args.pc <= len(model.pca_variance):
        raise InputError(f"--pc: expected 1 … {len(model.pca_variance)}, got {args.pc}")
    png = sweep_figure(model, out / f"pc{args.pc}_sweep.png", names=names, pc=args.pc)
    usd = sweep_stage(model, out / f"pc{args.pc}_sweep.usda", names=names, pc=args.pc)
    print(f"wrote {png} and {usd}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.synergy.options import SynergyFitOptions, SynergyReportOptions, SynergySweepOptions

    synergy = sub.add_parser("synergy", help="PCHands postural synergies: fit, report, sweep")
    syn_sub = synergy.add_subparsers(dest="synergy_command", required=True)
    p = syn_sub.add_parser("fit", help="anchors -> CVAE -> PCA with end-effector alignment; writes a .pt model")
    p.add_argument("--out", type=Path, required=True, help=".pt file")
    p.add_argument("--manipulators", nargs="+", help="default: every bundled manipulator")
    add_fields(p, SynergyFitOptions, ["samples_per_manipulator", "epochs", "align_rounds", "seed"],
               {"samples_per_manipulator": "--samples"})
    add_overwrite(p)
    p.set_defaults(run=cmd_fit)
    p = syn_sub.add_parser("report", help="PC1 vs aperture, reconstruction, recovery, transfer; tables and pictures")
    p.add_argument("model", type=Path)
    p.add_argument("--out", type=Path, default=Path("out/synergy"))
    add_fields(p, SynergyReportOptions, ["samples"])
    p.add_argument("--lift", nargs="+", metavar="MANIPULATOR", help="also run the lift task closing along PC1")
    add_fields(p, SynergyReportOptions, ["object", "lift_worlds"])
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_report)
    p = syn_sub.add_parser("sweep", help="a PNG grid and a time-sampled USD stage of manipulators along one PC")
    p.add_argument("model", type=Path)
    add_fields(p, SynergySweepOptions)
    p.add_argument("--manipulators", nargs="+")
    p.add_argument("--out", type=Path, default=Path("out/synergy"))
    add_overwrite(p)
    p.set_defaults(run=cmd_sweep)
