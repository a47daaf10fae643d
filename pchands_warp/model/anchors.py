"""The PCHands anchor schema (Puang et al. 2025): 22 points on every manipulator, and what is measured on them.

Order: thumb 0-3, index 4-7, middle 8-11, ring 12-15, little 16-19 (per finger: three phalanx points, then
the tip), palm 20 (index side) and 21 (little side). Grippers repeat anchors across merged fingers.
"""

from __future__ import annotations

import numpy as np

N_ANCHORS = 22
ANCHOR_NAMES = tuple(f"A_{i:02d}" for i in range(N_ANCHORS))
THUMB_TIP, INDEX_TIP, MIDDLE_TIP, RING_TIP, LITTLE_TIP = 3, 7, 11, 15, 19
FINGERTIPS = (THUMB_TIP, INDEX_TIP, MIDDLE_TIP, RING_TIP, LITTLE_TIP)
FINGER_BASES = (4, 8, 12, 16)  # index, middle, ring, little proximal anchors
PALM = (20, 21)
N_KEYPOINTS = 9  # Zero-shot dexterity report §0.2: the five fingertips and four wrist points
WRIST_AXIS_LENGTH = 0.05  # metres from the wrist origin to each of its three axis keypoints


def _anchor_weights() -> np.ndarray:
    """Puang et al. 2025 (PCHands) weight the thumb and fingertips up and the palm down and give no values; ours: thumb
    +3, fingertips +4 (the thumb tip gets both), palm -0.5 over a base of 1, scaled to mean 1."""
    w = np.ones(N_ANCHORS)
    w[0:THUMB_TIP + 1] += 3.0
    w[list(FINGERTIPS)] += 4.0
    w[list(PALM)] -= 0.5
    w /= w.mean()
    w.setflags(write=False)
    return w


ANCHOR_WEIGHTS = _anchor_weights()


def aperture(anchors):
    """Grip aperture ``[B]`` of anchors ``[B, 22, 3]``: mean distance from the thumb tip to the other fingertips
    (Puang et al. 2025, experiments). Written with operations numpy arrays and torch tensors share, so losses can
    differentiate it."""
    offsets = anchors[:, list(FINGERTIPS[1:])] - anchors[:, THUMB_TIP:THUMB_TIP + 1]
    return ((offsets ** 2).sum(axis=-1) ** 0.5).mean(axis=1)
