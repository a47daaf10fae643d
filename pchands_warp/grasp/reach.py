"""Can a manipulator take an object at all: the object's narrowest width against the hand's widest opening.

The opening is the largest thumb-tip to fingertip distance over the wide-open configuration and a uniform sample
of the joint space (a gripper's stroke between its pads; a hand's span around an object it encloses); the width is
the smallest width of the convex hull of the object's collision parts (``GraspObject.narrowest_width``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.grasp.scripted import opening_configuration
from pchands_warp.grasp.target import GraspObject
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS, THUMB_TIP
from pchands_warp.model.manipulator import Manipulator

FIT_MARGIN = 0.004  # m of clearance the opening needs beyond the object's width
OPENING_SAMPLES = 2000


@dataclass
class Fit:
    fits: bool
    opening: float  # m
    width: float  # m
    reason: str  # why not ("" when it fits)


def widest_opening(m: Manipulator, samples: int = OPENING_SAMPLES, seed: int = 0) -> float:
    """The largest thumb-tip to fingertip distance (m) over the wide-open configuration and ``samples`` uniform
    configurations."""
    q = np.concatenate([opening_configuration(m)[None], m.sample(samples, seed=seed)])
    a = fk(m, q.astype(np.float32), device="cpu").anchors.astype(np.float64)
    return float(np.linalg.norm(a[:, list(FINGERTIPS[1:])] - a[:, THUMB_TIP:THUMB_TIP + 1], axis=-1).max())


def fit(m: Manipulator, target: GraspObject) -> Fit:
    """Whether ``target``'s narrowest width plus ``FIT_MARGIN`` is within ``m``'s widest opening."""
    opening, (width, _) = widest_opening(m), target.narrowest_width()
    if width + FIT_MARGIN <= opening:
        return Fit(True, opening, width, "")
    kind = "stroke" if m.n_fingers == 2 else "widest opening"
    return Fit(False, opening, width, f"narrowest width {1e3 * width:.0f} mm > {kind} {1e3 * opening:.0f} mm "
               f"(less {1e3 * FIT_MARGIN:.0f} mm clearance)")
