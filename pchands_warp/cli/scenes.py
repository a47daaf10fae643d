"""`pchands scene`, `pchands sim` and `pchands task`."""

from __future__ import annotations

import json
from pathlib import Path

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, floats, from_args
from pchands_warp.core.errors import InputError


def _placed(spec: str):
    from pchands_warp.sim.scene import PlacedObject

    name, _, at = spec.partition("@")
    return PlacedObject(name, floats(at, 3, f"--object {spec}") if at else (0.0, 0.0, 0.0))


def cmd_scene_new(args) -> int:
    from pchands_warp.sim.scene import Scene

    scene = Scene(args.manipulator, base_pos=floats(args.base_pos, 3, "--base-pos"),
                  base_quat=floats(args.base_quat, 4, "--base-quat"), objects=[_placed(o) for o in args.object],
                  **({"table_size": None} if args.no_table else {}))
    out = scene.write(args.out, overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


def cmd_scene_show(args) -> int:
    from pchands_warp.sim.stage import describe_stage, open_scene, validate_stage

    scene = open_scene(args.scene)
    m = scene.manipulator
    print(f"{scene.source}: manipulator {m.name} ({m.dof} dof) at {scene.manipulator_path}, base at "
          f"({', '.join(f'{v:.3f}' for v in scene.base0[:3])}) m, quaternion "
          f"({', '.join(f'{v:.3f}' for v in scene.base0[3:])})")
    print(describe_stage(scene.stage))
    problems = validate_stage(scene.stage)
    for problem in problems:
        print(f"problem: {problem}")
    print("valid" if not problems else f"{len(problems)} problem(s)")
    return 0 if not problems else 1


def cmd_scene_import_object(args) -> int:
    from pchands_warp.io.objects import import_mesh_object

    out = import_mesh_object(args.mesh, args.out, mass=args.mass, name=args.name, friction=args.friction,
                             overwrite=args.overwrite)
    print(f"wrote {out}")
    return 0


def cmd_sim(args) -> int:
    from pchands_warp.sim.options import SimOptions
    from pchands_warp.sim.record import result_paths
    from pchands_warp.sim.runner import SimulationDiverged, simulate
    from pchands_warp.sim.stage import open_scene
    from pchands_warp.sim.trajectory import load_trajectory

    options = from_args(SimOptions, args)
    scene = open_scene(args.scene)
    trajectory = load_trajectory(args.trajectory, scene.manipulator, base0=scene.base0)
    write = {"overwrite": args.overwrite, "inputs": [scene.source, args.trajectory]}
    result_paths(args.out, **write)  # before the run: a bad output name fails now, not after the simulation
    try:
        record = simulate(scene, trajectory, solver=options.solver, worlds=options.worlds, seed=options.seed,
                          dt=options.dt, device=args.device, progress=True)
    except SimulationDiverged as err:
        written = err.record.write(args.out, **write)
        print(f"pchands sim: {err}; recorded so far -> {', '.join(map(str, written))}")
        return 3
    written = record.write(args.out, **write)
    print(f"{len(record)} frames, {options.worlds} world(s), solver {record.solver} -> {', '.join(map(str, written))}")
    return 0


GRASP_OPTIONS = ("method", "candidates", "screen", "screen_worlds", "screen_rounds", "confirm", "batches", "verify")
GRASP_FLAGS = {"method": "--grasp", "verify": "--verify-worlds"}


def _grasp_choice(args):
    from pchands_warp.grasp.options import GraspChoice

    synergy = None
    if args.synergy:
        from pchands_warp.synergy.model import SynergyModel

        synergy = SynergyModel.load(args.synergy)
    return from_args(GraspChoice, args, [*GRASP_OPTIONS, "synergies"], synergy=synergy)


def _task_options(args):
    from pchands_warp.sim.options import TaskOptions

    return from_args(TaskOptions, args)


def cmd_task(args) -> int:
    from pchands_warp.tasks import run_task

    if args.matrix:
        return _matrix(args)
    task = _task_options(args)
    extra = {"grasp": _grasp_choice(args)} if args.name in ("lift", "relocate") else {}
    result = run_task(args.name, manipulator=args.manipulator, obj=args.object, worlds=task.worlds, seed=task.seed,
                      solver=task.solver, device=args.device, progress=not args.json, out=args.out,
                      overwrite=args.overwrite, **extra).to_json()
    print(json.dumps(result) if args.json else "\n".join(f"{k}: {v}" for k, v in result.items()))
    return 0


def _matrix(args) -> int:
    from pchands_warp.io.files import check_output_dir
    from pchands_warp.io.library import bundled_manipulators
    from pchands_warp.io.objects import bundled_objects
    from pchands_warp.tasks.matrix import success_matrix

    if args.name != "lift":
        raise InputError(f"--matrix runs the lift task, not {args.name}")
    if not args.out:
        raise InputError("--matrix needs --out DIR (matrix.json and matrix.png)")
    if args.manipulator or args.object:
        raise InputError("--matrix takes --manipulators and --objects (lists), not --manipulator / --object")
    task = _task_options(args)
    out = check_output_dir(args.out, inputs=[args.synergy], overwrite=args.overwrite)
    matrix = success_matrix(args.manipulators or bundled_manipulators(), args.objects or bundled_objects(),
                            worlds=task.worlds, seed=task.seed, solver=task.solver, device=args.device,
                            grasp=_grasp_choice(args), out=out, progress=not args.json)
    if args.json:
        print(json.dumps(matrix))
    else:
        from pchands_warp.tasks.matrix import cell_label

        for cell in matrix["cells"]:
            why = cell.get("reason") or cell.get("error", "")  # a pair that does not fit, or whose run failed
            print(f"{cell['manipulator']:>20} {cell['object']:>16}: {cell_label(cell).replace(chr(10), ' ')}"
                  + (f"  ({why})" if why else ""))
        print(f"wrote {out / 'matrix.json'} and {out / 'matrix.png'}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.grasp.options import GraspChoice
    from pchands_warp.sim.options import SimOptions, TaskOptions
    from pchands_warp.tasks import TASKS

    scene = sub.add_parser("scene", help="compose, inspect and validate USD scenes")
    scene_sub = scene.add_subparsers(dest="scene_command", required=True)
    p = scene_sub.add_parser("new", help="compose a table, objects and a manipulator on a 6-DoF base into a .usda")
    p.add_argument("out", type=Path)
    p.add_argument("--manipulator", required=True, help="bundled name, or a manipulator stage / URDF / MJCF file")
    p.add_argument("--object", action="append", default=[], help="NAME[@x,y,z]: bundled object or object stage, "
                   "bottom centre at x,y,z (repeatable)")
    p.add_argument("--base-pos", default="0,0,0.3", help="x,y,z of the manipulator's root body in m (default 0,0,0.3)")
    p.add_argument("--base-quat", default="0,0,0,1", help="x,y,z,w of the manipulator's root body (default 0,0,0,1)")
    p.add_argument("--no-table", action="store_true", help="no table (the floor stays)")
    add_overwrite(p)
    p.set_defaults(run=cmd_scene_new)
    p = scene_sub.add_parser("show", help="print what a scene stage holds and validate it (exit 1 on problems)")
    p.add_argument("scene", help="scene file or bundled scene name")
    p.set_defaults(run=cmd_scene_show)
    p = scene_sub.add_parser("import-object", help="mesh file -> object stage with convex parts (CoACD, cached)")
    p.add_argument("mesh", type=Path)
    p.add_argument("--mass", type=float, required=True, help="kg")
    p.add_argument("--friction", type=float, default=0.8, help="static and dynamic friction (default 0.8)")
    p.add_argument("--out", type=Path, required=True, help="folder for <name>.usda and the .coacd cache")
    p.add_argument("--name")
    add_overwrite(p)
    p.set_defaults(run=cmd_scene_import_object)

    p = sub.add_parser("sim", help="simulate a scene along a trajectory with Newton; writes RESULT.npz and RESULT.usda")
    p.add_argument("scene", help="scene file or bundled scene name")
    p.add_argument("--trajectory", required=True, help=".npz with time [T], joint_targets [T, dof], base_poses [T, 7]")
    p.add_argument("--out", required=True, help="result path without suffix (RESULT.npz, RESULT.usda)")
    add_fields(p, SimOptions)
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_sim)

    p = sub.add_parser("task", help="run a manipulation task over many worlds and print its metrics")
    p.add_argument("name", choices=TASKS)
    p.add_argument("--manipulator", help="bundled name or manipulator stage")
    p.add_argument("--object", help="bundled object name or object stage")
    add_fields(p, TaskOptions)
    add_device(p)
    p.add_argument("--out", help="also write the simulation result (RESULT.npz, RESULT.usda); with --matrix, the "
                   "folder for matrix.json and matrix.png")
    add_overwrite(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    g = p.add_argument_group("grasps (lift, relocate)")
    add_fields(g, GraspChoice, GRASP_OPTIONS, GRASP_FLAGS)
    g.add_argument("--synergy", help="a synergy model (.pt): optimise grasps in its latent space")
    add_fields(g, GraspChoice, ["synergies"])
    g = p.add_argument_group("success matrix (lift)")
    g.add_argument("--matrix", action="store_true", help="every manipulator x object pair: matrix.json + matrix.png")
    g.add_argument("--manipulators", nargs="+", help="--matrix rows (default: every bundled manipulator)")
    g.add_argument("--objects", nargs="+", help="--matrix columns (default: every bundled object)")
    p.set_defaults(run=cmd_task)
