"""Collision penalties of points against triangle meshes (kernels in ``kernels/collision.py``).

``CollisionMesh(vertices [V, 3], faces [F, 3])`` builds Warp's BVH once; the module-level functions build one
per call. Points are ``[P, 3]`` numpy, torch or Warp arrays; results come back as the same kind. Signed distance
is negative inside, with its sign from the winding number (robust where the mesh is not quite watertight).
torch inputs are differentiable: w.r.t. the points, and w.r.t. the vertices when they require grad.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import host_rows, kind_of
from pchands_warp.core.device import device_of
from pchands_warp.kernels import collision as kernels

PENETRATION, CLEARANCE, SIGMOID = 0, 1, 2
DEFAULT_CLEARANCE = 0.005  # m (seed 003 A.2)
DEFAULT_STEEPNESS = 20.0  # 1/m (seed 004 eq. 3.8)


class CollisionMesh:
    """A triangle mesh on a device, ready for closest-point and signed-distance queries."""

    def __init__(self, vertices, faces, device: str | None = None):
        self.device = device_of(vertices, device)
        self.vertices_input = vertices
        v = host_rows("vertices", vertices, 3, np.float32)
        f = host_rows("faces", faces, 3, np.int32)
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"faces: indices must lie in [0, {len(v)}), got [{f.min()}, {f.max()}]")
        if not len(f):
            raise ValueError("faces: a collision mesh needs at least one triangle")
        self.n_vertices = len(v)
        self.faces = wp.array(f, dtype=wp.int32, device=self.device)
        self.mesh = wp.Mesh(points=wp.array(v, dtype=wp.vec3, device=self.device),
                            indices=wp.array(f.ravel(), dtype=wp.int32, device=self.device), support_winding_number=True)

    def query(self, points, max_distance: float = 1.0e6) -> dict[str, wp.array]:
        """Warp arrays: distance [P], gradient [P, 3] (d distance / d point), closest [P, 3], face [P], barycentric [P, 3]."""
        p = host_rows("points", points, 3, np.float32)
        n = len(p)
        out = {"distance": wp.empty(n, dtype=wp.float32, device=self.device),
               "gradient": wp.empty(n, dtype=wp.vec3, device=self.device),
               "closest": wp.empty(n, dtype=wp.vec3, device=self.device),
               "face": wp.empty(n, dtype=wp.int32, device=self.device),
               "barycentric": wp.empty(n, dtype=wp.vec3, device=self.device)}
        if n:
            wp.launch(kernels.mesh_signed_distance, dim=n, inputs=[self.mesh.id, wp.array(p, dtype=wp.vec3, device=self.device),
                      float(max_distance)], outputs=list(out.values()), device=self.device)
        return out

    def vertex_gradient(self, query: dict, point_grad: np.ndarray) -> np.ndarray:
        """``[V, 3]``: how the loss whose point gradients are ``point_grad [P, 3]`` changes with the vertices."""
        grad = wp.zeros(self.n_vertices, dtype=wp.vec3, device=self.device)
        if len(point_grad):
            wp.launch(kernels.scatter_vertex_grad, dim=len(point_grad),
                      inputs=[self.faces, query["face"], query["barycentric"],
                              wp.array(np.asarray(point_grad, np.float32), dtype=wp.vec3, device=self.device)],
                      outputs=[grad], device=self.device)
        return grad.numpy()

    def signed_distance(self, points):
        """Signed distance ``[P]`` of each point (negative inside); same kind as ``points``."""
        if kind_of(points) == "torch":
            from pchands_warp.physics.torch_collision import signed_distance_autograd

            return signed_distance_autograd(self, points)
        d = self.query(points)["distance"]
        return d if kind_of(points) == "warp" else d.numpy()

    def penalty(self, points, mode: int, threshold: float = DEFAULT_CLEARANCE, steepness: float = DEFAULT_STEEPNESS):
        """``(loss, grad [P, 3])`` of a per-point penalty on the signed distance, summed over points."""
        if kind_of(points) == "torch":
            from pchands_warp.physics.torch_collision import penalty_autograd

            return penalty_autograd(self, points, mode, threshold, steepness)
        loss, grad, _ = self.penalty_arrays(points, mode, threshold, steepness)
        if kind_of(points) == "warp":
            return wp.array([loss], dtype=wp.float32, device=self.device), wp.array(grad, dtype=wp.vec3, device=self.device)
        return loss, grad

    def penalty_hessian(self, points, mode: int, threshold: float = DEFAULT_CLEARANCE, steepness: float = DEFAULT_STEEPNESS):
        """Per-point Hessians ``[P, 3, 3]`` of the penalty (see ``kernels.collision.point_penalty_hessian``)."""
        q = self.query(points)
        n = q["distance"].shape[0]
        out = wp.empty(n, dtype=wp.mat33, device=self.device)
        if n:
            wp.launch(kernels.point_penalty_hessian, dim=n, inputs=[q["distance"], q["gradient"], mode, float(threshold),
                      float(steepness)], outputs=[out], device=self.device)
        return out.numpy()

    def penalty_arrays(self, points, mode: int, threshold: float, steepness: float):
        """(loss as float, point gradient [P, 3] numpy, the query) — the shared core of ``penalty``."""
        q = self.query(points)
        n = q["distance"].shape[0]
        value = wp.empty(n, dtype=wp.float32, device=self.device)
        grad = wp.empty(n, dtype=wp.vec3, device=self.device)
        if n:
            wp.launch(kernels.point_penalty, dim=n, inputs=[q["distance"], q["gradient"], mode, float(threshold), float(steepness)],
                      outputs=[value, grad], device=self.device)
        return float(value.numpy().astype(np.float64).sum()), grad.numpy(), q


def signed_distance(vertices, faces, points, *, device: str | None = None):
    """Signed distance ``[P]`` of ``points`` to the mesh (negative inside)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).signed_distance(points)


def penetration(vertices, faces, points, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = sum_p [-d_p]_+^2: points inside the mesh (seed 003 A.2)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).penalty(points, PENETRATION)


def clearance(vertices, faces, points, threshold: float = DEFAULT_CLEARANCE, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = sum_p [threshold - d_p]_+^2: points closer than ``threshold`` (seed 003 A.2)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).penalty(points, CLEARANCE, threshold=threshold)


def sigmoid_contact(vertices, faces, points, steepness: float = DEFAULT_STEEPNESS, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = -sum_p (1 + exp(-k d_p))^-1 (seed 004 eq. 3.8)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).penalty(points, SIGMOID, steepness=steepness)


def contact_attraction(vertices, faces, points, weights=None, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = sum_k w_k ||p_k - a_k||^2, a_k the nearest surface point (held fixed)."""
    mesh = CollisionMesh(vertices, faces, device or device_of(points))
    p = host_rows("points", points, 3, np.float64)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (len(p),):
        raise ValueError(f"weights: expected shape [{len(p)}], got {list(np.shape(weights))}")
    diff = p - mesh.query(points)["closest"].numpy()
    return float(np.sum(w * np.sum(diff * diff, axis=1))), 2.0 * w[:, None] * diff
