"""What a simulation recorded, and writing it: an ``.npz`` of traces and a time-sampled USD stage of world 0.

Traces (``.npz``; F recorded frames, W worlds, B bodies per world, L manipulator links, O objects)::

    time           [F]           seconds
    body_labels    [B]           prim paths of the simulated bodies (fixed-jointed links merged into their parents)
    body_q         [F, W, B, 7]  world pose of every body: position, quaternion (x, y, z, w)
    joint_q        [F, W, dof]   manipulator joint coordinates, ``joint_names`` order
    base_q         [F, W, 6]     base joint coordinates (see ``scene.py``)
    link_labels    [L]           prim paths of the manipulator's moving links
    contact_force  [F, W, L, 3]  total contact force on each link, N, world frame (NaN where the solver has none)
    in_contact     [F, W, L]     |contact_force| > 1e-3 N
    object_labels  [O], object_pose [F, W, O, 7], object_com [F, W, O, 3] (centre of mass, world)
    joint_names    [dof], solver, dt_record
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom

from pchands_warp.core.transforms import quat_rotate, transform_inverse, transform_multiply
from pchands_warp.io.files import check_output, save_all, write_npz, write_stage
from pchands_warp.io.stage import gf_pose_matrix, set_time_range, valid_identifier
from pchands_warp.kinematics.fk import fk

CONTACT_THRESHOLD = 1e-3  # N
RESULT_SUFFIXES = (".npz", ".usda", ".usd")


@dataclass
class SimRecord:
    sim: object  # SimModel
    solver: str
    dt_record: float
    time: np.ndarray  # [F]
    body_q: np.ndarray  # [F, W, B, 7]
    joint_coords: np.ndarray  # [F, W, coords per world]
    contact_force: np.ndarray  # [F, W, L, 3]
    loop_seconds: float = 0.0  # wall time of the stepping loop (targets, steps, recording), set by simulate

    def __len__(self) -> int:
        return len(self.time)

    def arrays(self) -> dict[str, np.ndarray]:
        """The traces of the module docstring."""
        sim = self.sim
        coords = np.array(self.joint_coords)
        force = np.array(self.contact_force)
        body_q = np.array(self.body_q)
        return {
            "time": np.array(self.time),
            "body_labels": np.array(sim.body_labels),
            "body_q": body_q,
            "joint_q": coords[..., sim.finger_coords],
            "base_q": coords[..., sim.base_coords],
            "link_labels": np.array(sim.link_labels),
            "contact_force": force,
            "in_contact": np.linalg.norm(np.nan_to_num(force), axis=-1) > CONTACT_THRESHOLD,
            "object_labels": np.array(sim.scene.object_paths),
            "object_pose": body_q[:, :, sim.object_bodies],
            "object_com": _points(body_q[:, :, sim.object_bodies], sim.model.body_com.numpy()[sim.object_bodies]),
            "joint_names": np.array(sim.scene.manipulator.joint_names),
            "solver": np.array(self.solver),
            "dt_record": np.array(self.dt_record),
        }

    def write(self, out, usd: bool = True, overwrite: bool = False, inputs=()) -> list[Path]:
        """Write ``<out>.npz`` (traces) and ``<out>.usda`` (world 0 played back) together, whole or not at all;
        existing results are replaced only with ``overwrite``, and never a file of ``inputs``."""
        targets = result_paths(out, usd, overwrite, inputs)
        arrays = self.arrays()
        writers = {targets[0]: lambda tmp: write_npz(tmp, arrays)}
        if usd:
            stage = self.playback_stage()
            writers[targets[1]] = lambda tmp: write_stage(stage, tmp)
        return save_all(writers)

    def playback_stage(self, world: int = 0) -> Usd.Stage:
        """The scene stage with time samples on every body prim (welded links follow their parents)."""
        sim = self.sim
        scene = sim.scene
        stage = Usd.Stage.CreateInMemory()
        stage.GetRootLayer().TransferContent(scene.stage.Flatten())
        set_time_range(stage, len(self), 1.0 / self.dt_record)
        body_q = np.array(self.body_q)[:, world]
        prims = {label: i for i, label in enumerate(sim.body_labels)}
        for path, (parent, rel_p, rel_q) in _welded_links(sim).items():
            prims.setdefault(path, (parent, rel_p, rel_q))
        for path, source in prims.items():
            prim = stage.GetPrimAtPath(path)
            if not prim:
                continue
            parent_world = UsdGeom.Xformable(prim.GetParent()).ComputeLocalToWorldTransform(Usd.TimeCode.Default())
            inv_parent = parent_world.GetInverse()
            xf = UsdGeom.Xformable(prim)
            xf.ClearXformOpOrder()
            op = xf.AddTransformOp()
            for frame in range(len(self)):
                if isinstance(source, int):
                    p, q = body_q[frame, source, :3], body_q[frame, source, 3:]
                else:
                    parent, rel_p, rel_q = source
                    p, q = transform_multiply(body_q[frame, parent, :3], body_q[frame, parent, 3:], rel_p, rel_q)
                op.Set(gf_pose_matrix(p, q) * inv_parent, Usd.TimeCode(frame))
        return stage


def result_paths(out, usd: bool = True, overwrite: bool = False, inputs=()) -> list[Path]:
    """``[<out>.npz, <out>.usda]`` after checking the output rules for both (``out`` may carry either suffix)."""
    out = Path(out)
    base = out.with_suffix("") if out.suffix in RESULT_SUFFIXES else out
    targets = [base.with_name(base.name + ".npz")] + ([base.with_name(base.name + ".usda")] if usd else [])
    return [check_output(target, target.suffix, inputs=inputs, overwrite=overwrite) for target in targets]


def _points(poses: np.ndarray, local: np.ndarray) -> np.ndarray:
    """World positions ``[..., O, 3]`` of body-frame points ``local [O, 3]`` under poses ``[..., O, 7]``."""
    return poses[..., :3] + quat_rotate(poses[..., 3:], np.broadcast_to(local, poses[..., :3].shape))


def _welded_links(sim) -> dict[str, tuple[int, np.ndarray, np.ndarray]]:
    """Prim path of each manipulator body merged away by the import -> (simulated parent body, pose relative to it)."""
    m = sim.scene.manipulator
    prefix = sim.scene.manipulator_path + "/"
    result = fk(m, np.clip(np.zeros(m.dof), m.lower, m.upper)[None], device="cpu")
    pos, quat = result.body_pos[0].astype(np.float64), result.body_quat[0].astype(np.float64)
    frame_body = {int(f): i for i, f in enumerate(m.body_frame)}
    simulated = {label: i for i, label in enumerate(sim.body_labels)}
    welded = {}
    for i, name in enumerate(m.body_names):
        path = prefix + valid_identifier(name)
        if path in simulated:
            continue
        j = frame_body.get(m.rigid_point(int(m.body_frame[i]), np.zeros(3))[0])
        ancestor = None if j is None else prefix + valid_identifier(m.body_names[j])
        if ancestor not in simulated:
            continue
        rel = transform_multiply(*transform_inverse(pos[j], quat[j]), pos[i], quat[i])
        welded[path] = (simulated[ancestor], rel[0], rel[1])
    return welded

