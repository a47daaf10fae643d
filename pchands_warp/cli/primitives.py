"""The `pchands primitives` commands: fit, report and wipe (cleaning primitives after Pham et al., cleaning tasks)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args, positive_int
from pchands_warp.core.errors import InputError

BUNDLED = "bundled"
REPORT_FILES = ("report.md", "report.json", "variance.png", "error_vs_bases.png", "primitives.png", "composition.png")


def _data_path(spec: str) -> Path | None:
    """A data path, or None for the bundled synthetic set (``bundled``)."""
    return None if spec == BUNDLED and not Path(spec).exists() else Path(spec)


def _inputs_of(data: Path | None) -> set[Path]:
    if data is None:
        return set()
    return {p.resolve() for p in data.iterdir()} | {data.resolve()} if data.is_dir() else {data.resolve()}


def _check_outputs(outputs, inputs: set[Path], overwrite: bool) -> None:
    """The output rules (``io.files.check_output``) for every output before any work starts."""
    from pchands_warp.io.files import OutputError, check_output

    for folder in {Path(o).parent for o in outputs}:
        if folder.exists() and not folder.is_dir():
            raise OutputError(f"{folder}: exists and is not a folder (--out names the output folder)")
    for out in outputs:
        check_output(out, Path(out).suffix, inputs=inputs, overwrite=overwrite)


def _load_data(spec: str | None, model=None):
    from pchands_warp.primitives.data import load_cleaning_data

    if spec is None:
        spec = model.meta["data_source"]
    data = load_cleaning_data(_data_path(spec))
    if model is not None and data.digest() != model.meta["data_digest"]:
        raise InputError(f"{spec}: not the data the model was fitted on (contents differ); pass that data with --data")
    return data


def cmd_fit(args) -> int:
    from pchands_warp.io.files import check_output
    from pchands_warp.primitives.data import FLEXION_JOINTS
    from pchands_warp.primitives.model import PrimitiveModel
    from pchands_warp.primitives.options import PrimitiveFitOptions

    options = from_args(PrimitiveFitOptions, args)
    data_path = _data_path(args.data)
    check_output(args.out, ".pt", inputs=_inputs_of(data_path), overwrite=args.overwrite)
    data = _load_data(args.data)
    joints = list(FLEXION_JOINTS) if options.joints == "flexion" else None
    model = PrimitiveModel.fit(data, joints=joints, library=args.library, variance=options.variance,
                               n_components=args.components, n_basis=options.n_basis, width=args.width,
                               ridge=args.ridge, samples=options.samples)
    model.meta["data_source"] = BUNDLED if data_path is None else str(data_path.resolve())
    model.save(args.out, overwrite=args.overwrite)
    ratio = model.pca.explained_variance_ratio[:model.pca.n_components].sum()
    print(f"{len(data)} segments, {len(model.tasks)} tasks (library: {', '.join(model.library)}); "
          f"{len(model.joint_names)} joints -> {model.pca.n_components} PCs ({100 * ratio:.1f} % of the variance); "
          f"{model.promps.basis.n_basis} bases per PC -> {args.out}")
    return 0


def cmd_report(args) -> int:
    from pchands_warp.primitives.model import PrimitiveModel
    from pchands_warp.primitives.report import write_report

    inputs = {args.model.resolve()} | (_inputs_of(_data_path(args.data)) if args.data else set())
    _check_outputs([args.out / f for f in REPORT_FILES], inputs, args.overwrite)
    model = PrimitiveModel.load(args.model)
    paths = write_report(model, _load_data(args.data, model), args.out)
    print(paths["table"].read_text())
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def cmd_wipe(args) -> int:
    from pchands_warp.io.files import save_text_atomically
    from pchands_warp.primitives.execute import force_at_phases, parse_via, replay
    from pchands_warp.primitives.model import PrimitiveModel
    from pchands_warp.primitives.options import WipeReplayOptions
    from pchands_warp.primitives.report import wipe_figure

    options = from_args(WipeReplayOptions, args)
    via = [parse_via(v) for v in args.via]
    runs = ["nominal", "conditioned"] if via else ["nominal"]
    outputs = [args.out / f"{r}.{s}" for r in runs for s in ("npz", "usda")] + [args.out / "wipe.json",
                                                                                args.out / "force.png"]
    _check_outputs(outputs, {args.model.resolve()}, args.overwrite)
    model = PrimitiveModel.load(args.model)
    model.condition_joints(model.promp(args.task), via, options.via_std)  # a bad task or via point fails before any run
    results = {}
    for run in runs:
        results[run] = replay(model, args.task, options.hand, via=via if run == "conditioned" else (),
                              via_std=options.via_std, time_scale=options.time_scale, samples=options.samples,
                              seed=options.seed, gain=options.gain,
                              out=args.out / run, overwrite=args.overwrite, device=args.device, progress=True)
        r = results[run]
        forces = ", ".join(f"{k} {v:.1f}" for k, v in r["mean_normal_force_n"].items())
        print(f"{run}: {r['manipulator']}, {args.task}, {r['worlds']} world(s), cycle {r['cycle_s']:.2f} s: all four "
              f"fingertips on the table in {100 * r['contact_fraction']:.0f} % of wiping frames (success "
              f"{r['success_rate']:.0%}); mean normal force (N) {forces}; tracking RMS "
              f"{max(r['tracking_rms_rad_per_world']):.3f} rad")
        if r["worlds"] > 1:
            force = np.array(r["mean_normal_force_per_world_n"])
            print(f"  over the {r['worlds']} worlds (mean, then {options.samples} ProMP draws): contact fraction "
                  f"{min(r['contact_fraction_per_world']):.2f}–{max(r['contact_fraction_per_world']):.2f}, mean normal "
                  f"force {force.mean():.2f} ± {force.std():.2f} N")
    if via:
        phases = sorted({v[0] for v in via})
        for run, r in results.items():
            r["force_at_via_phases_n"] = force_at_phases(args.out / f"{run}.npz", r["fingertips"], r["cycle_s"], phases)
        for phase in phases:
            print(f"normal force within ±0.05 of phase {phase}: " + "; ".join(
                f"{run} " + ", ".join(f"{t} {f:.1f}" for t, f in r["force_at_via_phases_n"][phase].items())
                for run, r in results.items()) + " (N)")
    save_text_atomically(args.out / "wipe.json", json.dumps(results, indent=1) + "\n")
    png = wipe_figure(results, {run: args.out / f"{run}.npz" for run in runs}, args.out / "force.png", via)
    records = ", ".join(str(args.out / r) for r in runs)
    print(f"wrote {args.out / 'wipe.json'}, {png} and the records ({records}.npz/.usda)")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.primitives.options import PrimitiveFitOptions, WipeReplayOptions

    prim = sub.add_parser("primitives", help="cleaning motions as PCA + ProMP synergy primitives (Pham et al., "
                          "cleaning tasks)")
    prim_sub = prim.add_subparsers(dest="primitives_command", required=True)
    p = prim_sub.add_parser("fit", help="PCA on the library tasks, one ProMP per task on the PC scores -> model.pt")
    p.add_argument("data", help="a .npz / .csv of demonstrations, a folder of them, or 'bundled' (the synthetic set)")
    p.add_argument("--out", type=Path, required=True)
    add_fields(p, PrimitiveFitOptions, ["joints", "variance"])
    p.add_argument("--components", type=positive_int, help="keep this many PCs instead")
    add_fields(p, PrimitiveFitOptions, ["n_basis"], {"n_basis": "--bases"})
    p.add_argument("--width", type=float, help="basis standard deviation (phase units; default the 0.7-overlap width)")
    p.add_argument("--ridge", type=float, help="ridge of the per-demonstration weights (default 1e-6)")
    add_fields(p, PrimitiveFitOptions, ["samples"], {"samples": "--phases"})
    p.add_argument("--library", nargs="+", help="the expert tasks (default: Pham et al.'s five training tasks)")
    add_overwrite(p)
    p.set_defaults(run=cmd_fit)
    p = prim_sub.add_parser("report", help="Pham et al.'s tables in form and their figures (Markdown, JSON, PNG)")
    p.add_argument("model", type=Path)
    p.add_argument("--out", type=Path, default=Path("out/primitives"))
    p.add_argument("--data", help="the data the model was fitted on (default: where it was read from)")
    add_overwrite(p)
    p.set_defaults(run=cmd_report)
    p = prim_sub.add_parser("wipe", help="the wipe task driven by a task's primitive (and a via-point variant)")
    p.add_argument("model", type=Path)
    p.add_argument("--task", required=True)
    p.add_argument("--via", action="append", default=[], metavar="PHASE:JOINT=VALUE",
                   help="via point (phase in [0, 1], a joint of the model, radians); repeatable")
    add_fields(p, WipeReplayOptions, ["via_std", "hand", "time_scale", "samples", "seed", "gain"])
    p.add_argument("--out", type=Path, default=Path("out/primitives_wipe"))
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_wipe)
