"""`pchands register`: a template registered to a scan, or to every frame of a capture (in order, as a
warm-started sequence, or as Ray tasks)."""

from __future__ import annotations

import sys
from pathlib import Path

from pchands_warp.cli.common import add_device, add_overwrite, non_negative_int
from pchands_warp.core.errors import InputError

RAY_LOCAL = "local"


def _positive_float(text: str) -> float:
    import argparse

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got '{text}'") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {value}")
    return value


def cmd_register(args) -> int:
    import torch

    from pchands_warp.registration.outputs import summary_json

    torch.set_num_threads(args.threads)  # few threads each: several registrations share the cores
    target = Path(args.target)
    if target.is_dir() or target.suffix.lower() == ".txt":
        return _batch(args, target)
    if args.sequence or args.ray is not None:
        raise InputError(f"{target}: --sequence and --ray take a folder of frames or a .txt sequence file")
    from pchands_warp.registration.outputs import save_registration, summary
    from pchands_warp.registration.register import DEFAULT_STAGES, register, with_stages
    from pchands_warp.registration.stage import load_template
    from pchands_warp.registration.targets import load_landmarks

    template = load_template(args.template)
    landmarks = load_landmarks(args.landmarks) if args.landmarks else None
    reg = register(template, target, landmarks, stages=with_stages(DEFAULT_STAGES, args.steps_scale),
                   device=args.device, progress=not args.json)
    paths = save_registration(reg, args.out, overwrite=args.overwrite, inputs=[target, args.landmarks])
    data = summary(reg, paths)
    if args.json:
        print(summary_json(data))
    else:
        print(f"registered {template.name} to {target}: surface error {data['surface_error_mm']:.3f} mm in "
              f"{data['seconds']:.1f} s; wrote {args.out}")
    return 0


def _batch(args, source: Path) -> int:
    from pchands_warp.registration.batch import RAY_LOCAL_CPUS_DEFAULT, register_frames
    from pchands_warp.registration.outputs import summary_json

    if args.landmarks:
        raise InputError("--landmarks: with several frames, put each frame's landmarks beside it as "
                         "<frame stem>.landmarks.npy")
    use_ray = args.ray is not None
    report = register_frames(source, args.template, args.out, sequence=args.sequence, use_ray=use_ray,
                             ray_address=None if args.ray in (None, RAY_LOCAL) else args.ray, retries=args.retries,
                             steps_scale=args.steps_scale, device=args.device,
                             num_cpus=args.ray_cpus or RAY_LOCAL_CPUS_DEFAULT, gpus_per_task=args.gpus_per_task)
    data = report.as_dict()
    if args.json:
        print(summary_json(data))
    else:
        print(f"{data['frames']} frames: {len(report.registered)} registered, {len(report.skipped)} already done, "
              f"{len(report.failed)} failed ({data['seconds']:.1f} s); results in {args.out}")
    for name, error in report.failed.items():
        print(f"pchands register: frame {name} failed: {error}", file=sys.stderr)
    return 1 if report.failed else 0


def add_commands(sub) -> None:
    p = sub.add_parser("register", help="register a hand template to a scan (Shen et al. 2026, PCHands capture), or "
                       "to every frame of a capture")
    p.add_argument("target", help="a scan (.ply/.obj/.stl mesh or cloud, .npy [N, 3] or [N, 6]), or a folder of "
                   "frames / a .txt sequence file (one frame path a line)")
    p.add_argument("--template", default="human_hand_right", help="a bundled template or manipulator name, or a "
                   "template stage / manipulator file (default human_hand_right)")
    p.add_argument("--out", required=True, help="output folder (one subfolder per frame for several frames)")
    p.add_argument("--landmarks", help="landmarks .npy [22, 3] in the anchor order (NaN rows: not given)")
    p.add_argument("--sequence", action="store_true", help="frames in order, each warm-started from the last")
    p.add_argument("--ray", nargs="?", const=RAY_LOCAL, metavar="ADDRESS", help="run frames as Ray tasks: a local "
                   "Ray, or the cluster at ADDRESS (e.g. auto, ray://host:10001)")
    p.add_argument("--ray-cpus", type=non_negative_int, default=0, help="CPUs of a local Ray (default: all)")
    p.add_argument("--gpus-per-task", type=float, default=0.0, help="GPU share of each Ray task (default 0: CPU)")
    p.add_argument("--retries", type=non_negative_int, default=2, help="retries of a failing frame (default 2)")
    p.add_argument("--steps-scale", type=_positive_float, default=1.0, help="scale every stage's Adam steps")
    p.add_argument("--threads", type=int, default=1, help="torch threads of this process (default 1)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_register)
