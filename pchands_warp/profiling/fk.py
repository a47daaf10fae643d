"""`pchands profile fk`: FK throughput per device and batch size, with baselines timed in the same process."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import warp as wp

from pchands_warp.core.autodiff import Recorder
from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.core.timing import best_of
from pchands_warp.core.transforms import quat_from_axis_angle, quat_multiply, quat_rotate
from pchands_warp.kinematics.fk import body_poses, frames, walk_frames
from pchands_warp.kinematics.model import kinematics_model
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.profiling.bandwidth import PEAK_NOTE, bandwidth, copy_bandwidth
from pchands_warp.profiling.options import FKProfile

NUMPY_MAX_BATCH = 100_000  # the numpy baseline is skipped above this (minutes per call)


def numpy_fk(m: Manipulator, q: np.ndarray) -> np.ndarray:
    """Baseline: frame positions ``[B, n_frames, 3]`` by plain numpy, vectorised over the batch."""
    batch = len(q)
    pos = np.zeros((batch, m.n_frames, 3))
    quat = np.zeros((batch, m.n_frames, 4))
    for f in range(m.n_frames):
        lp = np.broadcast_to(m.frame_origin_pos[f], (batch, 3))
        lq = np.broadcast_to(m.frame_origin_quat[f], (batch, 4))
        if m.joint_dof[f] >= 0:
            value = m.joint_scale[f] * q[:, m.joint_dof[f]] + m.joint_offset[f]
            if m.joint_type[f] == 0:
                r = quat_from_axis_angle(m.joint_axis[f], value)
                motion_p = m.joint_pivot[f] - quat_rotate(r, np.broadcast_to(m.joint_pivot[f], (batch, 3)))
            else:
                r = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), (batch, 4))
                motion_p = m.joint_axis[f] * value[:, None]
            lp, lq = lp + quat_rotate(lq, motion_p), quat_multiply(lq, r)
        parent = m.frame_parent[f]
        if parent >= 0:
            lp, lq = pos[:, parent] + quat_rotate(quat[:, parent], lp), quat_multiply(quat[:, parent], lq)
        pos[:, f], quat[:, f] = lp, lq
    return pos


def _pytorch_kinematics(m: Manipulator, device: str):
    """A timed callable factory for pytorch_kinematics on the same tree, or None when it is not installed."""
    try:
        import pytorch_kinematics as pk
        import torch
    except ImportError:
        return None
    from pchands_warp.io.urdf import to_urdf

    torch_device = "cpu" if device == "cpu" else device
    chain = pk.build_chain_from_urdf(to_urdf(m).encode()).to(dtype=torch.float32, device=torch_device)
    names = chain.get_joint_parameter_names()
    frame_of = {name: f for f, name in enumerate(m.frame_joint_name)}
    scale = np.zeros((len(names), m.dof))
    offset = np.zeros(len(names))
    for k, name in enumerate(names):
        f = frame_of[name]
        scale[k, m.joint_dof[f]], offset[k] = m.joint_scale[f], m.joint_offset[f]

    def make(q: np.ndarray):
        th = torch.tensor(q @ scale.T + offset, dtype=torch.float32, device=torch_device)

        def run():
            chain.forward_kinematics(th)
            if torch_device != "cpu":
                torch.cuda.synchronize()

        return run

    return make


def profile_fk(m: Manipulator, batches=FKProfile.batches, device: str | None = None, repeats: int = FKProfile.repeats,
               seed: int = 0,
               baselines: bool = True) -> Iterator[dict]:
    """Time one FK call (bodies, 22 anchors, 9 keypoints, outputs allocated) per batch size; yields one row per
    batch, its baselines timed right after it, as soon as it is measured.

    Uses the kernels ``pw.fk`` picks for the device (tree walk on CPU, two passes on CUDA); on CUDA also times
    the tree walk on the same card (README: FK kernels). torch is first
    imported once the first row of ours is timed, so later rows of ours follow a torch baseline; on a 2-core CPU
    they timed the same as when all of ours ran before any baseline (no competition from torch's idle threads).
    """
    init_warp()
    device = resolve_device(device)
    model = kinematics_model(m, device)
    pk_factory, pk_built = None, False
    peak = copy_bandwidth(device)
    for batch in batches:
        q_np = m.sample(batch, seed=seed)
        q = wp.array(q_np.astype(np.float32), dtype=wp.float32, device=device)

        def run():
            rec = Recorder(None, device)
            body_poses(rec, model, *frames(rec, model, q)[:2])
            wp.synchronize_device(device)

        seconds = best_of(run, repeats)
        moved = batch * fk_bytes_per_configuration(m)
        row = {"device": device, "batch": batch, "seconds": seconds, "configs_per_s": batch / seconds,
               "anchors_per_s": 22 * batch / seconds, **bandwidth(moved, seconds, peak)}
        if wp.get_device(device).is_cuda:  # the tree walk (the CPU path, one thread a configuration) beside it

            def run_walk():
                rec = Recorder(None, device)
                body_poses(rec, model, *walk_frames(rec, model, q)[:2])
                wp.synchronize_device(device)

            row["tree_walk_seconds"] = best_of(run_walk, repeats)
        if baselines:
            if not pk_built:
                pk_factory, pk_built = _pytorch_kinematics(m, device), True
            if batch <= NUMPY_MAX_BATCH:
                row["numpy_seconds"] = best_of(lambda: numpy_fk(m, q_np), repeats)
            if pk_factory is not None and batch <= NUMPY_MAX_BATCH * (10 if device != "cpu" else 1):
                row["pytorch_kinematics_seconds"] = best_of(pk_factory(q_np), repeats)
        yield row


def fk_bytes_per_configuration(m: Manipulator) -> int:
    """The memory one FK configuration must move: q in, frame poses (vec3 + quat) and 31 points out (float32)."""
    return 4 * (m.dof + 7 * m.n_frames + 3 * (31 if m.has_anchors else 0))


def format_rows(name: str, rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield (f"FK of {name}: bodies + 22 anchors + 9 keypoints per configuration (best of repeated launches); "
           f"MB = the outputs and inputs one call must move, GB/s = those over its time; {PEAK_NOTE}")
    yield (f"{'device':>8} {'batch':>9} {'time':>10} {'configs/s':>12} {'anchors/s':>12} {'MB':>8} {'GB/s':>7} "
           f"{'% peak':>6} {'vs numpy':>9} {'vs pytorch_kinematics':>22} {'vs tree walk':>12}")
    for r in rows:
        vs_np = f"{r['numpy_seconds'] / r['seconds']:.1f}x" if "numpy_seconds" in r else "-"
        vs_pk = f"{r['pytorch_kinematics_seconds'] / r['seconds']:.1f}x" if "pytorch_kinematics_seconds" in r else "-"
        vs_walk = f"{r['tree_walk_seconds'] / r['seconds']:.1f}x" if "tree_walk_seconds" in r else "-"
        yield (f"{r['device']:>8} {r['batch']:>9} {r['seconds'] * 1e3:>8.3f}ms {r['configs_per_s']:>12.3g} "
               f"{r['anchors_per_s']:>12.3g} {r['bytes'] / 1e6:>8.1f} {r['gb_per_s']:>7.1f} {100 * r['of_peak']:>6.1f} "
               f"{vs_np:>9} {vs_pk:>22} {vs_walk:>12}")
