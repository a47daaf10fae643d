"""The capture tables of the README: the near-field regulariser on and off, and 20 -> 10 -> 6 training views, on
a synthetic rig of the human hand (4 held-out views), printed as markdown.

    # this project's CPU setting (the bundled 128-px rig)
    python tools/bench_capture.py --device cpu
    # the paper's setting on a GPU (a 512-px rig is synthesised first)
    python tools/bench_capture.py --device cuda:0 --size 512 --voxels 64 128 256 --iterations 1000 1500 2500 \
        --rays 16384 --out out/bench_capture_gpu
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pchands_warp.capture.fit import FitConfig, Stage
from pchands_warp.capture.reconstruct import reconstruct, write_reconstruction
from pchands_warp.capture.synth import manipulator_source, relaxed_pose, synthesize
from pchands_warp.io.library import load_manipulator
from pchands_warp.profiling.capture import default_rig

ROWS = (("20 views, near-field on", 20, True), ("20 views, near-field off", 20, False),
        ("10 views, near-field on", 10, True), ("6 views, near-field on", 6, True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default=None)
    parser.add_argument("--size", type=int, default=128, help="image size; 128 uses the bundled rig")
    parser.add_argument("--voxels", type=int, nargs="+")
    parser.add_argument("--iterations", type=int, nargs="+")
    parser.add_argument("--rays", type=int, default=4096)
    parser.add_argument("--out", default="out/bench_capture")
    args = parser.parse_args()
    out = Path(args.out)
    defaults = FitConfig()
    voxels = args.voxels or [s.voxels for s in defaults.stages]
    iterations = args.iterations or [s.iterations for s in defaults.stages]
    stages = tuple(Stage(v, k) for v, k in zip(voxels, iterations, strict=True))
    rig = default_rig()
    if args.size != 128:
        m = load_manipulator("human_hand_right")
        rig = synthesize(manipulator_source(m), relaxed_pose(m), out / "rig", views=20, held_out=4, size=args.size,
                         overwrite=True, device=args.device, progress=True)
    results = []
    for name, views, near in ROWS:
        config = FitConfig(stages=stages, rays=args.rays, near_weight=defaults.near_weight if near else 0.0)
        result = reconstruct(rig, config, views=views, device=args.device, progress=True)
        write_reconstruction(result, out / name.replace(" ", "_").replace(",", ""), overwrite=True)
        results.append((name, result.metrics))
        print(name, json.dumps(result.metrics))
    print("\n| run | PSNR (dB) | SSIM | PSNR on the hand (dB) | stray opacity | floater faces | components | "
          "Chamfer (mm) | seconds |\n|---|---|---|---|---|---|---|---|---|")
    for name, m in results:
        print(f"| {name} | {m['psnr']:.2f} | {m['ssim']:.3f} | {m['psnr_hand']:.2f} | {m['stray_opacity']:.3f} | "
              f"{100 * m['floater_faces']:.1f} % | {m['components']} | {m['chamfer_mm']:.2f} | {m['seconds']:.0f} |")


if __name__ == "__main__":
    main()
