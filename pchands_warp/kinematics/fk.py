"""Batched forward kinematics, anchors, keypoints, attached points and point Jacobians (kernels in
``kernels/fk.py``)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import warp as wp

from pchands_warp.core.arrays import as_numbers, check_finite, check_shape, export, kind_of, to_warp
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of, launch_ranges, resolve_device, run_ranges
from pchands_warp.kernels import fk as kernels
from pchands_warp.kinematics.model import (
    KinematicsModel,
    PointSet,
    combined_model,
    kinematics_model,
    two_pass_model,
)
from pchands_warp.model.anchors import N_ANCHORS, N_KEYPOINTS
from pchands_warp.model.manipulator import Manipulator


@dataclass
class FKResult:
    """FK outputs in the manipulator's root frame, batch first.

    body_pos ``[B, n_bodies, 3]``, body_quat ``[B, n_bodies, 4]`` (x, y, z, w), anchors ``[B, 22, 3]`` and
    keypoints ``[B, 9, 3]`` (None when the manipulator has no anchors), points ``[B, P, 3]`` (the ``points=``
    set, else None). Same array kind as ``q``.
    """

    body_pos: Any
    body_quat: Any
    anchors: Any
    keypoints: Any
    points: Any = None


def walk_frames(rec: Recorder, model: KinematicsModel, q: wp.array, segments: Sequence[int] | None = None):
    """Frame poses ``[B, max_frames]`` and model points of every configuration: one thread per configuration
    walking its tree (``segments[s]`` configurations of model ``s`` in order; default: one model). Without a
    tape the CPU launch is split over the cores."""
    batch = q.shape[0]
    frame_pos = rec.alloc((batch, model.max_frames), wp.vec3)
    frame_quat = rec.alloc((batch, model.max_frames), wp.quat)
    points = rec.alloc((batch, model.max_points), wp.vec3)
    if not batch:
        return frame_pos, frame_quat, points
    if segments is None:
        start, index = model.whole_batch
        bounds = None
    else:
        bounds = np.cumsum([0, *segments]).astype(np.int32)
        start = wp.array(bounds, dtype=wp.int32, device=model.device)
        index = wp.array(np.arange(len(segments), dtype=np.int32), dtype=wp.int32, device=model.device)
    if rec.differentiable:
        rec.launch(kernels.forward_kinematics, batch, [*model.inputs(), start, index, q], [frame_pos, frame_quat,
                                                                                           points])
        return frame_pos, frame_quat, points

    def launch(lo: int, hi: int) -> None:
        def rows(a):
            return a if (lo, hi) == (0, batch) or not a.shape[1] else a[lo:hi]

        first = start if bounds is None or lo == 0 else wp.array(np.clip(bounds - lo, 0, hi - lo).astype(np.int32),
                                                       dtype=wp.int32, device=model.device)
        wp.launch(kernels.forward_kinematics, dim=hi - lo, inputs=[*model.inputs(), first, index, rows(q)],
                  outputs=[rows(frame_pos), rows(frame_quat), rows(points)], device=model.device)

    run_ranges(launch_ranges(model.device, batch), launch)
    return frame_pos, frame_quat, points


def two_pass_frames(model: KinematicsModel, q: wp.array):
    """Forward-only FK of one manipulator in two coalesced passes: every moving frame from its root path, then
    the fixed frames and points from their moving frames (README: FK kernels)."""
    passes = two_pass_model(model.manipulators[0], model.device)
    batch = q.shape[0]
    frame_pos = wp.empty((batch, passes.n_frames), dtype=wp.vec3, device=model.device)
    frame_quat = wp.empty((batch, passes.n_frames), dtype=wp.quat, device=model.device)
    points = wp.empty((batch, model.max_points), dtype=wp.vec3, device=model.device)
    if batch and passes.n_moving:
        wp.launch(kernels.forward_kinematics_moving, dim=(batch, passes.n_moving), inputs=[*passes.moving_inputs(), q],
                  outputs=[frame_pos, frame_quat], device=model.device)
    if batch and passes.n_attached:
        wp.launch(kernels.forward_kinematics_attached, dim=(batch, passes.n_attached),
                  inputs=passes.attached_inputs(), outputs=[frame_pos, frame_quat, points], device=model.device)
    return frame_pos, frame_quat, points


def frames(rec: Recorder, model: KinematicsModel, q: wp.array):
    """Frame poses and model points: the two passes on CUDA without gradients (coalesced), else the tree walk
    (fewest operations; its generated adjoint gives the gradients)."""
    if rec.differentiable or not wp.get_device(model.device).is_cuda:
        return walk_frames(rec, model, q)
    return two_pass_frames(model, q)


def body_poses(rec: Recorder, model: KinematicsModel, frame_pos, frame_quat, s: int = 0):
    """Body poses from frame poses (a gather only when an MJCF body owns several frames)."""
    m = model.manipulators[s]
    if np.array_equal(m.body_frame, np.arange(m.n_frames)) and m.n_frames == frame_pos.shape[1]:
        return frame_pos, frame_quat
    batch = frame_pos.shape[0]
    body_pos = rec.alloc((batch, m.n_bodies), wp.vec3, zero=True)
    body_quat = rec.alloc((batch, m.n_bodies), wp.quat, zero=True)
    if batch:
        rec.launch(kernels.gather_frames, (batch, m.n_bodies), [model.body_frame[s], frame_pos, frame_quat],
                   [body_pos, body_quat])
    return body_pos, body_quat


def attach(rec: Recorder, points: PointSet, device: str, frame_pos, frame_quat) -> wp.array:
    """World (root-frame) positions ``[B, P]`` of a point set from frame poses."""
    out = rec.alloc((frame_pos.shape[0], len(points)), wp.vec3)
    if frame_pos.shape[0] and len(points):
        rec.launch(kernels.attached_points, (frame_pos.shape[0], len(points)), [*points.on(device), frame_pos,
                   frame_quat], [out])
    return out


def check_configurations(m: Manipulator, q) -> None:
    """``q`` must be a ``[B, dof]`` array of finite numbers (a list is taken as a numpy array)."""
    check_shape("q", q, ("B", m.dof))
    check_finite("q", q)


def fk(manipulator: Manipulator, q, device: str | None = None, points: PointSet | None = None,
       tape: wp.Tape | None = None) -> FKResult:
    """Forward kinematics of ``q [B, dof]`` (numpy, torch or Warp); returns the same kind (see FKResult).

    ``points`` (a ``PointSet``) are placed with the bodies, e.g. samples of the link surfaces. Differentiable:
    a torch ``q`` that requires grad joins the autograd graph; a Warp ``q`` with ``requires_grad`` records onto
    ``tape``. Runs on ``device`` (default: ``q``'s device for torch and Warp input, else ``resolve_device()``).
    """
    if kind_of(q) == "numpy":
        q = as_numbers("q", q) if not isinstance(q, np.ndarray) else q
    check_configurations(manipulator, q)
    device = device_of(q, device)
    model = kinematics_model(manipulator, device)
    m = manipulator

    def op(rec: Recorder, q_wp: wp.array):
        frame_pos, frame_quat, model_points = frames(rec, model, q_wp)
        outputs = list(body_poses(rec, model, frame_pos, frame_quat))
        if m.has_anchors:
            outputs.append(model_points)
        if points is not None:
            outputs.append(attach(rec, points, device, frame_pos, frame_quat))
        return outputs

    out = list(apply(op, {"q": q}, {"q": wp.float32}, device, tape=tape, check=False))
    body_pos, body_quat = out[0], out[1]
    extra = out.pop() if points is not None else None
    anchors = keypoints = None
    if m.has_anchors:
        model_points = out[2]
        anchors, keypoints = model_points[:, :N_ANCHORS], model_points[:, N_ANCHORS:N_ANCHORS + N_KEYPOINTS]
    return FKResult(body_pos, body_quat, anchors, keypoints, extra)


def fk_many(batches: Sequence[tuple[Manipulator, Any]], device: str | None = None) -> list[FKResult]:
    """FK of several manipulators in one kernel launch: ``[(manipulator, q[B_i, dof_i]), …]`` → one FKResult each.

    Arrays in and out are numpy. This is how the PCHands data set (16+ manipulators × 10,000) is computed.
    """
    if not batches:
        return []
    device = resolve_device(device)
    manipulators = tuple(m for m, _ in batches)
    model = combined_model(manipulators, device)
    qs = []
    for i, (m, q) in enumerate(batches):
        q = np.asarray(q, dtype=np.float64)
        check_shape(f"batches[{i}] q ({m.name})", q, ("B", m.dof))
        check_finite(f"batches[{i}] q ({m.name})", q)
        padded = np.zeros((len(q), model.max_dof), np.float32)
        padded[:, : m.dof] = q
        qs.append(padded)
    q_all = to_warp("q", np.concatenate(qs), wp.float32, device)
    outputs = walk_frames(Recorder(None, device), model, q_all, [len(q) for q in qs])
    frame_pos, frame_quat, points = (x.numpy() for x in outputs)
    results, row = [], 0
    for m, q in zip(manipulators, qs):
        rows = slice(row, row + len(q))
        row += len(q)
        body = slice(0, m.n_frames) if np.array_equal(m.body_frame, np.arange(m.n_frames)) else m.body_frame
        anchors = points[rows, :N_ANCHORS].copy() if m.has_anchors else None
        keypoints = points[rows, N_ANCHORS:N_ANCHORS + N_KEYPOINTS].copy() if m.has_anchors else None
        results.append(FKResult(frame_pos[rows, body].copy(), frame_quat[rows, body].copy(), anchors, keypoints))
    return results


def points_and_jacobian(manipulator: Manipulator, q, points: str | PointSet = "anchors", device: str | None = None):
    """Positions ``[B, n_points, 3]`` and Jacobian ``[B, n_points, 3, dof]`` of a point set ("anchors",
    "keypoints", "bodies" or a ``PointSet``) at ``q [B, dof]``, from one FK pass; same kind as q (not itself
    differentiable)."""
    check_configurations(manipulator, q)
    device = device_of(q, device)
    model = kinematics_model(manipulator, device)
    kind = kind_of(q)
    point_set = points if isinstance(points, PointSet) else PointSet.named(manipulator, points)
    q_wp = to_warp("q", q, wp.float32, device)
    batch, n = q_wp.shape[0], len(point_set)
    rec = Recorder(None, device)
    frame_pos, frame_quat, _ = walk_frames(rec, model, q_wp)
    positions = attach(rec, point_set, device, frame_pos, frame_quat)
    jac = wp.zeros((batch * n * 3, manipulator.dof), dtype=wp.float32, device=device)
    if batch and manipulator.dof and n:
        wp.launch(kernels.point_jacobian, dim=(batch, n),
                  inputs=[*model.joint_arrays(), *point_set.on(device), frame_pos, frame_quat], outputs=[jac],
                  device=device)
    return export(positions, kind), export(jac.reshape((batch, n, 3, manipulator.dof)), kind)


def jacobian(manipulator: Manipulator, q, points: str | PointSet = "anchors", device: str | None = None):
    """Jacobian ``[B, n_points, 3, dof]`` of a point set w.r.t. ``q [B, dof]`` (see ``points_and_jacobian``)."""
    return points_and_jacobian(manipulator, q, points, device)[1]
