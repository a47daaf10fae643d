"""Self-collision of a manipulator's links: hull vertices of one link against the hull of another, as a
penalty sum [margin - d]_+^2 with its gradient w.r.t. the joints (kernel in ``kernels/collision.py``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_finite, check_shape, to_warp
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of, resolve_device
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import collision as kernels
from pchands_warp.kinematics.fk import walk_frames
from pchands_warp.kinematics.model import kinematics_model
from pchands_warp.model.geometry import shape_mesh
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.model.sampling import farthest_point_indices
from pchands_warp.physics.collision import mesh_topology, sign_method


@dataclass(frozen=True)
class PairItems:
    """One item per (hull vertex of shape A, shape B) of the paired shapes, on a device."""

    frame_a: wp.array  # [K] int: frame of A's body
    point: wp.array  # [K] vec3: the vertex in A's frame
    frame_b: wp.array  # [K] int: frame of B's body
    mesh_b: wp.array  # [K] uint64: B's hull mesh (in B's frame)
    pair: wp.array  # [K] int: index of the pair
    none: wp.array  # [K] int: zeros (every item in one group)

    @property
    def count(self) -> int:
        return self.frame_a.shape[0]


class SelfCollision:
    """Pairs of collision shapes on links that can collide, ready for batched penalty queries.

    Links joined by fixed joints form one rigid group; shapes of the same group, or of a group and its parent
    group (they touch at their joint), are never paired, nor are pairs already closer than ``margin`` at
    ``reference_q`` (default: the middle of the joint ranges).

    For fast, approximate queries inside optimisation loops: ``max_vertices`` tests only that many of each hull's
    vertices (farthest-point subset), and ``query_radius`` skips vertices farther than it (m) from the other
    hull's surface (a link's vertex deeper inside another link than that is missed); the defaults test every
    vertex at any distance.
    """

    def __init__(self, manipulator: Manipulator, margin: float = 0.0, reference_q=None, device: str | None = None,
                 max_vertices: int | None = None, query_radius: float = 1.0e6):
        self.manipulator, self.margin = manipulator, float(margin)
        if not query_radius > margin:
            raise InputError(f"query_radius must exceed the margin {margin}, got {query_radius}")
        self.query_radius = float(query_radius)
        self.device = resolve_device(device)
        m = manipulator
        group = [m.rigid_point(int(f), np.zeros(3))[0] for f in range(m.n_frames)]
        parent_group = {g: (group[m.frame_parent[g]] if m.frame_parent[g] >= 0 else -1) for g in set(group)}
        self._shapes = [(m.body_frame[m.body_index(s.body)], *shape_mesh(s)) for s in m.collision_shapes]
        self._tested = [v if max_vertices is None or len(v) <= max_vertices
                        else v[np.sort(farthest_point_indices(v, max_vertices))] for _, v, _ in self._shapes]
        # closed hulls take their sign from ray parity (exact, and 5-7x faster than the winding number on CUDA)
        closed = all(mesh_topology(v, f.astype(np.int64))[0] for _, v, f in self._shapes)
        self.sign_method = sign_method(closed)
        self._meshes = [wp.Mesh(points=wp.array(v.astype(np.float32), dtype=wp.vec3, device=self.device),
                                indices=wp.array(f.ravel(), dtype=wp.int32, device=self.device),
                                support_winding_number=not closed) for _, v, f in self._shapes]
        self.candidates = [(a, b) for a, (fa, _, _) in enumerate(self._shapes) for b, (fb, _,
                                                                                       _) in enumerate(self._shapes)
                           if group[fa] != group[fb] and parent_group[group[fa]] != group[fb]
                           and parent_group[group[fb]] != group[fa]]
        self.pairs = self.candidates
        self._items = self._build_items()
        q0 = 0.5 * (m.lower + m.upper) if reference_q is None else np.asarray(reference_q, dtype=np.float64)
        touching = self.per_pair(q0[None])[0] > 0
        self.pairs = [p for p, t in zip(self.candidates, touching) if not t]
        self._items = self._build_items()

    def _build_items(self) -> PairItems:
        frame_a, points, frame_b, mesh_b, pair_of = [], [], [], [], []
        for k, (a, b) in enumerate(self.pairs):
            fa, va = self._shapes[a][0], self._tested[a]
            frame_a.append(np.full(len(va), fa))
            points.append(va)
            frame_b.append(np.full(len(va), self._shapes[b][0]))
            mesh_b.append(np.full(len(va), self._meshes[b].id, dtype=np.uint64))
            pair_of.append(np.full(len(va), k))

        def cat(xs, dtype, shape):
            return np.concatenate(xs).astype(dtype) if xs else np.zeros(shape, dtype)

        dev = self.device
        pair = cat(pair_of, np.int32, 0)
        return PairItems(wp.array(cat(frame_a, np.int32, 0), dtype=wp.int32, device=dev),
                         wp.array(cat(points, np.float32, (0, 3)), dtype=wp.vec3, device=dev),
                         wp.array(cat(frame_b, np.int32, 0), dtype=wp.int32, device=dev),
                         wp.array(cat(mesh_b, np.uint64, 0), dtype=wp.uint64, device=dev),
                         wp.array(pair, dtype=wp.int32, device=dev), wp.zeros(len(pair), dtype=wp.int32, device=dev))

    def _launch(self, q: wp.array, per_pair: bool) -> tuple[wp.array, wp.array]:
        """(loss, grad) Warp arrays summed per configuration, or per (configuration, pair) when ``per_pair``."""
        m = self.manipulator
        model = kinematics_model(m, self.device)
        batch = q.shape[0]
        frame_pos, frame_quat, _ = walk_frames(Recorder(None, self.device), model, q)
        groups = max(len(self.pairs), 1) if per_pair else 1
        loss = wp.zeros(batch * groups, dtype=wp.float32, device=self.device)
        grad = wp.zeros((batch * groups, m.dof), dtype=wp.float32, device=self.device)
        items = self._items
        if batch and items.count:
            wp.launch(kernels.link_pair_penetration, dim=(batch, items.count),
                      inputs=[*model.joint_arrays(), items.frame_a, items.point, items.frame_b, items.mesh_b,
                              items.pair if per_pair else items.none, groups, self.margin, self.query_radius,
                              self.sign_method, frame_pos, frame_quat],
                      outputs=[loss, grad], device=self.device)
        return loss, grad

    def per_pair(self, q) -> np.ndarray:
        """Penalty ``[B, pairs]`` of each pair (numpy), for inspecting which links collide."""
        q = np.asarray(q, dtype=np.float64)
        check_shape("q", q, ("B", self.manipulator.dof))
        loss, _ = self._launch(to_warp("q", q, wp.float32, self.device), per_pair=True)
        return loss.numpy().astype(np.float64).reshape(len(q), max(len(self.pairs), 1))[:, :len(self.pairs)]

    def penetration(self, q, tape: wp.Tape | None = None):
        """``(loss [B], grad [B, dof])``: sum over paired shapes and hull vertices of [margin - d]_+^2; same
        kind as ``q``, the loss differentiable w.r.t. ``q`` (torch autograd, or ``tape=`` for Warp)."""
        check_shape("q", q, ("B", self.manipulator.dof))
        check_finite("q", q)
        device = device_of(q, self.device)
        if device != self.device:
            raise InputError(f"is on {device}, this SelfCollision was built on {self.device}", parameter="q")

        def op(rec: Recorder, q_wp: wp.array):
            loss, grad = self._launch(q_wp, per_pair=False)
            value = rec.alloc(q_wp.shape[0], wp.float32)
            wp.copy(value, loss)

            def backward():
                if q_wp.grad is not None and q_wp.shape[0] and self.manipulator.dof:
                    wp.launch(kernels.accumulate_scaled_rows, dim=grad.shape, inputs=[value.grad, grad],
                              outputs=[q_wp.grad], device=self.device)

            rec.backward(backward, [q_wp, value])
            return value, grad

        return apply(op, {"q": q}, {"q": wp.float32}, self.device, tape=tape, nondiff=(1,), check=False)
