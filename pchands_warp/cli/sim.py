"""The `pchands scene`, `sim`, `task` and `synergy` commands."""

from __future__ import annotations

import json
from pathlib import Path


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    values = tuple(float(v) for v in text.split(","))
    if len(values) != n:
        raise ValueError(f"{what}: expected {n} comma-separated numbers, got '{text}'")
    return values


def _placed(spec: str):
    from pchands_warp.sim.scene import PlacedObject

    name, _, at = spec.partition("@")
    return PlacedObject(name, _floats(at, 3, f"--object {spec}") if at else (0.0, 0.0, 0.0))


def cmd_scene_new(args) -> int:
    from pchands_warp.sim.scene import Scene

    scene = Scene(args.manipulator, base_pos=_floats(args.base_pos, 3, "--base-pos"),
                  base_quat=_floats(args.base_quat, 4, "--base-quat"), objects=[_placed(o) for o in args.object],
                  **({"table_size": None} if args.no_table else {}))
    out = scene.write(args.out, overwrite=args.force)
    print(f"wrote {out}")
    return 0


def cmd_scene_show(args) -> int:
    from pchands_warp.sim.stage import describe_stage, open_scene, validate_stage

    scene = open_scene(args.scene)
    print(f"{scene.source}: manipulator {scene.manipulator.name} ({scene.manipulator.dof} dof) at {scene.manipulator_path}")
    print(describe_stage(scene.stage))
    problems = validate_stage(scene.stage)
    for problem in problems:
        print(f"problem: {problem}")
    print("valid" if not problems else f"{len(problems)} problem(s)")
    return 0 if not problems else 1


def cmd_scene_import_object(args) -> int:
    from pchands_warp.io.objects import import_mesh_object

    out = import_mesh_object(args.mesh, args.out, mass=args.mass, name=args.name)
    print(f"wrote {out}")
    return 0


def cmd_sim(args) -> int:
    from pchands_warp.sim.stage import open_scene
    from pchands_warp.sim.runner import SimulationDiverged, simulate
    from pchands_warp.sim.trajectory import load_trajectory

    scene = open_scene(args.scene)
    trajectory = load_trajectory(args.trajectory, scene.manipulator)
    try:
        record = simulate(scene, trajectory, solver=args.solver, worlds=args.worlds, seed=args.seed, dt=args.dt,
                          device=args.device, progress=True)
    except SimulationDiverged as err:
        written = err.record.write(args.out)
        print(f"pchands sim: {err}; recorded so far -> {', '.join(map(str, written))}")
        return 3
    written = record.write(args.out)
    print(f"{len(record)} frames, {args.worlds} world(s), solver {record.solver} -> {', '.join(map(str, written))}")
    return 0


def cmd_task(args) -> int:
    from pchands_warp.tasks.carry import run_task

    result = run_task(args.name, manipulator=args.manipulator, obj=args.object, worlds=args.worlds, seed=args.seed,
                      solver=args.solver, device=args.device, progress=not args.json, out=args.out)
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


def cmd_synergy(args) -> int:
    from pchands_warp.io.library import bundled_manipulators
    from pchands_warp.synergy.model import SynergyModel

    if args.synergy_command == "fit":
        if args.out.exists() and not args.force:
            raise FileExistsError(f"{args.out}: exists; pass --force to replace it")
        model = SynergyModel.fit(args.manipulators or bundled_manipulators(), samples_per_manipulator=args.samples,
                                 seed=args.seed, epochs=args.epochs, align_rounds=args.align_rounds, progress=True)
        model.save(args.out)
        print(f"{len(model.names)} manipulators x {args.samples} configurations; alignment residual per round (mm): "
              f"{[round(r, 2) for r in model.history['alignment_residual_mm']]} -> {args.out}")
        return 0
    from pchands_warp.synergy.report import sweep_figure, sweep_stage, write_report

    model = SynergyModel.load(args.model)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.synergy_command == "report":
        paths = write_report(model, args.out, samples=args.samples)
        print(paths["table"].read_text())
        print("wrote " + ", ".join(str(p) for p in paths.values()))
        if args.lift:
            from pchands_warp.synergy.report import lift_along_pc1

            lifts = lift_along_pc1(model, args.lift, obj=args.object, worlds=args.lift_worlds, device=args.device)
            for name, r in lifts.items():
                print(f"lift along PC1, {name}, {args.object}, {r['worlds']} world(s): success {r['success_rate']:.0%}, "
                      f"rise {100 * r['mean_final_rise_m']:.1f} cm (min {100 * r['min_final_rise_m']:.1f})")
            from pchands_warp.io.files import save_text_atomically

            save_text_atomically(args.out / "synergy_lift.json", json.dumps(lifts, indent=2) + "\n")
        return 0
    names = args.manipulators or model.names
    png = sweep_figure(model, args.out / f"pc{args.pc}_sweep.png", names=names, pc=args.pc)
    usd = sweep_stage(model, args.out / f"pc{args.pc}_sweep.usda", names=names, pc=args.pc)
    print(f"wrote {png} and {usd}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.sim.runner import SOLVERS
    from pchands_warp.tasks.carry import TASKS

    scene = sub.add_parser("scene", help="compose, inspect and validate USD scenes")
    scene_sub = scene.add_subparsers(dest="scene_command", required=True)
    p = scene_sub.add_parser("new", help="compose a table, objects and a manipulator on a 6-DoF base into a .usda")
    p.add_argument("out", type=Path)
    p.add_argument("--manipulator", required=True, help="bundled name or manipulator stage")
    p.add_argument("--object", action="append", default=[], help="NAME[@x,y,z]: bundled object or object stage, "
                   "bottom centre at x,y,z (repeatable)")
    p.add_argument("--base-pos", default="0,0,0.3", help="x,y,z of the manipulator's root body (m)")
    p.add_argument("--base-quat", default="0,0,0,1", help="x,y,z,w of the manipulator's root body")
    p.add_argument("--no-table", action="store_true")
    p.add_argument("--force", action="store_true", help="replace an existing file")
    p.set_defaults(run=cmd_scene_new)
    p = scene_sub.add_parser("show", help="print what a scene stage holds and validate it (exit 1 on problems)")
    p.add_argument("scene", help="scene file or bundled scene name")
    p.set_defaults(run=cmd_scene_show)
    p = scene_sub.add_parser("import-object", help="mesh file -> object stage with CoACD convex parts (cached)")
    p.add_argument("mesh", type=Path)
    p.add_argument("--mass", type=float, required=True, help="kg")
    p.add_argument("--out", type=Path, required=True, help="folder for <name>.usda and the .coacd cache")
    p.add_argument("--name")
    p.set_defaults(run=cmd_scene_import_object)

    p = sub.add_parser("sim", help="simulate a scene along a trajectory with Newton; writes RESULT.npz and RESULT.usda")
    p.add_argument("scene", help="scene file or bundled scene name")
    p.add_argument("--trajectory", required=True, help=".npz with time [T], joint_targets [T, dof], base_poses [T, 7]")
    p.add_argument("--out", required=True, help="result path without suffix (RESULT.npz, RESULT.usda)")
    p.add_argument("--solver", choices=SOLVERS, default="mujoco")
    p.add_argument("--worlds", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--dt", type=float, default=0.002)
    p.add_argument("--device")
    p.set_defaults(run=cmd_sim)

    p = sub.add_parser("task", help="run a manipulation task over many worlds and print its metrics")
    p.add_argument("name", choices=TASKS)
    p.add_argument("--manipulator")
    p.add_argument("--object")
    p.add_argument("--worlds", type=int, default=16)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--solver", choices=SOLVERS, default="mujoco")
    p.add_argument("--device")
    p.add_argument("--out", help="also write the simulation result (RESULT.npz, RESULT.usda)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=cmd_task)

    synergy = sub.add_parser("synergy", help="PCHands postural synergies: fit, report, sweep")
    syn_sub = synergy.add_subparsers(dest="synergy_command", required=True)
    p = syn_sub.add_parser("fit", help="anchors -> CVAE -> PCA with end-effector alignment; writes a .pt model")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--manipulators", nargs="+", help="default: every bundled manipulator")
    p.add_argument("--samples", type=int, default=10_000, help="configurations per manipulator")
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--align-rounds", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--force", action="store_true", help="replace an existing model file")
    p.set_defaults(run=cmd_synergy)
    p = syn_sub.add_parser("report", help="PC1 vs aperture, reconstruction, recovery, transfer; tables and pictures")
    p.add_argument("model", type=Path)
    p.add_argument("--out", type=Path, default=Path("out/synergy"))
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--lift", nargs="+", metavar="MANIPULATOR", help="also run the lift task closing along PC1")
    p.add_argument("--object", default="tomato_soup_can", help="--lift: the object")
    p.add_argument("--lift-worlds", type=int, default=1, help="--lift: worlds (seeded jitter of the object)")
    p.add_argument("--device", default="cpu", help="--lift: the simulation device")
    p.set_defaults(run=cmd_synergy)
    p = syn_sub.add_parser("sweep", help="a PNG grid and a time-sampled USD stage of manipulators along one PC")
    p.add_argument("model", type=Path)
    p.add_argument("--pc", type=int, default=1)
    p.add_argument("--manipulators", nargs="+")
    p.add_argument("--out", type=Path, default=Path("out/synergy"))
    p.set_defaults(run=cmd_synergy)
