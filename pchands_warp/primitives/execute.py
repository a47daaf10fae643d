"""The wipe task driven by a cleaning primitive (Pham et al. (cleaning tasks) §4.3): decoded ProMP trajectories replayed
on a hand.

One ProMP cycle (phase 0 → 1 over the task's mean stroke duration, times the time scaling) is one wipe stroke out
and back; the wipe runs two. The calibration is the per-joint offset and gain of Pham et al. (cleaning tasks) §3.1,
retargeted:

    q_hand(φ) = q_open + g · R (q(φ) − q̄)

with q̄ the time mean of the task's nominal mean trajectory (so the nominal stroke is centred on the wipe's open,
pressed hand), R the joint-to-joint map of ``retarget.py``, g the gain (``GAIN``; at 1 the human strokes lift the
Shadow fingertips off the table, see the README) and the result clipped to the hand's limits. A conditioned
variant keeps the nominal q̄, so a via point that flexes a finger further presses that fingertip harder.

World 0 replays the (conditioned) mean; with ``samples`` > 0, worlds 1 … samples replay draws from the
(conditioned) ProMP, and the spread of the per-world metrics is the repeatability.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.grasp.scripted import open_configuration
from pchands_warp.io.library import load_manipulator
from pchands_warp.primitives.model import PrimitiveModel
from pchands_warp.primitives.options import WipeReplayOptions
from pchands_warp.primitives.retarget import retarget_matrix
from pchands_warp.tasks.wipe import WIPE_STROKES, wipe

GAIN = WipeReplayOptions.gain
CYCLE_SAMPLES = 51  # phases per stroke cycle handed to the wipe planner


def parse_via(spec: str) -> tuple[float, str, float]:
    """``PHASE:JOINT=VALUE`` (phase in [0, 1], joint name, radians) -> (phase, joint, value)."""
    try:
        phase, rest = spec.split(":", 1)
        joint, value = rest.split("=", 1)
        return float(phase), joint.strip(), float(value)
    except ValueError:
        raise InputError(f"{spec}: expected PHASE:JOINT=VALUE, e.g. 0.5:index_mcp=0.9", parameter="via") from None


def finger_cycle(model: PrimitiveModel, task: str, hand: str = WipeReplayOptions.hand, via=(),
                 via_std: float = WipeReplayOptions.via_std, time_scale: float = WipeReplayOptions.time_scale,
                 samples: int = WipeReplayOptions.samples, seed: int = WipeReplayOptions.seed, gain: float = GAIN,
                 n: int = CYCLE_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """times ``[n]`` (s, one cycle) and hand targets ``[1 + samples, n, dof]``: the (conditioned) mean, then draws."""
    m = load_manipulator(hand)
    nominal = model.promp(task).time_scaled(time_scale)
    promp = model.condition_joints(nominal, list(via), via_std)
    reference = model.joints(nominal.mean(n)).mean(axis=0)  # q̄ [d]
    scores = promp.mean(n)[None]
    if samples:
        scores = np.concatenate([scores, promp.sample(samples, n, seed=seed)])
    r = retarget_matrix(m, model.joint_names)
    q = open_configuration(m) + gain * (model.joints(scores) - reference) @ r.T
    return np.linspace(0.0, promp.duration, n), np.clip(q, m.lower, m.upper)


def replay(model: PrimitiveModel, task: str, hand: str = WipeReplayOptions.hand, via=(),
           via_std: float = WipeReplayOptions.via_std, time_scale: float = WipeReplayOptions.time_scale,
           samples: int = WipeReplayOptions.samples, seed: int = WipeReplayOptions.seed, gain: float = GAIN, out=None,
           overwrite: bool = False, device=None, progress: bool = False) -> dict:
    """Run the wipe task on ``hand`` with the primitive of ``task`` (see the module docstring); the wipe result's
    JSON (``TaskResult.to_json``) with the cycle duration. ``out``: also write the simulation record (``out.npz``,
    ``out.usda``)."""
    times, q = finger_cycle(model, task, hand, via, via_std, time_scale, samples, seed, gain)
    result = wipe(hand, worlds=len(q), seed=seed, device=device, progress=progress, out=Path(out) if out else None,
                  overwrite=overwrite, fingers=(times, q if len(q) > 1 else q[0]))
    return {**result.to_json(), "primitive": task, "cycle_s": float(times[-1]), "gain": gain, "time_scale": time_scale,
            "via": [list(v) for v in via], "samples": samples}


def force_at_phases(record, fingertips, cycle_s: float, phases, window: float = 0.05) -> dict:
    """Mean normal force (N) on each fingertip of world 0 within ``window`` of each phase of the stroke cycles:
    ``{phase: {fingertip: N}}``, read from a wipe record (``.npz``)."""
    with np.load(record) as r:
        labels = [str(x).rsplit("/", 1)[1] for x in r["link_labels"]]
        time, normal = r["time"], r["contact_force"][:, 0, :, 2]
    start = time[-1] - WIPE_STROKES * cycle_s  # the strokes end the record
    phase_of = np.where(time >= start - 1e-9, ((time - start) / cycle_s) % 1.0, np.nan)
    out = {}
    for phase in phases:
        near = np.abs((phase_of - phase + 0.5) % 1.0 - 0.5) <= window
        out[float(phase)] = {tip: float(normal[near, labels.index(tip)].mean()) for tip in fingertips}
    return out
