"""`pchands retarget MOTION --manipulator M --out DIR`: a human demonstration onto a manipulator (Zero-shot dexterity
report §0.2), refined (RoboEdit supp. §A.2) and replayed in Newton."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args


def cmd_retarget(args) -> int:
    from pchands_warp.io.files import check_output_dir
    from pchands_warp.retarget.motion import load_motion, motion_path, source_hand
    from pchands_warp.retarget.options import RetargetOptions
    from pchands_warp.retarget.pipeline import run
    from pchands_warp.retarget.report import OUTPUTS, write_outputs

    options = from_args(RetargetOptions, args)
    source = motion_path(args.motion)
    check_output_dir(args.out, [source], args.overwrite)
    motion = load_motion(source)
    human, notice = source_hand(motion, args.human, "--human")
    if notice is not None:
        print(f"pchands retarget: {notice}", file=sys.stderr)
    motion = replace(motion, hand=human)  # settled and said here: the library has nothing left to warn about
    result = run(motion, args.manipulator, options.method, human=human,
                 refine_steps=options.steps if args.refine else None, sim=args.sim,
                 contact_enter=args.contact_threshold, grip=args.grip, device=args.device or "cpu",
                 progress=not args.json)
    write_outputs(result, args.out, args.overwrite, [source])
    m = result.metrics
    if args.json:
        print(json.dumps(m, indent=1))
        return 0
    print(f"{m['manipulator']} <- {source.name} ({m['frames']} frames at {m['fps']:g} fps), method {m['method']}")
    for stage in ("kinematic", "refined"):
        if stage in m:
            s = m[stage]
            line = (f"  {stage}: fingertip error {s['fingertip_error_mm']:.1f} mm "
                    f"(max {s['fingertip_error_max_mm']:.1f})")
            if "contact_f1" in s:
                line += f", penetration max {s['penetration_max_mm']:.2f} mm, contact F1 {s['contact_f1']:.2f}"
            print(line + f", jerk {s['jerk_rad_s3']:.0f} rad/s^3")
    if "sim" in m:
        s = m["sim"]
        print(f"  replay ({s['solver']}): {'success' if s['success'] else 'failure'}; object path error max "
              f"{s['path_error_max_mm']:.0f} mm, rise {s['rise_mm']:.0f} of {s['demonstrated_rise_mm']:.0f} mm")
    speed = ", ".join(f"{k} {v:.0f} frames/s" for k, v in m["frames_per_s"].items())
    print(f"  {speed}; wrote {', '.join(str(Path(args.out) / o) for o in OUTPUTS)}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.retarget.contacts import CONTACT_ENTER
    from pchands_warp.retarget.motion import DEMONSTRATION, HUMAN
    from pchands_warp.retarget.options import RetargetOptions
    from pchands_warp.retarget.replay import GRIP

    p = sub.add_parser("retarget", help="a hand motion onto a manipulator: point-space (Zero-shot dexterity report) or "
                       "IK, refined against the object (RoboEdit supp. §A.2), replayed in Newton")
    p.add_argument("motion", help=f"a motion .npz (keypoints or anchors; see pchands_warp.retarget.motion) or a "
                   f"bundled demonstration name (e.g. {DEMONSTRATION})")
    p.add_argument("--manipulator", required=True, help="a bundled manipulator name or a URDF/MJCF/USD file")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_fields(p, RetargetOptions, ["method"])
    p.add_argument("--human", help="the hand that made the motion, whose fingertip clouds stand for the "
                   "demonstrator (the manipulator itself for self-retargeting); default: the motion's 'hand' field, "
                   f"else {HUMAN} with a notice")
    p.add_argument("--refine", action="store_true", help="refine over the whole window (needs the motion's object)")
    add_fields(p, RetargetOptions, ["steps"])
    p.add_argument("--sim", action="store_true", help="replay in Newton with the object and report success")
    p.add_argument("--contact-threshold", type=float, default=CONTACT_ENTER,
                   help="τ: a fingertip enters contact at this distance from the object (m)")
    p.add_argument("--grip", type=float, default=GRIP, help="the replay's grip margin: the fraction of the way "
                   "from the trajectory to the closing configuration for the joints of contacting fingers")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_retarget)
