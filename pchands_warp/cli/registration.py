"""`pchands register`: a template registered to a scan, or to every frame of a capture (in order, as a
warm-started sequence, or as Ray tasks)."""

from __future__ import annotations

import sys
from pathlib import Path

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args
from pchands_warp.core.errors import InputError

RAY_LOCAL = "local"


def cmd_register(args) -> int:
    import torch

    from pchands_warp.registration.options import RegisterOptions
    from pchands_warp.registration.outputs import summary_json

    options = from_args(RegisterOptions, args)
    torch.set_num_threads(options.threads)  # few threads each: several registrations share the cores
    target = Path(args.target)
    if target.is_dir() or target.suffix.lower() == ".txt":
        return _batch(args, options, target)
    if args.sequence or args.ray is not None:
        raise InputError(f"{target}: --sequence and --ray take a folder of frames or a .txt sequence file")
    from pchands_warp.registration.outputs import save_registration, summary
    from pchands_warp.registration.register import DEFAULT_STAGES, register, with_stages
    from pchands_warp.registration.stage import load_template
    from pchands_warp.registration.targets import load_landmarks

    template = load_template(options.template)
    landmarks = load_landmarks(args.landmarks) if args.landmarks else None
    reg = register(template, target, landmarks, stages=with_stages(DEFAULT_STAGES, options.steps_scale),
                   device=args.device, progress=not args.json)
    paths = save_registration(reg, args.out, overwrite=args.overwrite, inputs=[target, args.landmarks])
    result = summary(reg, paths)
    if args.json:
        print(summary_json(result.to_json()))
    else:
        print(f"registered {template.name} to {target}: surface error {result.surface_error_mm:.3f} mm in "
              f"{result.seconds:.1f} s; wrote {args.out}")
    return 0


def _batch(args, options, source: Path) -> int:
    from pchands_warp.registration.batch import RAY_LOCAL_CPUS_DEFAULT, register_frames
    from pchands_warp.registration.options import BatchOptions
    from pchands_warp.registration.outputs import summary_json

    if args.landmarks:
        raise InputError("--landmarks: with several frames, put each frame's landmarks beside it as "
                         "<frame stem>.landmarks.npy")
    batch = from_args(BatchOptions, args)
    use_ray = args.ray is not None
    report = register_frames(source, options.template, args.out, sequence=args.sequence, use_ray=use_ray,
                             ray_address=None if args.ray in (None, RAY_LOCAL) else args.ray, retries=batch.retries,
                             steps_scale=options.steps_scale, device=args.device,
                             num_cpus=batch.ray_cpus or RAY_LOCAL_CPUS_DEFAULT, gpus_per_task=batch.gpus_per_task)
    if args.json:
        print(summary_json(report.to_json()))
    else:
        print(f"{report.frames} frames: {len(report.registered)} registered, {len(report.skipped)} already done, "
              f"{len(report.failed)} failed ({report.seconds:.1f} s); results in {args.out}")
    for name, error in report.failed.items():
        print(f"pchands register: frame {name} failed: {error}", file=sys.stderr)
    return 1 if report.failed else 0


def add_commands(sub) -> None:
    from pchands_warp.registration.options import BatchOptions, RegisterOptions

    p = sub.add_parser("register", help="register a hand template to a scan (Shen et al. 2026, PCHands capture), or "
                       "to every frame of a capture")
    p.add_argument("target", help="a scan (.ply/.obj/.stl mesh or cloud, .npy [N, 3] or [N, 6]), or a folder of "
                   "frames / a .txt sequence file (one frame path a line)")
    add_fields(p, RegisterOptions, ["template"])
    p.add_argument("--out", required=True, help="output folder (one subfolder per frame for several frames)")
    p.add_argument("--landmarks", help="landmarks .npy [22, 3] in the anchor order (NaN rows: not given)")
    p.add_argument("--sequence", action="store_true", help="frames in order, each warm-started from the last")
    p.add_argument("--ray", nargs="?", const=RAY_LOCAL, metavar="ADDRESS", help="run frames as Ray tasks: a local "
                   "Ray, or the cluster at ADDRESS (e.g. auto, ray://host:10001)")
    add_fields(p, BatchOptions, ["ray_cpus", "gpus_per_task", "retries"])
    add_fields(p, RegisterOptions, ["steps_scale", "threads"])
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_register)
