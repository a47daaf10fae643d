"""`pchands profile register`: seconds per frame of a full registration (pre-alignment, multi-start pose,
offsets) and of a warm-started sequence frame, on synthetic ground truth, against the baseline of the same
problem with the pose stage alone (rigid links, no offsets) timed in the same run; with the accuracy reached."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator

import numpy as np

from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.profiling.options import RegisterProfile
from pchands_warp.registration.register import DEFAULT_STAGES, SEQUENCE_STAGES, register, with_stages
from pchands_warp.registration.stage import load_template
from pchands_warp.registration.synthetic import synthetic_scan

SEQUENCE_MOTION = 0.005  # of each joint's range per frame


def _errors(reg, scan) -> dict:
    from pchands_warp.physics.collision import CollisionMesh

    surface = np.abs(CollisionMesh(reg.vertices, reg.faces, device="cpu").signed_distance(scan.clean))
    out = {"surface_mm": float(1e3 * surface.mean())}
    if reg.template.manipulator.has_anchors:
        out["anchors_mm"] = float(1e3 * np.linalg.norm(reg.anchors() - scan.anchors, axis=1).mean())
    return out


def profile_registration(template: str = RegisterProfile.template, device: str | None = None,
                         points: int = RegisterProfile.points, frames: int = RegisterProfile.frames,
                         partial: bool = True, steps_scale: float = RegisterProfile.steps_scale,
                         seed: int = 0) -> Iterator[dict]:
    """Yields, each as soon as it is measured, the rows "pose only" (the baseline: the first stage of a full
    registration alone), "frame" (a full registration per frame, the mean over ``frames`` synthetic scans) and
    "sequence" (each next frame warm-started from the last); ``x_pose_only`` is each row's seconds over the
    first's."""
    init_warp()
    device = resolve_device(device)
    t = load_template(template)
    stages = with_stages(DEFAULT_STAGES, steps_scale)
    scans = [synthetic_scan(t, seed=seed + k, n_points=points, partial=partial) for k in range(frames)]
    register(t, scans[0].target, stages=with_stages(stages, 0.02), device=device)  # warm-up: kernels loaded
    base = None
    for name, run in (("pose only", lambda s: register(t, s.target, stages=stages[:1], device=device)),
                      ("frame", lambda s: register(t, s.target, stages=stages, device=device))):
        start, results = time.perf_counter(), [run(s) for s in scans]
        errors = [_errors(r, s) for r, s in zip(results, scans)]
        seconds = (time.perf_counter() - start) / frames
        if base is None:  # the pose-only row, the baseline
            base = seconds
        yield {"row": name, "device": device, "points": int(np.mean([len(s.target.points) for s in scans])),
               "seconds": seconds, **{k: float(np.mean([e[k] for e in errors])) for k in errors[0]},
               "x_pose_only": seconds / base}
    # a sequence: joints closing by 0.5 % of their ranges and the base moving 1 mm per frame, each frame
    # warm-started from the last registration
    previous = register(t, scans[0].target, stages=stages, device=device)
    walk = [synthetic_scan(t, seed=seed, n_points=points, partial=partial, frame=k + 1, motion=SEQUENCE_MOTION)
            for k in range(frames)]
    start, errors = time.perf_counter(), []
    for s in walk:
        previous = register(t, s.target, stages=with_stages(SEQUENCE_STAGES, steps_scale), init=previous,
                            device=device)
        errors.append(_errors(previous, s))
    seconds = (time.perf_counter() - start) / frames
    yield {"row": "sequence", "device": device, "points": int(np.mean([len(s.target.points) for s in walk])),
           "seconds": seconds, **{k: float(np.mean([e[k] for e in errors])) for k in errors[0]},
           "x_pose_only": seconds / base}


def format_registration_rows(template: str, rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield f"registration of {template} (seconds per frame; x = against the pose-only baseline)"
    yield f"{'row':<10} {'device':<8} {'points':>7} {'s/frame':>9} {'x':>6} {'surface mm':>11} {'anchors mm':>11}"
    for r in rows:
        yield (f"{r['row']:<10} {r['device']:<8} {r['points']:>7} {r['seconds']:>9.2f} {r['x_pose_only']:>6.2f} "
               f"{r['surface_mm']:>11.3f} {r.get('anchors_mm', float('nan')):>11.2f}")
