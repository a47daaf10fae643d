"""The capture tables of the README: the near-field regulariser on and off, and 20 -> 10 -> 6 training views, with
the rig's clean plates and with a learned backdrop, on a synthetic rig of the human hand (4 held-out views),
printed as markdown; then a rig of the registration template's own skin, reconstructed and registered, the
registered surface scored against the true one.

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

import numpy as np
import trimesh

from pchands_warp.capture import metrics
from pchands_warp.capture.options import FitConfig, Stage
from pchands_warp.capture.reconstruct import reconstruct, registration_input, write_reconstruction
from pchands_warp.capture.rig import load_rig
from pchands_warp.capture.synth import manipulator_source, relaxed_pose, synthesize, template_source
from pchands_warp.io.library import load_manipulator
from pchands_warp.profiling.capture import default_rig
from pchands_warp.registration import load_template, register

ROWS = (("20 views, clean plates", 20, True, True),  # (name, training views, near-field on, clean plates)
        ("20 views, clean plates, near-field off", 20, False, True),
        ("10 views, clean plates", 10, True, True), ("6 views, clean plates", 6, True, True),
        ("20 views, learned backdrop", 20, True, False),
        ("20 views, learned backdrop, near-field off", 20, False, False),
        ("10 views, learned backdrop", 10, True, False), ("6 views, learned backdrop", 6, True, False))


def _mm(value) -> str:
    return "no surface" if value is None else f"{value:.2f}"


def template_registration(config: FitConfig, size: int, out: Path, device) -> str:
    """Capture the human template's skin at the relaxed pose (20 + 4 views), reconstruct it, register the template
    to the mesh, and score the registered surface against the true one (Shen et al. 2026: capture, then
    registration)."""
    template = load_template("human_hand_right")
    q = relaxed_pose(template.manipulator)
    rig = synthesize(template_source(template), q, out / "template_rig", views=20, held_out=4, size=size,
                     overwrite=True, device=device, progress=True)
    result = reconstruct(rig, config, device=device, progress=True)
    reg = register(template, registration_input(result), device=device, progress=True)
    registered = trimesh.Trimesh(reg.vertices, reg.faces, process=False)
    surface = 1e3 * metrics.chamfer_distance(registered, load_rig(rig).true_surface())
    joints = np.degrees(np.abs(reg.q - q))
    m = result.metrics
    return (f"template rig: reconstruction PSNR {m['psnr']:.2f} dB, SSIM {m['ssim']:.3f}, Chamfer "
            f"{_mm(m['chamfer_mm'])} mm ({m['seconds']:.0f} s); registered: mesh -> template "
            f"{reg.surface_error_mm:.2f} mm, registered <-> true surface Chamfer {surface:.2f} mm, joint error "
            f"median {np.median(joints):.1f} deg, max {joints.max():.1f} deg ({reg.seconds:.0f} s)")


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
    for name, views, near, plates in ROWS:
        config = FitConfig(stages=stages, rays=args.rays, near_weight=defaults.near_weight if near else 0.0)
        result = reconstruct(rig, config, views=views, device=args.device, progress=True, clean_plates=plates)
        write_reconstruction(result, out / name.replace(" ", "_").replace(",", ""), overwrite=True)
        results.append((name, result.metrics))
        print(name, json.dumps(result.metrics))
    print("\n| run | PSNR (dB) | SSIM | PSNR on the hand (dB) | stray opacity | floater faces | components | "
          "Chamfer (mm) | seconds |\n|---|---|---|---|---|---|---|---|---|")
    for name, m in results:
        print(f"| {name} | {m['psnr']:.2f} | {m['ssim']:.3f} | {m['psnr_hand']:.2f} | {m['stray_opacity']:.3f} | "
              f"{100 * m['floater_faces']:.1f} % | {m['components']} | {_mm(m['chamfer_mm'])} | {m['seconds']:.0f} |")
    print(template_registration(FitConfig(stages=stages, rays=args.rays), args.size, out, args.device))


if __name__ == "__main__":
    main()
