"""`pchands capture synth|reconstruct`: synthetic multi-view rigs, and density-field reconstruction of a rig."""

from __future__ import annotations

import json

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args, positive_int, spelled
from pchands_warp.core.errors import InputError


def cmd_synth(args) -> int:
    from pchands_warp.capture.options import SynthOptions
    from pchands_warp.capture.synth import manipulator_source, relaxed_pose, synthesize
    from pchands_warp.cli.kinematics import read_configurations
    from pchands_warp.io.library import load_manipulator

    options = from_args(SynthOptions, args)
    m = load_manipulator(args.manipulator)
    if args.q:
        q = read_configurations(args.q)
        q = q.reshape(-1) if q.ndim == 2 and q.shape[0] == 1 else q
    else:
        q = relaxed_pose(m)
    out = synthesize(manipulator_source(m, args.object), q, args.out, views=options.views,
                     held_out=options.held_out, size=options.size, supersample=options.supersample,
                     seed=options.seed, overwrite=args.overwrite, device=args.device, progress=True)
    print(f"wrote {out} ({options.views} training + {options.held_out} held-out views of {m.name}"
          f"{' with ' + args.object if args.object else ''}, {options.size} x {options.size} px)")
    return 0


def add_fit_options(p) -> None:
    """The fit's options, shared by `capture reconstruct` and `profile capture`."""
    from pchands_warp.capture.options import FitConfig

    stages = FitConfig.stages
    p.add_argument("--views", type=positive_int, help="use this many training views, spread over the rig")
    p.add_argument("--voxels", type=positive_int, nargs="+", help="nodes along the capture box per stage "
                   f"(default {spelled(tuple(s.voxels for s in stages))})")
    p.add_argument("--iterations", type=positive_int, nargs="+", help="iterations per stage "
                   f"(default {spelled(tuple(s.iterations for s in stages))})")
    add_fields(p, FitConfig, ["rays"])
    p.add_argument("--no-near-field", action="store_true", help="switch the near-field regulariser off")
    p.add_argument("--learn-backdrop", action="store_true", help="learn the backdrop even where the rig has clean "
                   "plates")
    add_fields(p, FitConfig, ["seed"])


def fit_config(args):
    """A ``FitConfig`` from ``add_fit_options``' arguments (stages from --voxels and --iterations)."""
    from pchands_warp.capture.options import FitConfig, Stage

    defaults = FitConfig()
    voxels = args.voxels or [s.voxels for s in defaults.stages]
    iterations = args.iterations or [s.iterations for s in defaults.stages]
    if len(iterations) != len(voxels):
        raise InputError(f"--iterations: expected one count per stage ({len(voxels)}), got {len(iterations)}")
    return from_args(FitConfig, args, ["rays", "seed"], stages=tuple(Stage(v, k) for v, k in zip(voxels, iterations)),
                     near_weight=0.0 if args.no_near_field else defaults.near_weight)


def cmd_reconstruct(args) -> int:
    from pchands_warp.capture.reconstruct import reconstruct, write_reconstruction
    from pchands_warp.capture.rig import CAMERAS_FILE, load_rig
    from pchands_warp.io.files import check_output_dir

    rig = load_rig(args.rig)
    inputs = [rig.folder / CAMERAS_FILE]
    check_output_dir(args.out, inputs=inputs, overwrite=args.overwrite)
    result = reconstruct(rig, fit_config(args), views=args.views, device=args.device, progress=True,
                         clean_plates=not args.learn_backdrop)
    write_reconstruction(result, args.out, overwrite=args.overwrite, inputs=inputs)
    print(json.dumps(result.metrics, indent=1))
    return 0


def add_commands(sub) -> None:
    from pchands_warp.capture.options import SynthOptions

    p = sub.add_parser("capture", help="synthetic multi-view captures and density-field reconstruction")
    commands = p.add_subparsers(dest="capture_command", required=True)
    s = commands.add_parser("synth", help="render a posed, coloured hand from a rig of calibrated cameras")
    s.add_argument("--manipulator", required=True, help="a bundled manipulator name or a URDF/MJCF/USD file")
    s.add_argument("--object", help="a bundled object name or object stage, held between the anchors")
    s.add_argument("--q", help="joint values [dof] (.npy); default: 30 %% of the way to the upper limits")
    add_fields(s, SynthOptions)
    s.add_argument("--out", required=True, help="the rig folder to write")
    add_device(s)
    add_overwrite(s)
    s.set_defaults(run=cmd_synth)
    r = commands.add_parser("reconstruct", help="fit a density field to a rig's views and extract the mesh")
    r.add_argument("rig", help="a rig folder (cameras.json + images/)")
    r.add_argument("--out", required=True, help="output folder: mesh.ply, field.npz, renders/, views.png, "
                   "metrics.json")
    add_fit_options(r)
    add_device(r)
    add_overwrite(r)
    r.set_defaults(run=cmd_reconstruct)

