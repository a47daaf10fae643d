"""Registration accuracy on synthetic ground truth (Shen et al. 2026, volumetric registration) and each regulariser's
effect.

    python tools/bench_registration.py accuracy --seeds 0 1 2 3 [--full] [--points 8000]
    python tools/bench_registration.py ablation --seed 1 [--points 8000]
    python tools/bench_registration.py robot --template allegro_hand_right --seeds 0 1 2 3 [--points 4000]

accuracy: per seed, the mean distance of the noise-free scan samples to the result (seen surface), the mean
distance of the result's vertices to the true surface (all of it, seen or not), and the anchor error.
ablation: the same with each regulariser's weight set to 0, plus mesh quality of the offset volume: the
smallest tet volume ratio (deformed / rest), the share of inverted tets and the RMS edge-length strain.
robot: partial scans of a robot hand closed over up to 60 % of each joint's range (the tests' setting, half the
steps): the median and largest error of the joints whose links the scan sees, and the base rotation error.
"""

import argparse
import sys
from dataclasses import replace

import numpy as np
import torch

from pchands_warp.physics.collision import CollisionMesh
from pchands_warp.registration.register import DEFAULT_STAGES, Weights, register, with_stages
from pchands_warp.registration.stage import load_template
from pchands_warp.registration.synthetic import synthetic_scan, visible_joints

REGULARISERS = ("arap_volume", "neo_hookean", "arap_surface", "laplacian", "offset_norm", "self_penetration",
                "pose_prior")


def quality(template, offsets) -> dict:
    x = template.nodes + offsets
    tets = template.tets

    def volume(p):
        return np.linalg.det(np.stack([p[tets[:, k]] - p[tets[:, 0]] for k in (1, 2, 3)], -1)) / 6

    ratio = volume(x) / volume(template.nodes)
    edges = np.unique(np.sort(np.concatenate([tets[:, [a, b]] for a in range(4) for b in range(a + 1, 4)]), 1), axis=0)
    rest = np.linalg.norm(template.nodes[edges[:, 0]] - template.nodes[edges[:, 1]], axis=1)
    now = np.linalg.norm(x[edges[:, 0]] - x[edges[:, 1]], axis=1)
    return {"min_volume_ratio": float(ratio.min()), "inverted_pct": float(100 * (ratio <= 0).mean()),
            "edge_strain_rms_pct": float(100 * np.sqrt(np.mean((now / rest - 1) ** 2)))}


def evaluate(template, scan, weights=None) -> dict:
    reg = register(template, scan.target, weights=weights, device="cpu")
    seen = np.abs(CollisionMesh(reg.vertices, reg.faces).signed_distance(scan.clean)).mean()
    everywhere = np.abs(CollisionMesh(scan.vertices, scan.faces).signed_distance(reg.vertices)).mean()
    anchors = np.linalg.norm(reg.anchors() - scan.anchors, axis=1).mean()
    return {"seen_mm": 1e3 * seen, "all_mm": 1e3 * everywhere, "anchors_mm": 1e3 * anchors,
            "target_mm": reg.surface_error_mm, "seconds": reg.seconds, **quality(template, reg.offsets)}


def robot_row(template, scan) -> dict:
    reg = register(template, scan.target, stages=with_stages(DEFAULT_STAGES, 0.5), device="cpu")
    visible = visible_joints(template, scan)
    errors = np.degrees(np.abs(reg.q - scan.q))[visible]
    cos = (np.trace(reg.rotation.T @ scan.rotation) - 1) / 2
    return {"visible": len(visible), "median_deg": float(np.median(errors)), "max_deg": float(errors.max()),
            "rotation_deg": float(np.degrees(np.arccos(np.clip(cos, -1, 1)))), "target_mm": reg.surface_error_mm,
            "seconds": reg.seconds}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("mode", choices=("accuracy", "ablation", "robot"))
    parser.add_argument("--template", default="allegro_hand_right", help="robot mode: the manipulator")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--full", action="store_true", help="full scans (default: one side)")
    parser.add_argument("--points", type=int, help="surface samples before the view cut (8000; robot: 4000)")
    parser.add_argument("--only", nargs="+", choices=REGULARISERS, help="ablate only these")
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.mode == "robot":
        template = load_template(args.template)
        for seed in args.seeds:
            scan = synthetic_scan(template, seed=seed, n_points=args.points or 4000, partial=True, flexion=0.6)
            print(f"{args.template} seed {seed}: " + " ".join(f"{k} {v:.3f}" for k, v in
                                                              robot_row(template, scan).items()), flush=True)
        return 0
    template = load_template("human_hand_right")
    args.points = args.points or 8000
    if args.mode == "accuracy":
        for seed in args.seeds:
            scan = synthetic_scan(template, seed=seed, n_points=args.points, partial=not args.full)
            row = evaluate(template, scan)
            print(f"seed {seed} {'full' if args.full else 'partial'} points {len(scan.target.points)}: " +
                  " ".join(f"{k} {v:.3f}" for k, v in row.items()), flush=True)
        return 0
    scan = synthetic_scan(template, seed=args.seed, n_points=args.points, partial=not args.full)
    for name in ("none", *(args.only or REGULARISERS)):
        weights = Weights() if name == "none" else replace(Weights(), **{name: 0.0})
        row = evaluate(template, scan, weights)
        print(f"without {name}: " + " ".join(f"{k} {v:.3f}" for k, v in row.items()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
