"""Self-collision of a manipulator's links: hull vertices of one link against the hull of another, as a
penalty sum [margin - d]_+^2 with its gradient w.r.t. the joints (kernel in ``kernels/collision.py``)."""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.device import resolve_device
from pchands_warp.kernels import collision as kernels
from pchands_warp.kinematics.fk import kinematics_model, launch_fk
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.core.transforms import quat_rotate


def shape_mesh(shape) -> tuple[np.ndarray, np.ndarray]:
    """A collision shape as a triangle mesh in its body's frame (primitives meshed by trimesh)."""
    import trimesh

    if shape.kind == "mesh":
        if shape.vertices is None:
            raise ValueError(f"collision mesh of body '{shape.body}' is not loaded (load a converted USD stage)")
        v, f = np.asarray(shape.vertices) * shape.size, np.asarray(shape.faces)
    elif shape.kind == "box":
        m = trimesh.creation.box(extents=shape.size)
        v, f = m.vertices, m.faces
    elif shape.kind == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=shape.size[0])
        v, f = m.vertices, m.faces
    else:
        m = trimesh.creation.cylinder(radius=shape.size[0], height=shape.size[1], sections=16)
        v, f = m.vertices, m.faces
    return shape.pos + quat_rotate(shape.quat, v), np.asarray(f, dtype=np.int32)


class SelfCollision:
    """Pairs of collision shapes on links that can collide, ready for batched penalty queries.

    Links joined by fixed joints form one rigid group; shapes of the same group, or of a group and its parent
    group (they touch at their joint), are never paired, nor are pairs already closer than ``margin`` at
    ``reference_q`` (default: the middle of the joint ranges).
    """

    def __init__(self, manipulator: Manipulator, margin: float = 0.0, reference_q=None, device: str | None = None):
        self.manipulator, self.margin = manipulator, float(margin)
        self.device = resolve_device(device)
        m = manipulator
        group = [m.rigid_point(int(f), np.zeros(3))[0] for f in range(m.n_frames)]
        parent_group = {g: (group[m.frame_parent[g]] if m.frame_parent[g] >= 0 else -1) for g in set(group)}
        shapes = [(s, m.body_frame[m.body_index(s.body)], *shape_mesh(s)) for s in m.collision_shapes]
        self._meshes = [wp.Mesh(points=wp.array(v.astype(np.float32), dtype=wp.vec3, device=self.device),
                                indices=wp.array(f.ravel(), dtype=wp.int32, device=self.device), support_winding_number=True)
                        for _, _, v, f in shapes]
        candidates = []
        for a, (_, fa, va, _) in enumerate(shapes):
            for b, (_, fb, _, _) in enumerate(shapes):
                ga, gb = group[fa], group[fb]
                if ga != gb and parent_group[ga] != gb and parent_group[gb] != ga:
                    candidates.append((a, b))
        self._shapes = shapes
        self.pairs = candidates
        self._build_items()
        q0 = 0.5 * (m.lower + m.upper) if reference_q is None else np.asarray(reference_q, dtype=np.float64)
        touching = self._launch(q0[None], per_pair=True)[0][0] > 0
        self.pairs = [p for p, t in zip(candidates, touching) if not t]
        self._build_items()

    def _build_items(self) -> None:
        frame_a, points, frame_b, mesh_b, pair_of = [], [], [], [], []
        for k, (a, b) in enumerate(self.pairs):
            _, fa, va, _ = self._shapes[a]
            frame_a.append(np.full(len(va), fa))
            points.append(va)
            frame_b.append(np.full(len(va), self._shapes[b][1]))
            mesh_b.append(np.full(len(va), self._meshes[b].id, dtype=np.uint64))
            pair_of.append(np.full(len(va), k))
        cat = lambda xs, dtype, shape: np.concatenate(xs).astype(dtype) if xs else np.zeros(shape, dtype)  # noqa: E731
        dev = self.device
        self._items = [wp.array(cat(frame_a, np.int32, 0), dtype=wp.int32, device=dev),
                       wp.array(cat(points, np.float32, (0, 3)), dtype=wp.vec3, device=dev),
                       wp.array(cat(frame_b, np.int32, 0), dtype=wp.int32, device=dev),
                       wp.array(cat(mesh_b, np.uint64, 0), dtype=wp.uint64, device=dev)]
        self._pair_of = wp.array(cat(pair_of, np.int32, 0), dtype=wp.int32, device=dev)
        self._no_pair = wp.zeros(self._pair_of.shape[0], dtype=wp.int32, device=dev)

    def _launch(self, q: np.ndarray, per_pair: bool):
        """(loss, grad) summed per configuration, or per (configuration, pair) when ``per_pair``."""
        m = self.manipulator
        model = kinematics_model((m,), self.device)
        q_wp = wp.array(np.asarray(q, np.float32), dtype=wp.float32, device=self.device)
        frame_pos, frame_quat, _ = launch_fk(model, [len(q)], q_wp, False)
        groups = max(len(self.pairs), 1) if per_pair else 1
        loss = wp.zeros(len(q) * groups, dtype=wp.float32, device=self.device)
        grad = wp.zeros((len(q) * groups, m.dof), dtype=wp.float32, device=self.device)
        n_items = self._items[0].shape[0]
        if len(q) and n_items:
            a = model.arrays
            n = m.n_frames
            wp.launch(kernels.link_pair_penetration, dim=(len(q), n_items),
                      inputs=[a["frame_parent"][:n], a["joint_type"][:n], a["joint_axis"][:n], a["joint_pivot"][:n],
                              a["joint_dof"][:n], a["joint_scale"][:n], *self._items,
                              self._pair_of if per_pair else self._no_pair, groups, self.margin, frame_pos, frame_quat],
                      outputs=[loss, grad], device=self.device)
        return loss.numpy().astype(np.float64).reshape(len(q), groups), grad.numpy().astype(np.float64)

    def penetration(self, q) -> tuple[np.ndarray, np.ndarray]:
        """``(loss [B], grad [B, dof])``: sum over paired shapes and hull vertices of [margin - d]_+^2."""
        q = np.asarray(q, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self.manipulator.dof:
            raise ValueError(f"q: expected shape [B, {self.manipulator.dof}], got {list(q.shape)}")
        if not np.all(np.isfinite(q)):
            raise ValueError("q: contains NaN or infinite values")
        loss, grad = self._launch(q, per_pair=False)
        return loss[:, 0], grad
