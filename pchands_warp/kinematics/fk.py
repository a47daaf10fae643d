"""Batched forward kinematics, anchors, keypoints and point Jacobians (kernels in ``kernels/fk.py``)."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_matrix, export, kind_of, to_warp_float
from pchands_warp.core.device import device_of, init_warp, launch_ranges, resolve_device, run_ranges
from pchands_warp.kernels import fk as kernels
from pchands_warp.model.manipulator import JOINT_FIXED, N_ANCHORS, N_KEYPOINTS, Manipulator
from pchands_warp.core.transforms import transform_multiply


@dataclass
class FKResult:
    """FK outputs in the manipulator's root frame, batch first.

    body_pos ``[B, n_bodies, 3]``, body_quat ``[B, n_bodies, 4]`` (x, y, z, w), anchors ``[B, 22, 3]`` and
    keypoints ``[B, 9, 3]`` (None when the manipulator has no anchors). Same array kind as ``q``.
    """

    body_pos: Any
    body_quat: Any
    anchors: Any
    keypoints: Any


@dataclass(eq=False)
class KinematicsModel:
    """The static arrays of one or more manipulators, concatenated and resident on one device."""

    manipulators: tuple[Manipulator, ...]
    device: str
    arrays: dict[str, wp.array]
    max_frames: int
    max_points: int
    max_dof: int

    def inputs(self) -> list[wp.array]:
        a = self.arrays
        return [a[k] for k in ("model_frame_start", "model_point_start", "frame_parent", "frame_origin", "joint_type",
                               "joint_axis", "joint_pivot", "joint_dof", "joint_scale", "joint_offset", "point_frame",
                               "point_offset")]


def model_points(m: Manipulator) -> tuple[np.ndarray, np.ndarray]:
    """The FK point list of a manipulator: 22 anchors then 9 keypoints (empty without anchors)."""
    if not m.has_anchors:
        return np.zeros(0, np.int32), np.zeros((0, 3))
    return np.concatenate([m.anchor_frame, m.keypoint_frame]), np.concatenate([m.anchor_offset, m.keypoint_offset])


def _f32(x, dtype=wp.float32, *, device: str) -> wp.array:
    return wp.array(np.asarray(x, np.float32), dtype=dtype, device=device)


def _i32(x, *, device: str) -> wp.array:
    return wp.array(np.asarray(x, np.int32), dtype=wp.int32, device=device)


@functools.lru_cache(maxsize=64)
def kinematics_model(manipulators: tuple[Manipulator, ...], device: str) -> KinematicsModel:
    """Pack ``manipulators`` for ``device`` (cached: a manipulator is uploaded once per device)."""
    init_warp()
    frames = np.cumsum([0] + [m.n_frames for m in manipulators]).astype(np.int32)
    points = [model_points(m) for m in manipulators]
    point_start = np.cumsum([0] + [len(p[0]) for p in points]).astype(np.int32)
    cat = lambda attr: np.concatenate([getattr(m, attr) for m in manipulators])  # noqa: E731
    origin = np.concatenate([cat("frame_origin_pos"), cat("frame_origin_quat")], axis=1)
    f32 = functools.partial(_f32, device=device)
    i32 = functools.partial(_i32, device=device)
    arrays = {
        "model_frame_start": i32(frames),
        "model_point_start": i32(point_start),
        "frame_parent": i32(cat("frame_parent")),
        "frame_origin": f32(origin, wp.transform),
        "joint_type": i32(cat("joint_type")),
        "joint_axis": f32(cat("joint_axis"), wp.vec3),
        "joint_pivot": f32(cat("joint_pivot"), wp.vec3),
        "joint_dof": i32(cat("joint_dof")),
        "joint_scale": f32(cat("joint_scale")),
        "joint_offset": f32(cat("joint_offset")),
        "point_frame": i32(np.concatenate([p[0] for p in points])),
        "point_offset": f32(np.concatenate([p[1] for p in points]).reshape(-1, 3), wp.vec3),
        "body_frame": [i32(m.body_frame) for m in manipulators],
    }
    return KinematicsModel(manipulators, device, arrays, int(max(m.n_frames for m in manipulators)),
                           int(np.diff(point_start).max(initial=0)),
                           int(max(m.dof for m in manipulators)))


@dataclass(eq=False)
class ChainModel:
    """Per-target joint chains of one manipulator for ``forward_kinematics_chains`` (frames, then FK points)."""

    arrays: list[wp.array]
    n_frames: int
    n_targets: int


@functools.lru_cache(maxsize=64)
def chain_model(m: Manipulator, device: str) -> ChainModel:
    """For every target: the moving frames on its root path (top-down) and its constant tail transform.

    A moving frame j contributes ``pre_j * J_j(q)`` with ``pre_j`` the fixed transform from the previous moving
    frame above it to j's joint; a target ends with the fixed transform from its last moving frame to itself.
    """
    identity = (np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    moving = m.joint_type != JOINT_FIXED
    anchor_of = np.full(m.n_frames, -1)  # nearest moving frame at or above f
    tail = [identity] * m.n_frames  # fixed transform from anchor_of[f] (or the root) to f
    pre = [identity] * m.n_frames
    for f in range(m.n_frames):
        parent = m.frame_parent[f]
        up_pos, up_quat = tail[parent] if parent >= 0 else identity
        up_anchor = anchor_of[parent] if parent >= 0 else -1
        step = transform_multiply(up_pos, up_quat, m.frame_origin_pos[f], m.frame_origin_quat[f])
        if moving[f]:
            pre[f], anchor_of[f], tail[f] = step, f, identity
        else:
            anchor_of[f], tail[f] = up_anchor, step
    above = [anchor_of[m.frame_parent[f]] if m.frame_parent[f] >= 0 else -1 for f in range(m.n_frames)]
    point_frame, point_offset = model_points(m)
    targets = [(f, np.zeros(3)) for f in range(m.n_frames)] + list(zip(point_frame, point_offset))
    starts, chains, tails = [0], [], []
    for f, offset in targets:
        path, j = [], anchor_of[f]
        while j >= 0:
            path.append(j)
            j = above[j]
        chains.extend(reversed(path))
        starts.append(len(chains))
        tails.append(np.concatenate(transform_multiply(*tail[f], np.asarray(offset, float), identity[1])))
    f32 = functools.partial(_f32, device=device)
    i32 = functools.partial(_i32, device=device)
    arrays = [i32(starts), i32(chains if chains else [0]), f32([np.concatenate(p) for p in pre], wp.transform),
              i32(m.joint_type), f32(m.joint_axis, wp.vec3), f32(m.joint_pivot, wp.vec3), i32(m.joint_dof),
              f32(m.joint_scale), f32(m.joint_offset), f32(tails, wp.transform)]
    return ChainModel(arrays, m.n_frames, len(targets))


def launch_fk_chains(model: KinematicsModel, q: wp.array):
    """Forward-only FK of one manipulator with one thread per (configuration, frame or point)."""
    m = model.manipulators[0]
    chains = chain_model(m, model.device)
    batch = q.shape[0]
    frame_pos = wp.empty((batch, m.n_frames), dtype=wp.vec3, device=model.device)
    frame_quat = wp.empty((batch, m.n_frames), dtype=wp.quat, device=model.device)
    points = wp.empty((batch, model.max_points), dtype=wp.vec3, device=model.device)
    if batch:
        wp.launch(kernels.forward_kinematics_chains, dim=(batch, chains.n_targets), inputs=[*chains.arrays, m.n_frames, q],
                  outputs=[frame_pos, frame_quat, points], device=model.device)
    return frame_pos, frame_quat, points


def launch_fk(model: KinematicsModel, segments: Sequence[int], q: wp.array, requires_grad: bool):
    """One launch over all configurations; ``segments[s]`` configurations of model ``s`` in order."""
    batch = q.shape[0]
    # The kernel writes every frame and point of each configuration's own model; gradients need zeroed buffers.
    alloc = functools.partial(wp.zeros if requires_grad else wp.empty, device=model.device, requires_grad=requires_grad)
    frame_pos = alloc((batch, model.max_frames), dtype=wp.vec3)
    frame_quat = alloc((batch, model.max_frames), dtype=wp.quat)
    points = alloc((batch, model.max_points), dtype=wp.vec3)
    bounds = np.cumsum([0, *segments]).astype(np.int32)
    index = wp.array(np.arange(len(segments), dtype=np.int32), dtype=wp.int32, device=model.device)

    def launch(lo: int, hi: int) -> None:
        rows = (lambda a: a) if (lo, hi) == (0, batch) else (lambda a: a[lo:hi] if a.shape[1] else a)
        start = wp.array(np.clip(bounds - lo, 0, hi - lo).astype(np.int32), dtype=wp.int32, device=model.device)
        wp.launch(kernels.forward_kinematics, dim=hi - lo, inputs=[*model.inputs(), start, index, rows(q)],
                  outputs=[rows(frame_pos), rows(frame_quat), rows(points)], device=model.device)

    run_ranges(launch_ranges(model.device, batch, split=not requires_grad), launch)
    return frame_pos, frame_quat, points


def _bodies(model: KinematicsModel, s: int, frame_pos, frame_quat, requires_grad: bool):
    """Body poses from frame poses (a gather only when an MJCF body owns several frames)."""
    m = model.manipulators[s]
    if np.array_equal(m.body_frame, np.arange(m.n_frames)) and m.n_frames == model.max_frames:
        return frame_pos, frame_quat
    batch = frame_pos.shape[0]
    body_pos = wp.zeros((batch, m.n_bodies), dtype=wp.vec3, device=model.device, requires_grad=requires_grad)
    body_quat = wp.zeros((batch, m.n_bodies), dtype=wp.quat, device=model.device, requires_grad=requires_grad)
    if batch:
        wp.launch(kernels.gather_frames, dim=(batch, m.n_bodies), inputs=[model.arrays["body_frame"][s], frame_pos, frame_quat],
                  outputs=[body_pos, body_quat], device=model.device)
    return body_pos, body_quat


def _fk_warp(model: KinematicsModel, q: wp.array, requires_grad: bool) -> tuple[wp.array, wp.array, wp.array | None]:
    """Body poses and the point array (anchors then keypoints; None without anchors) of one manipulator.

    On CUDA without gradients, one thread per output (coalesced writes); else one thread per configuration
    walking the tree once (fewest operations, and differentiable through wp.Tape).
    """
    if requires_grad or not wp.get_device(model.device).is_cuda:
        frame_pos, frame_quat, points = launch_fk(model, [q.shape[0]], q, requires_grad)
    else:
        frame_pos, frame_quat, points = launch_fk_chains(model, q)
    body_pos, body_quat = _bodies(model, 0, frame_pos, frame_quat, requires_grad)
    return body_pos, body_quat, points if model.manipulators[0].has_anchors else None


def split_points(points):
    """(anchors, keypoints) views of an FK point array ``[B, 31, 3]``."""
    if points is None:
        return None, None
    return points[:, :N_ANCHORS], points[:, N_ANCHORS:N_ANCHORS + N_KEYPOINTS]


def fk(manipulator: Manipulator, q, device: str | None = None) -> FKResult:
    """Forward kinematics of ``q [B, dof]`` (numpy, torch or Warp); returns the same kind (see FKResult).

    Differentiable: a Warp ``q`` with ``requires_grad`` records onto the caller's ``wp.Tape``; a torch ``q``
    that requires grad joins the autograd graph. Runs on ``device`` (default: ``q``'s device for torch and
    Warp input, else ``resolve_device()``).
    """
    check_matrix("q", q, manipulator.dof)
    device = device_of(q, device)
    model = kinematics_model((manipulator,), device)
    kind = kind_of(q)
    if kind == "torch" and q.requires_grad:
        from pchands_warp.core.autodiff import tape_apply

        outputs = tape_apply(lambda q_wp: _fk_warp(model, q_wp, True), q)
        return FKResult(outputs[0], outputs[1], *split_points(outputs[2] if len(outputs) == 3 else None))
    body_pos, body_quat, points = _fk_warp(model, to_warp_float("q", q, device), kind == "warp" and q.requires_grad)
    if kind != "warp" and points is not None:
        points = export(points, kind)
    return FKResult(export(body_pos, kind), export(body_quat, kind), *split_points(points))


def fk_many(batches: Sequence[tuple[Manipulator, Any]], device: str | None = None) -> list[FKResult]:
    """FK of several manipulators in one kernel launch: ``[(manipulator, q[B_i, dof_i]), …]`` → one FKResult each.

    Arrays in and out are numpy. This is how the PCHands data set (16+ manipulators × 10,000) is computed.
    """
    device = resolve_device(device)
    manipulators = tuple(m for m, _ in batches)
    model = kinematics_model(manipulators, device)
    qs = []
    for i, (m, q) in enumerate(batches):
        check_matrix(f"batches[{i}] q ({m.name})", q, m.dof)
        padded = np.zeros((len(q), model.max_dof), np.float32)
        padded[:, : m.dof] = q
        qs.append(padded)
    q_all = to_warp_float("q", np.concatenate(qs) if qs else np.zeros((0, model.max_dof)), device)
    frame_pos, frame_quat, points = (x.numpy() for x in launch_fk(model, [len(q) for q in qs], q_all, False))
    results, row = [], 0
    for m, q in zip(manipulators, qs):
        rows = slice(row, row + len(q))
        row += len(q)
        body = slice(0, m.n_frames) if np.array_equal(m.body_frame, np.arange(m.n_frames)) else m.body_frame
        anchors = points[rows, :N_ANCHORS].copy() if m.has_anchors else None
        keypoints = points[rows, N_ANCHORS:N_ANCHORS + N_KEYPOINTS].copy() if m.has_anchors else None
        results.append(FKResult(frame_pos[rows, body].copy(), frame_quat[rows, body].copy(), anchors, keypoints))
    return results


def point_set(manipulator: Manipulator, points: str) -> tuple[np.ndarray, np.ndarray]:
    """(frame, offset) arrays of a named point set: "anchors", "keypoints" or "bodies"."""
    if points == "bodies":
        return manipulator.body_frame, np.zeros((manipulator.n_bodies, 3))
    if points in ("anchors", "keypoints"):
        if not manipulator.has_anchors:
            raise ValueError(f"manipulator '{manipulator.name}' has no anchors, so no {points}")
        if points == "anchors":
            return manipulator.anchor_frame, manipulator.anchor_offset
        return manipulator.keypoint_frame, manipulator.keypoint_offset
    raise ValueError(f"points must be 'anchors', 'keypoints' or 'bodies', got '{points}'")


def jacobian(manipulator: Manipulator, q, points: str = "anchors", device: str | None = None):
    """Jacobian ``[B, n_points, 3, dof]`` of a point set (see ``point_set``) w.r.t. ``q [B, dof]``; same kind as q."""
    check_matrix("q", q, manipulator.dof)
    device = device_of(q, device)
    model = kinematics_model((manipulator,), device)
    kind = kind_of(q)
    frame, offset = point_set(manipulator, points)
    q_wp = to_warp_float("q", q, device)
    frame_pos, frame_quat, _ = launch_fk(model, [q_wp.shape[0]], q_wp, False)
    jac = wp.zeros((q_wp.shape[0] * len(frame) * 3, manipulator.dof), dtype=wp.float32, device=device)
    if q_wp.shape[0] and manipulator.dof:
        a = model.arrays
        n = manipulator.n_frames
        wp.launch(kernels.point_jacobian, dim=(q_wp.shape[0], len(frame)),
                  inputs=[a["frame_parent"][:n], a["joint_type"][:n], a["joint_axis"][:n], a["joint_pivot"][:n],
                          a["joint_dof"][:n], a["joint_scale"][:n],
                          wp.array(np.asarray(frame, np.int32), dtype=wp.int32, device=device),
                          wp.array(np.asarray(offset, np.float32), dtype=wp.vec3, device=device), frame_pos, frame_quat],
                  outputs=[jac], device=device)
    return export(jac.reshape((q_wp.shape[0], len(frame), 3, manipulator.dof)), kind)
