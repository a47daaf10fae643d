"""The `pchands` command."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pchands_warp.io.files import save_npz_atomically


def cmd_manipulators(args) -> int:
    from pchands_warp.io.library import bundled_manipulators, load_manipulator

    print(f"{'name':<22} {'fingers':>7} {'dof':>4} {'bodies':>6} {'anchors':>7}")
    for name in bundled_manipulators():
        m = load_manipulator(name)
        print(f"{name:<22} {m.n_fingers:>7} {m.dof:>4} {m.n_bodies:>6} {'yes' if m.has_anchors else 'no':>7}")
    return 0


def cmd_fk(args) -> int:
    from pchands_warp.kinematics.fk import fk
    from pchands_warp.io.library import load_manipulator

    m = load_manipulator(args.manipulator, root=args.root)
    if args.q:
        if Path(args.q).resolve() == Path(args.out).resolve():
            raise SystemExit(f"--out {args.out}: would overwrite the input --q file")
        q = np.load(args.q)
    else:
        q = m.sample(args.samples, seed=args.seed, method=args.method)
    result = fk(m, q, device=args.device)
    arrays = {"q": q, "body_pos": result.body_pos, "body_quat": result.body_quat, "body_names": np.array(m.body_names)}
    if m.has_anchors:
        arrays.update(anchors=result.anchors, keypoints=result.keypoints)
    save_npz_atomically(Path(args.out), **arrays)
    print(f"{m.name}: {len(q)} configurations, {m.n_bodies} bodies{', 22 anchors, 9 keypoints' if m.has_anchors else ''} -> {args.out}")
    return 0


def cmd_profile(args) -> int:
    for device in args.device or [None]:
        if args.family == "fk":
            from pchands_warp.io.library import load_manipulator
            from pchands_warp.profiling.fk import format_rows, profile_fk

            m = load_manipulator(args.manipulator)
            batches = args.batches or [1, 100, 10_000, 100_000, 1_000_000]
            print(format_rows(m.name, profile_fk(m, batches=batches, device=device, repeats=args.repeats,
                                                 baselines=not args.no_baselines)))
        elif args.family == "render":
            from pchands_warp.profiling.render import DEFAULT_SHAPES, format_render_rows, profile_render

            shapes = [tuple(map(int, s.split("x"))) for s in args.rays] if args.rays else DEFAULT_SHAPES
            print(format_render_rows(profile_render(shapes, device=device, repeats=args.repeats, baselines=not args.no_baselines)))
        elif args.family == "synergy":
            from pchands_warp.profiling.synergy import format_synergy_rows, profile_synergy
            from pchands_warp.synergy.model import SynergyModel

            model = SynergyModel.load(args.model) if args.model else None
            print(format_synergy_rows(profile_synergy(samples=args.samples or 10_000, model=model)))
        elif args.family == "sim":
            from pchands_warp.profiling.sim import DEFAULT_WORLDS, format_sim_rows, profile_sim

            rows = [r for solver in args.solver or ["mujoco"]
                    for r in profile_sim(args.worlds or DEFAULT_WORLDS, device=device, solver=solver, steps=args.steps)]
            print(format_sim_rows(rows))
        else:
            from pchands_warp.profiling.fk import physics

            if args.family == "elastic":
                rows = physics.profile_elastic(args.sizes or physics.DEFAULT_TETS, device, args.repeats, not args.no_baselines)
                print(physics.format_elastic_rows(rows))
            else:
                rows = physics.profile_collision(args.sizes, device, args.repeats, not args.no_baselines)
                print(physics.format_collision_rows(rows))
    return 0


def cmd_import(args) -> int:
    from pchands_warp.io.convert import import_manipulator

    out = import_manipulator(args.source, args.out, root=args.root, name=args.name, overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


def cmd_demo(args) -> int:
    from pchands_warp.cli.demo import fk_report, lift_report

    paths = fk_report(args.out, samples=args.samples, device=args.device)
    print(Path(paths["table"]).read_text())
    print(f"report: {paths['table']} and {paths['plot']}")
    if not args.no_sim:
        lift = lift_report(args.out)
        r = lift["result"]
        print(f"lift ({r['manipulator']}, {r['object']}, 1 world on the CPU): success {r['success_rate']:.0%}, "
              f"can rose {100 * r['mean_final_rise_m']:.1f} cm -> {lift['stage']} (playback), {lift['plot']}, {lift['json']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pchands", description="Batched kinematics and simulation for hands and manipulators.")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("manipulators", help="list the bundled manipulators")
    p.set_defaults(run=cmd_manipulators)

    p = sub.add_parser("fk", help="forward kinematics of sampled or given configurations, written to .npz")
    p.add_argument("manipulator", help="bundled name, or a URDF / MJCF / USD file")
    p.add_argument("--root", help="keep only the subtree below this link (e.g. eef_link)")
    p.add_argument("--q", help=".npy file of configurations [B, dof] (default: sample)")
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--method", choices=["uniform", "fps"], default="uniform")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="fk.npz")
    p.add_argument("--device", help="cpu, cuda or cuda:N (default: $PCHANDS_DEVICE, else CUDA when present)")
    p.set_defaults(run=cmd_fk)

    p = sub.add_parser("profile", help="kernel throughput against baselines run in the same process")
    p.add_argument("family", choices=["fk", "render", "elastic", "collision", "sim", "synergy"])
    p.add_argument("--manipulator", default="shadow_hand_right", help="fk: the manipulator")
    p.add_argument("--batches", type=int, nargs="+", help="fk: batch sizes (default 1 100 10000 100000 1000000)")
    p.add_argument("--rays", nargs="+", help="render: RAYSxSAMPLES shapes, e.g. 4096x128 1000000x100")
    p.add_argument("--sizes", type=int, nargs="+", help="elastic: tet counts; collision: query point counts")
    p.add_argument("--worlds", type=int, nargs="+", help="sim: world counts (default 1 16)")
    p.add_argument("--solver", action="append", help="sim: solver, repeatable (default mujoco)")
    p.add_argument("--steps", type=int, default=200, help="sim: timed steps per row")
    p.add_argument("--model", help="synergy: a model file for the encode/decode rows")
    p.add_argument("--samples", type=int, help="synergy: configurations per manipulator (default 10000)")
    p.add_argument("--device", action="append", help="repeatable; default: the default device")
    p.add_argument("--repeats", type=int, default=20)
    p.add_argument("--no-baselines", action="store_true")
    p.set_defaults(run=cmd_profile)

    p = sub.add_parser("import", help="convert a URDF / MJCF / USD manipulator into a pchands USD stage")
    p.add_argument("source")
    p.add_argument("--out", required=True)
    p.add_argument("--root", help="keep only the subtree below this link (e.g. eef_link)")
    p.add_argument("--name")
    p.add_argument("--overwrite", action="store_true")
    p.set_defaults(run=cmd_import)

    p = sub.add_parser("demo", help="the main job on the bundled data: FK + anchors report, and a lift simulation")
    p.add_argument("--out", default="out/demo")
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--device")
    p.add_argument("--no-sim", action="store_true", help="skip the lift simulation")
    p.set_defaults(run=cmd_demo)

    from pchands_warp.cli.sim import add_commands

    add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        print(f"pchands {args.command}: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
