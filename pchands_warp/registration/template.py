"""Registration templates (Shen et al. 2026, PCHands capture): a canonical surface and volume skinned to a manipulator's
skeleton.

A ``Template`` holds canonical nodes ``[N, 3]`` (the manipulator's root frame at ``rest_q``; the first ``V``
nodes are the surface vertices), surface ``faces [F, 3]``, optional ``tets [T, 4]`` over all nodes, and
linear-blend-skinning weights: ``bone_body [N, K]`` (body indices) and ``bone_weight [N, K]`` (rows sum to 1).
A node with per-node volumetric offsets ``d`` lands at

    x_n = R (sum_k w_nk T_b(q) T_b(rest_q)^-1 (X_n + d_n)) + t,      b = bone_body[n, k]

with T_b the root-frame pose of body b by FK and (R, t) the base pose. A human template is a skin over the
parametric hand with TetGen's volume; a robot template is the manipulator itself: its collision hulls, one bone
of weight 1 per vertex (rigid links), no tets and no offsets.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pchands_warp.core.arrays import check_shape, kind_of
from pchands_warp.core.errors import InputError
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.geometry import shape_mesh
from pchands_warp.model.manipulator import Manipulator


def quat_matrix_torch(q):
    """Rotation matrices ``[..., 3, 3]`` of unit quaternions ``[..., 4]`` (x, y, z, w), torch."""
    import torch

    x, y, z, w = q.unbind(-1)
    return torch.stack([
        1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
        2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
        2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1).reshape(*q.shape[:-1], 3, 3)


@dataclass(frozen=True, eq=False)
class Template:
    """A skinned canonical surface (and volume) of one manipulator; see the module docstring."""

    name: str
    manipulator: Manipulator
    rest_q: np.ndarray  # [dof]
    nodes: np.ndarray  # [N, 3] canonical, root frame at rest_q; the first n_surface are the surface vertices
    faces: np.ndarray  # [F, 3] into the first n_surface nodes, outward
    n_surface: int
    bone_body: np.ndarray  # [N, K] int body indices
    bone_weight: np.ndarray  # [N, K] rows sum to 1
    tets: np.ndarray | None = None  # [T, 4] positively oriented, None for rigid templates
    source: str = ""
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("rest_q", "nodes", "faces", "bone_body", "bone_weight", "tets"):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value)
                value.setflags(write=False)
                object.__setattr__(self, name, value)
        n = len(self.nodes)
        check_shape("rest_q", self.rest_q, (self.manipulator.dof,))
        check_shape("bone_weight", self.bone_weight, (n, self.bone_body.shape[1]))
        if self.faces.size and (self.faces.min() < 0 or self.faces.max() >= self.n_surface):
            raise InputError(f"{self.name}: faces must index the first {self.n_surface} nodes (the surface)")
        if self.bone_body.size and (self.bone_body.min() < 0 or self.bone_body.max() >= self.manipulator.n_bodies):
            raise InputError(f"{self.name}: bone_body must index the {self.manipulator.n_bodies} bodies")
        if not np.allclose(self.bone_weight.sum(1), 1.0, atol=1e-4):
            raise InputError(f"{self.name}: bone_weight rows must sum to 1")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.manipulator.joint_names

    @property
    def lower(self) -> np.ndarray:
        return self.manipulator.lower

    @property
    def upper(self) -> np.ndarray:
        return self.manipulator.upper

    @property
    def deformable(self) -> bool:
        """Whether the template takes volumetric offsets (it has a tet volume)."""
        return self.tets is not None

    @property
    def n_nodes(self) -> int:
        return len(self.nodes)

    @property
    def surface_nodes(self) -> np.ndarray:
        """Canonical surface vertices ``[V, 3]``."""
        return self.nodes[: self.n_surface]

    def _torch_model(self, device, dtype):
        """Per-device torch copies: the dense skinning matrix ``[N, n_bodies]``, the canonical nodes and the
        inverse rest poses of the bodies (built once)."""
        import torch

        key = (str(device), dtype)
        if key not in self._cache:
            rest = fk(self.manipulator, self.rest_q[None])
            dense = np.zeros((self.n_nodes, self.manipulator.n_bodies))
            np.add.at(dense, (np.arange(self.n_nodes)[:, None], self.bone_body), self.bone_weight)

            def t(x):
                return torch.as_tensor(np.array(x), dtype=dtype, device=device)

            rot = quat_matrix_torch(t(rest.body_quat[0]))
            self._cache[key] = {"weight": t(dense).to_sparse() if self.n_nodes * self.manipulator.n_bodies > 1e6
                                else t(dense), "nodes": t(self.nodes), "rest_rot_t": rot.transpose(-1, -2),
                                "rest_pos": t(rest.body_pos[0])}
        return self._cache[key]

    def nodes_posed(self, q, offsets=None, position=None, rotation=None):
        """Posed nodes ``[B, N, 3]`` (or ``[N, 3]`` for ``q [dof]``) by LBS; see the module docstring.

        ``q [B, dof]``; ``offsets [B, N, 3]`` or ``[N, 3]`` in the canonical frame; base ``position [B, 3]`` and
        ``rotation [B, 3, 3]`` (default identity). numpy in, numpy out; torch in, torch out, differentiable
        w.r.t. q (through the FK kernels), offsets and the base pose. The bodies' relative transforms
        G_b = T_b(q) T_b(rest_q)^-1 are blended per node (one matrix product with the skinning weights).
        """
        import torch

        numpy_in = kind_of(q) == "numpy"
        q_t = torch.as_tensor(np.array(q, dtype=np.float64)) if numpy_in else q
        single = q_t.dim() == 1
        q_t = q_t[None] if single else q_t
        check_shape("q", q_t, ("B", self.manipulator.dof))
        dtype = torch.float64 if numpy_in else q_t.dtype
        model = self._torch_model(q_t.device, dtype)
        result = fk(self.manipulator, q_t)
        body_rot = quat_matrix_torch(result.body_quat.to(dtype)) @ model["rest_rot_t"]  # [B, n_bodies, 3, 3]
        body_pos = result.body_pos.to(dtype) - torch.einsum("bnij,nj->bni", body_rot, model["rest_pos"])
        relative = torch.cat([body_rot.flatten(2), body_pos], -1)  # [B, n_bodies, 12]
        blended = torch.stack([model["weight"] @ g for g in relative])  # [B, N, 12]
        x = model["nodes"][None]
        if offsets is not None:
            if not self.deformable:
                raise InputError(f"template '{self.name}' is rigid (a robot's links) and takes none",
                                 parameter="offsets")
            d = torch.as_tensor(np.array(offsets), dtype=dtype) if numpy_in else offsets.to(dtype)
            d = d[None] if d.dim() == 2 else d
            check_shape("offsets", d, (d.shape[0], self.n_nodes, 3))
            x = x + d
        x = x.expand(len(q_t), -1, -1)
        posed = torch.einsum("bnij,bnj->bni", blended[..., :9].reshape(*blended.shape[:2], 3, 3), x) + blended[..., 9:]
        if rotation is not None or position is not None:
            r = torch.as_tensor(np.array(rotation), dtype=dtype) if numpy_in and rotation is not None else rotation
            p = torch.as_tensor(np.array(position), dtype=dtype) if numpy_in and position is not None else position
            if r is not None:
                r = r[None] if r.dim() == 2 else r
                posed = torch.einsum("bij,bnj->bni", r.to(dtype), posed)
            if p is not None:
                posed = posed + (p[None] if p.dim() == 1 else p).to(dtype)[:, None]
        posed = posed[0] if single else posed
        return posed.detach().numpy() if numpy_in else posed

    def surface(self, q, offsets=None, position=None, rotation=None):
        """``(vertices [V, 3] or [B, V, 3], faces [F, 3])``: the posed surface (see ``nodes_posed``)."""
        nodes = self.nodes_posed(q, offsets, position, rotation)
        return nodes[..., : self.n_surface, :], self.faces

    def anchors(self, q, position=None, rotation=None):
        """The manipulator's 22 anchors ``[B, 22, 3]`` by FK, posed by the base pose (numpy or torch)."""
        import torch

        numpy_in = kind_of(q) == "numpy"
        q_t = torch.as_tensor(np.array(q, dtype=np.float64)) if numpy_in else q
        q_t = q_t[None] if q_t.dim() == 1 else q_t
        a = fk(self.manipulator, q_t).anchors.to(q_t.dtype)
        if rotation is not None:
            r = torch.as_tensor(np.array(rotation), dtype=q_t.dtype) if numpy_in else rotation
            a = torch.einsum("bij,bnj->bni", r[None] if r.dim() == 2 else r, a)
        if position is not None:
            p = torch.as_tensor(np.array(position), dtype=q_t.dtype) if numpy_in else position
            a = a + (p[None] if p.dim() == 1 else p)[:, None]
        return a.detach().numpy() if numpy_in else a


def rigid_template(manipulator: Manipulator) -> Template:
    """A robot manipulator as a template: its collision hulls in the root frame at q = 0 (clipped to the
    limits), each vertex skinned to its own body with weight 1."""
    if not manipulator.collision_shapes:
        raise InputError(f"manipulator '{manipulator.name}': has no collision shapes to register against")
    q0 = manipulator.clipped_zero
    rest = fk(manipulator, q0[None])
    from pchands_warp.core.transforms import quat_rotate

    nodes, faces, bodies, count = [], [], [], 0
    for shape in manipulator.collision_shapes:
        v, f = shape_mesh(shape)
        b = manipulator.body_index(shape.body)
        nodes.append(rest.body_pos[0, b] + quat_rotate(rest.body_quat[0, b], v))
        faces.append(np.asarray(f) + count)
        bodies.append(np.full(len(v), b))
        count += len(v)
    nodes = np.concatenate(nodes)
    return Template(name=manipulator.name, manipulator=manipulator, rest_q=q0, nodes=nodes,
                    faces=np.concatenate(faces).astype(np.int64), n_surface=len(nodes),
                    bone_body=np.concatenate(bodies)[:, None].astype(np.int64), bone_weight=np.ones((len(nodes), 1)),
                    source=manipulator.source)

