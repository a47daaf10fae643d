"""`pchands profile FAMILY`: each family's throughput against baselines timed in the same run."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator

from pchands_warp.cli.capture import add_fit_options
from pchands_warp.cli.common import add_device, add_fields, from_args, positive_int
from pchands_warp.cli.warmup import add_module_options
from pchands_warp.core.errors import InputError


def cmd_profile(args) -> int:
    for device in args.device or [None]:
        for line in args.profile(args, device):  # each row printed as soon as it is measured
            print(line, flush=True)
    return 0


def _fk(args, device) -> Iterator[str]:
    from pchands_warp.io.library import load_manipulator
    from pchands_warp.profiling.fk import format_rows, profile_fk
    from pchands_warp.profiling.options import FKProfile

    m = load_manipulator(args.manipulator)
    return format_rows(m.name, profile_fk(m, batches=from_args(FKProfile, args).batches, device=device,
                                          repeats=args.repeats, baselines=not args.no_baselines))


def _render(args, device) -> Iterator[str]:
    from pchands_warp.profiling.options import RenderProfile
    from pchands_warp.profiling.render import format_render_rows, profile_render

    return format_render_rows(profile_render(from_args(RenderProfile, args).rays, device=device, repeats=args.repeats,
                                             baselines=not args.no_baselines))


def _elastic(args, device) -> Iterator[str]:
    from pchands_warp.profiling import physics

    return physics.format_elastic_rows(physics.profile_elastic(args.sizes or physics.DEFAULT_TETS, device, args.repeats,
                                                               not args.no_baselines))


def _collision(args, device) -> Iterator[str]:
    from pchands_warp.profiling import physics

    return physics.format_collision_rows(physics.profile_collision(args.sizes, device, args.repeats,
                                                                   not args.no_baselines), physics.benchmark_sign())


def _sim(args, device) -> Iterator[str]:
    from pchands_warp.profiling.options import SimProfile
    from pchands_warp.profiling.sim import format_sim_rows, profile_sim

    options = from_args(SimProfile, args)
    return format_sim_rows(r for solver in options.solvers
                           for r in profile_sim(options.worlds, device=device, solver=solver, steps=options.steps))


def _synergy(args, device) -> Iterator[str]:
    from pchands_warp.profiling.synergy import format_synergy_rows, profile_synergy
    from pchands_warp.synergy.model import SynergyModel

    model = SynergyModel.load(args.model) if args.model else None
    return format_synergy_rows(profile_synergy(samples=args.samples, model=model))


def _primitives(args, device) -> Iterator[str]:
    from pchands_warp.profiling.primitives import format_primitives_rows, profile_primitives

    return format_primitives_rows(profile_primitives(args.data, repeats=args.repeats, device=device))


def _capture(args, device) -> Iterator[str]:
    from pchands_warp.cli.capture import fit_config
    from pchands_warp.profiling.capture import format_capture_rows, profile_capture

    return format_capture_rows(profile_capture(args.rig, fit_config(args), views=args.views, device=device,
                                               repeats=args.repeats, baselines=not args.no_baselines,
                                               clean_plates=not args.learn_backdrop))


def _grasp(args, device) -> Iterator[str]:
    from pchands_warp.profiling.grasp import format_grasp_rows, profile_grasp
    from pchands_warp.profiling.options import GraspProfile

    options = from_args(GraspProfile, args)
    return format_grasp_rows(profile_grasp(options.manipulator, options.object, options.candidates, options.steps,
                                           device))


def _retarget(args, device) -> Iterator[str]:
    from pchands_warp.profiling.options import RetargetProfile
    from pchands_warp.profiling.retarget import format_retarget_rows, profile_retarget

    options = from_args(RetargetProfile, args)
    return format_retarget_rows(profile_retarget(options.manipulators, options.frames, options.steps,
                                                 device or "cpu", not args.no_baselines))


def _register(args, device) -> Iterator[str]:
    import torch

    from pchands_warp.profiling.registration import format_registration_rows, profile_registration

    torch.set_num_threads(args.threads)
    return format_registration_rows(args.template, profile_registration(
        args.template, device, points=args.points, frames=args.frames, partial=not args.full,
        steps_scale=args.steps_scale))


def cmd_profile_compile(args) -> int:
    import warnings

    from pchands_warp.cli.warmup import print_builds
    from pchands_warp.core.kernel_build import cold_builds

    if args.arch and args.device:
        raise InputError("--arch and --device: give one (--arch builds CUDA code without a device)")
    warnings.filterwarnings("ignore", message=".*-march=native.*")  # a timing build is never shipped
    targets = [{"arch": args.arch}] if args.arch else [{"device": d} for d in args.device or [None]]
    runs = [cold_builds(modules=args.modules, workers=args.workers, **target) for target in targets]  # checked here
    print(f"Kernel modules built from source (no kernel cache), {args.workers or 'min(4, cores)'} at once")
    for builds in runs:
        print_builds(builds)
    return 0


def _family(sub, name: str, help: str, run, options=None, baselines: bool = True):
    """A family's parser; ``options``: its profile options class, whose ``repeats`` field (where it has one)
    makes ``--repeats``."""
    p = sub.add_parser(name, help=help)
    add_device(p, repeat=True)
    if options is not None and "repeats" in {f.name for f in dataclasses.fields(options)}:
        add_fields(p, options, ["repeats"])
    if baselines:
        p.add_argument("--no-baselines", action="store_true", help="time our kernels only")
    p.set_defaults(run=cmd_profile, profile=run)
    return p


def add_commands(sub) -> None:
    from pchands_warp.profiling.options import (
        CaptureProfile,
        FKProfile,
        GraspProfile,
        PhysicsProfile,
        PrimitivesProfile,
        RegisterProfile,
        RenderProfile,
        RetargetProfile,
        SimProfile,
        SynergyProfile,
    )

    profile = sub.add_parser("profile", help="kernel throughput against baselines run in the same process")
    families = profile.add_subparsers(dest="family", required=True)
    p = _family(families, "fk", "FK of one manipulator per batch size, against numpy and pytorch_kinematics", _fk,
                FKProfile)
    p.add_argument("--manipulator", default="shadow_hand_right")
    add_fields(p, FKProfile, ["batches"])
    p = _family(families, "render", "volume weights on packed rays, against numpy, torch and nerfacc", _render,
                RenderProfile)
    add_fields(p, RenderProfile, ["rays"])
    p = _family(families, "elastic", "Neo-Hookean energy + gradient on a tet lattice, against numpy", _elastic,
                PhysicsProfile)
    p.add_argument("--sizes", type=positive_int, nargs="+", help="tet counts (the lattice rounds up to 6 n^3)")
    p = _family(families, "collision", "signed distance to a 50k-triangle mesh, against trimesh", _collision,
                PhysicsProfile)
    p.add_argument("--sizes", type=positive_int, nargs="+", help="query point counts")
    p = _family(families, "sim", "env-steps/s of simulate against a bare Newton loop", _sim, SimProfile, False)
    add_fields(p, SimProfile, flags={"solvers": "--solver"})
    p = _family(families, "primitives", "PCA + ProMP library fits and composition, against movement_primitives",
                _primitives, PrimitivesProfile, False)
    p.add_argument("--data", help="demonstrations (default: the bundled synthetic set)")
    p = _family(families, "grasp", "grasp candidates optimised per second, against one at a time", _grasp,
                GraspProfile, False)
    add_fields(p, GraspProfile)


    p = _family(families, "retarget", "retargeting and refinement of a demonstration, against dex-retargeting",
                _retarget, RetargetProfile)
    add_fields(p, RetargetProfile, flags={"manipulators": "--manipulator"})
    p = _family(families, "synergy", "anchor data set and encode/decode throughput", _synergy, SynergyProfile, False)
    p.add_argument("--model", help="a model file for the encode/decode rows")
    add_fields(p, SynergyProfile)
    p = _family(families, "capture", "reconstruct a rig: seconds per frame, samples/s, step halves against torch",
                _capture, CaptureProfile)
    p.add_argument("--rig", help="a rig folder (default: the bundled human-hand capture)")
    add_fit_options(p)


    p = families.add_parser("compile", help="seconds to build each kernel module from source, for a device or "
                            "(--arch, no GPU needed) a CUDA architecture")
    add_device(p, repeat=True)
    p.add_argument("--arch", type=positive_int, help="CUDA compute capability to build for, e.g. 90 (H100, H200)")
    add_module_options(p)
    p.set_defaults(run=cmd_profile_compile)
    p = _family(families, "register", "seconds per registered frame (full, pose only, sequence) on synthetic scans",
                _register, RegisterProfile, False)
    add_fields(p, RegisterProfile, ["template", "points", "frames"])
    p.add_argument("--full", action="store_true", help="full scans (default: partial, one side)")
    add_fields(p, RegisterProfile, ["steps_scale", "threads"])
