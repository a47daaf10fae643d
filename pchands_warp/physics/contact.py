"""Contacts over time: hysteresis labelling of distance tracks (RoboEdit supp. §A.2), point-proximity contact
maps, instantaneous and accumulated (Pokhariya, thesis, §4.4.2), and IoU / F1 against a reference map (§4.5.2)."""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_finite, check_shape, common_kind, export, kind_of, to_warp
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import collision as kernels

CONTACT_THRESHOLD = 0.004  # m (Pokhariya, thesis, §4.5.2)
EXIT_MARGIN = 0.01  # m wider exit threshold (RoboEdit supp. §A.2)
MIN_SEGMENT_FRAMES = 10


def label_contacts(distance, enter, exit_margin: float = EXIT_MARGIN,
                   min_frames: int = MIN_SEGMENT_FRAMES) -> np.ndarray:
    """Active contacts ``[T, K]`` from distances ``[T, K]`` (frames × tracks, e.g. fingertips).

    A track enters contact at distance <= ``enter`` (scalar or ``[K]``), stays in contact until the distance
    exceeds ``enter + exit_margin``, and segments shorter than ``min_frames`` consecutive frames are dropped.
    """
    d = np.asarray(distance, dtype=np.float64)
    if d.ndim != 2:
        raise InputError(f"expected [T, K], got {list(d.shape)}", parameter="distance")
    if np.isnan(d).any():
        raise InputError("contains NaN", parameter="distance")
    enter = np.broadcast_to(np.asarray(enter, dtype=np.float64), (d.shape[1],))
    active = np.zeros(d.shape, dtype=bool)
    state = np.zeros(d.shape[1], dtype=bool)
    for t in range(d.shape[0]):
        state = np.where(state, d[t] <= enter + exit_margin, d[t] <= enter)
        active[t] = state
    for k in range(d.shape[1]):
        edges = np.flatnonzero(np.diff(np.concatenate([[0], active[:, k].astype(int), [0]])))
        for start, stop in zip(edges[::2], edges[1::2]):
            if stop - start < min_frames:
                active[start:stop, k] = False
    return active


def proximity_distance(queries, points, radius: float = CONTACT_THRESHOLD, *, device=None):
    """Distance ``[N]`` from each query point ``[N, 3]`` to the nearest of ``points [M, 3]``, inf beyond
    ``radius`` (Warp hash-grid queries); same kind as ``queries`` (torch and Warp without host copies)."""
    if not radius > 0:
        raise InputError(f"must be positive, got {radius}", parameter="radius")
    device = device_of(queries, device)
    n = check_shape("queries", queries, ("N", 3))[0]
    m = check_shape("points", points, ("M", 3))[0]
    common_kind(queries=queries, points=points)
    for name, x in (("queries", queries), ("points", points)):
        check_finite(name, x)
    kind = kind_of(queries)
    distance = wp.full(n, float("inf"), dtype=wp.float32, device=device)
    if n and m:
        grid = wp.HashGrid(128, 128, 128, device=device)
        points_wp = to_warp("points", points, wp.vec3, device)
        grid.build(points_wp, radius)
        wp.launch(kernels.nearest_within, dim=n, inputs=[grid.id, points_wp, to_warp("queries", queries, wp.vec3,
                                                                                     device),
                  float(radius)], outputs=[distance], device=device)
    return export(distance, kind)


def contact_map(points, other, threshold: float = CONTACT_THRESHOLD, *, device=None):
    """Instantaneous contact map ``[N]`` (bool): points within ``threshold`` of any point of ``other``."""
    return proximity_distance(points, other, threshold, device=device) < threshold


def accumulated_contact(instantaneous) -> np.ndarray:
    """Accumulated contact map ``[N]``: how many frames each point was in contact, the running sum of the
    instantaneous maps ``[T, N]`` (Pokhariya, thesis, §4.4.2); ``> 0`` gives the binary map."""
    maps = np.asarray(instantaneous, dtype=bool)
    if maps.ndim != 2:
        raise InputError(f"expected [T, N], got {list(maps.shape)}", parameter="instantaneous")
    return maps.sum(axis=0)


def iou_f1(predicted, reference) -> tuple[float, float]:
    """IoU and F1 of two binary contact maps of the same shape (1.0 for two empty maps)."""
    p, r = np.asarray(predicted, dtype=bool), np.asarray(reference, dtype=bool)
    if p.shape != r.shape:
        raise InputError(f"expected shape {list(r.shape)} like reference, got {list(p.shape)}",
                         parameter="predicted")
    tp, fp, fn = np.sum(p & r), np.sum(p & ~r), np.sum(~p & r)
    if tp + fp + fn == 0:
        return 1.0, 1.0
    return float(tp / (tp + fp + fn)), float(2 * tp / (2 * tp + fp + fn))


def contact_metrics(predicted_maps, reference_maps) -> dict[str, float]:
    """Mean IoU (mIoU) and mean F1 over pairs of binary contact maps."""
    scores = [iou_f1(p, r) for p, r in zip(predicted_maps, reference_maps, strict=True)]
    if not scores:
        raise InputError("contact_metrics: no maps given")
    return {"miou": float(np.mean([s[0] for s in scores])), "f1": float(np.mean([s[1] for s in scores]))}
