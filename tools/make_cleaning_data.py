"""Write the bundled synthetic cleaning data set (stages_usd/primitives/cleaning_synthetic.npz).

    python tools/make_cleaning_data.py [--participants 6] [--seed 1] [--out PATH]

The glove recordings of Pham et al. (cleaning tasks) are not public, so this tool makes a stand-in with the same layout:
the 13 cleaning tasks of the paper (``pchands_warp.primitives.data.TASKS``; the first five are its training library) × 6
participants × 3 segments (one cleaning stroke each), 20 finger joints in the order of
``load_manipulator("human_hand_right").joint_names`` (radians), sampled at 50 Hz. How a segment is made:

1. Seven shared postural directions Dₖ (radians per unit activation, ``DIRECTIONS``): long-finger flexion, thumb
   flexion, radial vs ulnar fingers, MCP vs distal joints (the flat "table-top" finger), index alone, finger
   spread (abduction) and thumb opposition (rotation with CMC). Spread and opposition live mostly in the
   abduction and thumb-rotation joints, which the 15-DOF set drops.
2. A task is a stroke over the phase φ ∈ [0, 1]: per direction a mean activation a₀ and a Fourier series
   aₖ(φ) = a₀ + Σₕ Aₕ sin 2πh(φ + θₕ), h = 1…4, plus a stroke of every joint of its own outside the directions
   (random Fourier coefficients with σ 0.06, 0.045, 0.03, 0.03 rad per harmonic), so that
   q(φ) = q_rest + Σₖ aₖ(φ) Dₖ + own(φ). The five library tasks set a₀, A₁, A₂ and θ by hand
   (``LIBRARY_PATTERNS``: which fingers the paper's task descriptions use) and carry 3rd and 4th harmonics of
   30 % and 20 % of A₁ with random phases; each of the eight held-out tasks is a convex mixture of library strokes
   (a dominant one, weights in ``HELD_OUT``) plus a small pattern and a joint stroke of its own.
3. Participants differ by an overall amplitude factor (log-normal, σ 0.15), a factor per task and direction
   (σ 0.15), a phase shift (σ 0.04 cycles, plus σ 0.02 per task and direction), a posture style along every
   direction (σ 0.05, plus σ 0.04 per task), a posture offset per joint (σ 0.02 rad) and a stroke duration
   (1.3 s × log-normal σ 0.15).
4. Each segment varies its amplitude (σ 0.05), its duration (σ 0.05) and its timing by a monotone warp
   φ(τ) = τ + β sin(2πτ) / 2π, β ~ U(−0.15, 0.15); sensor noise N(0, 0.01 rad) is added to every sample and the
   angles are clipped to the human hand's joint limits.

The spreads were chosen so that the paper's questions have answers of the paper's kind: PCA on the library needs
5 / 7 / 10 components for 80 / 90 / 95 % of the variance at 20 DOF and 3 / 5 / 7 at 15 DOF (the paper: 5 / 7 / 9
and 3 / 5 / 7; generator seeds 2 and 3 give the same counts for 90 %), and the reconstruction error stops
improving near 15 bases. Stored as float16 angles in a compressed ``.npz`` (0.54 MB); float16 keeps
1e-3 rad, a tenth of the sensor noise.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from pchands_warp.io.library import load_manipulator
from pchands_warp.primitives.data import TASKS, CleaningData, default_data_path

RATE_HZ = 50.0
SEGMENTS = 3
HARMONICS = 4
NOISE_RAD = 0.01
OWN_RAD = (0.06, 0.045, 0.03, 0.03)  # each task's own stroke of every joint, per harmonic
OFFSET_RAD = 0.02
STYLE = 0.05  # a participant's posture offset along every direction (activation units)
OVERTONES = (0.3, 0.2)  # 3rd and 4th harmonic of every library stroke, fractions of A1, random phase
FINGERS = ("index", "middle", "ring", "little")


def _fingers(fingers, mcp, pip, dip, sign=1.0) -> dict:
    return {f"{f}_{j}": sign * v for f in fingers for j, v in (("mcp", mcp), ("pip", pip), ("dip", dip))}


DIRECTIONS = {
    "flexion": _fingers(FINGERS, 0.5, 1.0, 0.7),
    "thumb_flexion": {"thumb_cmc": 0.4, "thumb_mcp": 0.8, "thumb_ip": 1.0},
    "radial_ulnar": {**_fingers(("index", "middle"), 0.4, 0.8, 0.6), **_fingers(("ring", "little"), 0.4, 0.8, 0.6,
                                                                                -1.0)},
    "mcp_distal": _fingers(FINGERS, 1.0, -0.5, -0.6),
    "index": {**_fingers(("index",), 0.6, 1.0, 0.7), **_fingers(("middle",), 0.1, 0.2, 0.1)},
    "spread": {"index_abd": -1.0, "middle_abd": -0.3, "ring_abd": 0.5, "little_abd": 1.0},
    "opposition": {"thumb_rot": 1.0, "thumb_cmc": 0.5, "index_abd": -0.2},
}
REST = {**_fingers(FINGERS, 0.2, 0.3, 0.2), "thumb_cmc": 0.3, "thumb_mcp": 0.2, "thumb_ip": 0.2}

# the five library tasks, per direction: (a0, A1, theta, A2)
LIBRARY_PATTERNS = {
    "corner_rotational_thumb": {"flexion": (0.5, 0.08, 0.1, 0.0), "thumb_flexion": (0.3, 0.35, 0.0, 0.05),
                                "opposition": (0.2, 0.3, 0.25, 0.0), "mcp_distal": (0.1, 0.05, 0.0, 0.0),
                                "spread": (0.1, 0.1, 0.6, 0.0)},
    "corner_edge_thumb": {"flexion": (0.6, 0.1, 0.0, 0.0), "thumb_flexion": (0.2, 0.4, 0.0, 0.1),
                          "opposition": (0.3, 0.1, 0.5, 0.0), "spread": (0.1, 0.15, 0.2, 0.0)},
    "obstacle_two_fingers": {"flexion": (0.2, 0.15, 0.0, 0.0), "radial_ulnar": (0.2, 0.3, 0.0, 0.05),
                             "index": (0.0, 0.15, 0.2, 0.0), "mcp_distal": (0.0, 0.2, 0.5, 0.0),
                             "spread": (0.0, 0.1, 0.0, 0.0), "thumb_flexion": (0.3, 0.05, 0.0, 0.0)},
    "obstacle_thumb": {"flexion": (0.7, 0.05, 0.0, 0.0), "thumb_flexion": (0.0, 0.45, 0.0, 0.1),
                       "opposition": (0.4, 0.15, 0.3, 0.0), "radial_ulnar": (-0.1, 0.05, 0.0, 0.0)},
    "sunglasses": {"thumb_flexion": (0.4, 0.25, 0.0, 0.0), "radial_ulnar": (0.3, 0.2, 0.5, 0.0),
                   "index": (0.2, 0.15, 0.5, 0.0), "opposition": (0.5, 0.1, 0.0, 0.0),
                   "spread": (-0.2, 0.1, 0.25, 0.0), "mcp_distal": (0.0, 0.1, 0.0, 0.0)},
}
# the eight held-out tasks: a convex mixture of library strokes, plus a pattern of their own (as above)
HELD_OUT = {
    "bowl": ({"obstacle_two_fingers": 0.8, "sunglasses": 0.2}, {"flexion": (0.1, 0.15, 0.0, 0.0)}),
    "curved_bottle": ({"sunglasses": 0.3, "corner_edge_thumb": 0.7}, {"flexion": (0.2, 0.15, 0.3, 0.0)}),
    "dusting": ({"obstacle_two_fingers": 0.6, "corner_rotational_thumb": 0.4}, {"spread": (0.1, 0.15, 0.0, 0.0)}),
    "table_edge": ({"obstacle_two_fingers": 0.8, "corner_edge_thumb": 0.2}, {"mcp_distal": (0.1, 0.1, 0.0, 0.0)}),
    "obstacle_one_finger": ({"obstacle_two_fingers": 0.9, "sunglasses": 0.1}, {"index": (0.1, 0.15, 0.0, 0.0)}),
    "obstacle_full_hand": ({"obstacle_thumb": 0.7, "obstacle_two_fingers": 0.3}, {"flexion": (0.0, 0.1, 0.0, 0.0)}),
    "corner_four_fingers_rotational": ({"corner_rotational_thumb": 0.8, "obstacle_two_fingers": 0.2},
                                       {"mcp_distal": (0.0, 0.1, 0.25, 0.0)}),
    "corner_two_fingers_rotational": ({"corner_rotational_thumb": 0.6, "obstacle_two_fingers": 0.4},
                                      {"radial_ulnar": (0.0, 0.1, 0.25, 0.0)}),
}


def _vector(names: list[str], loads: dict) -> np.ndarray:
    return np.array([loads.get(n, 0.0) for n in names])


def _fourier(pattern: dict) -> tuple[np.ndarray, np.ndarray]:
    """Mean [K] and sin/cos coefficients [K, H, 2] of a direction pattern (a0, A1, theta, A2)."""
    mean, coef = np.zeros(len(DIRECTIONS)), np.zeros((len(DIRECTIONS), HARMONICS, 2))
    for k, name in enumerate(DIRECTIONS):
        a0, a1, theta, a2 = pattern.get(name, (0.0, 0.0, 0.0, 0.0))
        mean[k] = a0
        for h, amp in ((1, a1), (2, a2)):  # A sin 2πh(φ + θ) = A cos(2πhθ) sin 2πhφ + A sin(2πhθ) cos 2πhφ
            coef[k, h - 1] = amp * np.cos(2 * np.pi * h * theta), amp * np.sin(2 * np.pi * h * theta)
    return mean, coef


def _templates(n_joints: int, rng) -> dict:
    """Per task: mean activation [K], activation coefficients [K, H, 2], own joint coefficients [d, H, 2]."""
    spread = np.array(OWN_RAD)[None, :, None]
    out = {}
    for task, pattern in LIBRARY_PATTERNS.items():
        mean, coef = _fourier(pattern)
        a1 = np.hypot(coef[:, 0, 0], coef[:, 0, 1])
        for h, share in zip((3, 4), OVERTONES):
            angle = rng.uniform(0.0, 2 * np.pi, len(a1))
            coef[:, h - 1] = (share * a1)[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
        out[task] = (mean, coef, rng.normal(0.0, 1.0, (n_joints, HARMONICS, 2)) * spread)
    for task, (mixture, pattern) in HELD_OUT.items():
        mean, coef = _fourier(pattern)
        own = rng.normal(0.0, 1.0, (n_joints, HARMONICS, 2)) * spread
        for parent, c in mixture.items():
            mean, coef, own = mean + c * out[parent][0], coef + c * out[parent][1], own + c * out[parent][2]
        out[task] = (mean, coef, own)
    return out


def _series(coef: np.ndarray, phi: np.ndarray, shift) -> np.ndarray:
    """Σₕ a sin 2πh(φ + δ) + b cos 2πh(φ + δ): ``[T, n]`` for coefficients ``[n, H, 2]`` and shifts ``[n]``."""
    h = np.arange(1, HARMONICS + 1)
    angle = 2 * np.pi * h * (phi[:, None, None] + np.asarray(shift)[None, :, None])  # [T, n, H]
    return (coef[None, :, :, 0] * np.sin(angle) + coef[None, :, :, 1] * np.cos(angle)).sum(-1)


def generate(participants: int = 6, seed: int = 1) -> CleaningData:
    """The synthetic data set of the module docstring."""
    hand = load_manipulator("human_hand_right")
    names = list(hand.joint_names)
    dirs = np.stack([_vector(names, DIRECTIONS[k]) for k in DIRECTIONS])  # [K, 20]
    rest = _vector(names, REST)
    rng = np.random.default_rng(seed)
    templates = _templates(len(names), rng)
    task, who, segment, times, qs = [], [], [], [], []
    for p in range(participants):
        overall = np.exp(rng.normal(0.0, 0.15))
        shift = rng.normal(0.0, 0.04)
        offset = rng.normal(0.0, OFFSET_RAD, len(names))
        style = rng.normal(0.0, STYLE, len(dirs))
        duration = 1.3 * np.exp(rng.normal(0.0, 0.15))
        for name in TASKS:
            mean, coef, own = templates[name]
            a0 = mean + style + rng.normal(0.0, 0.04, len(dirs))
            amp = overall * np.exp(rng.normal(0.0, 0.15, len(dirs)))
            delta = shift + rng.normal(0.0, 0.02, len(dirs))
            for s in range(SEGMENTS):
                seconds = duration * np.exp(rng.normal(0.0, 0.05))
                t = np.arange(int(round(seconds * RATE_HZ)) + 1) / RATE_HZ
                tau = t / t[-1]
                phi = tau + rng.uniform(-0.15, 0.15) * np.sin(2 * np.pi * tau) / (2 * np.pi)
                gain = amp * np.exp(rng.normal(0.0, 0.05))
                a = a0 + gain * _series(coef, phi, delta)  # [T, K]
                q = rest + offset + a @ dirs + overall * _series(own, phi, np.full(len(names), shift)) + \
                    rng.normal(0.0, NOISE_RAD, (len(t), len(names)))
                task.append(name)
                who.append(f"p{p + 1:02d}")
                segment.append(s + 1)
                times.append(t)
                qs.append(np.clip(q, hand.lower, hand.upper))
    return CleaningData(names, task, who, np.array(segment), times, qs, "synthetic")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=6)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--out", type=Path, default=default_data_path())
    args = parser.parse_args(argv)
    data = generate(args.participants, args.seed)
    path = data.save(args.out, dtype=np.float16)
    print(f"{len(data)} segments ({len(data.tasks)} tasks x {args.participants} participants x {SEGMENTS}), "
          f"{len(data.joint_names)} joints -> {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
