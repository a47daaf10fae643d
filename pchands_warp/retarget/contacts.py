"""Fingertip contacts of a demonstration (RoboEdit supp. §A.2, the valid-contact set C_t): each fingertip's distance ρ
to the object surface per frame, hysteresis labels (``physics.contact.label_contacts``: enter at ρ <= τ, leave at
ρ > τ + 1 cm, segments under 10 frames dropped), the nearest surface point a_{t,k} and a confidence weight
w_{t,k} from the filtered segment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.physics.contact import label_contacts
from pchands_warp.retarget.objects import ObjectGeometry

CONTACT_ENTER = 0.02  # m: τ_k, the low end of RoboEdit's 0.02-0.06 m
RAMP_FRAMES = 5  # frames over which a segment's weight rises from its ends to 1 (ours: RoboEdit gives no form)


@dataclass
class Contacts:
    """``distance [T, 5]`` (ρ, m), ``active [T, 5]`` (labels), ``points [T, 5, 3]`` (a, world), ``weight [T, 5]``."""

    distance: np.ndarray
    active: np.ndarray
    points: np.ndarray
    weight: np.ndarray
    enter: float


def segment_weights(active: np.ndarray, ramp: int = RAMP_FRAMES) -> np.ndarray:
    """``[T, K]`` weights: 0 outside contact, rising linearly over ``ramp`` frames from each end of a segment to 1
    (so the contact term fades in and out instead of switching)."""
    active = np.asarray(active, dtype=bool)
    weight = np.zeros(active.shape)
    for k in range(active.shape[1]):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], active[:, k].astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2]):
            frames = np.arange(start, stop)
            weight[start:stop, k] = np.minimum(1.0, (1 + np.minimum(frames - start, stop - 1 - frames)) / ramp)
    return weight


def surface_distance(obj: ObjectGeometry, tips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(ρ ``[T, K]``, nearest surface points ``[T, K, 3]`` in the world) of world fingertips ``[T, K, 3]``."""
    local = obj.to_local(tips)
    distance, closest = obj.nearest_surface(local.reshape(-1, 3))
    return distance.reshape(tips.shape[:2]), obj.to_world(closest.reshape(tips.shape))


def fingertip_contacts(obj: ObjectGeometry, tips: np.ndarray, enter: float = CONTACT_ENTER) -> Contacts:
    """The contacts of world fingertips ``[T, 5, 3]`` with ``obj`` (module docstring)."""
    distance, points = surface_distance(obj, tips)
    active = label_contacts(distance, enter)
    return Contacts(distance, active, points, segment_weights(active), enter)


def contact_f1(predicted: np.ndarray, reference: np.ndarray) -> float:
    """F1 of contact labels ``[T, K]`` against reference labels (1.0 when neither has a contact)."""
    from pchands_warp.physics.contact import iou_f1

    return iou_f1(predicted, reference)[1]
