"""Collision penalties of points against triangle meshes (kernels in ``kernels/collision.py``).

``CollisionMesh(vertices [V, 3], faces [F, 3])`` builds Warp's BVH once; ``update(vertices)`` refits it in
place when the mesh deforms; the module-level functions build one per call. Points are ``[P, 3]`` numpy, torch
or Warp arrays; results come back as the same kind (torch and Warp without host copies). Signed distance is
negative inside. Its sign comes from the parity of ray crossings on closed, consistently oriented meshes
(exact, and the fast query), and from the generalised winding number on open meshes, with a warning; a closed
mesh whose faces point inwards is refused. Values are differentiable w.r.t. the points, and w.r.t.
the vertices when they are passed (``vertices=``): torch autograd, or ``tape=`` for Warp arrays.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import warp as wp

from pchands_warp.core.arrays import check_finite, check_indices, check_shape, kind_of, to_host, to_warp
from pchands_warp.core.autodiff import Recorder, apply
from pchands_warp.core.device import device_of, launch_ranges, run_ranges
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import collision as kernels

PENETRATION, CLEARANCE, SIGMOID = kernels.PENALTY_PENETRATION, kernels.PENALTY_CLEARANCE, kernels.PENALTY_SIGMOID
DEFAULT_CLEARANCE = 0.005  # m (RoboEdit supp. §A.2)
DEFAULT_STEEPNESS = 20.0  # 1/m (Pokhariya, thesis, eq. 3.8)
FAR = 1.0e6  # m: the query radius (everything)
SORTED_QUERY_MIN_POINTS = 1 << 16  # CUDA queries of this many points or more run in Morton order


@dataclass
class Query:
    """Closest-point query results as Warp arrays: distance [P] (signed), gradient [P] vec3 (d distance / d
    point), closest [P] vec3, face [P] int (-1: none found), barycentric [P] vec3."""

    distance: wp.array
    gradient: wp.array
    closest: wp.array
    face: wp.array
    barycentric: wp.array


def mesh_topology(vertices: np.ndarray, faces: np.ndarray) -> tuple[bool, float]:
    """(closed, signed volume) of a triangle mesh: closed = every edge shared by exactly two faces with opposite
    directions (consistently oriented, no holes); the volume is positive when the faces point outwards."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    directed = edges[:, 0] * (faces.max(initial=0) + 1) + edges[:, 1]
    reverse = edges[:, 1] * (faces.max(initial=0) + 1) + edges[:, 0]
    closed = len(np.unique(directed)) == len(directed) and bool(np.all(np.isin(reverse, directed)))
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    volume = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)
    return closed, volume


SIGN_NAMES = {kernels.SIGN_PARITY: "parity", kernels.SIGN_WINDING: "winding"}


def sign_method(closed: bool) -> int:
    """The sign query a mesh gets: ray-crossing parity where it is closed and consistently oriented, else the
    generalised winding number (robust near holes)."""
    return kernels.SIGN_PARITY if closed else kernels.SIGN_WINDING


class CollisionMesh:
    """A triangle mesh on a device, ready for closest-point and signed-distance queries."""

    def __init__(self, vertices, faces, device: str | None = None, name: str = "mesh"):
        self.device = device_of(vertices, device)
        n_vertices = check_shape("vertices", vertices, ("V", 3))[0]
        n_faces = check_shape("faces", faces, ("F", 3))[0]
        check_finite("vertices", vertices)
        check_indices("faces", faces, n_vertices)
        if not n_faces:
            raise InputError("a collision mesh needs at least one triangle", parameter="faces")
        faces_host = to_host(faces, np.int64)
        closed, volume = mesh_topology(to_host(vertices, np.float64), faces_host)
        if closed and volume < 0:
            raise InputError(f"{name}: the faces point inwards (signed volume {volume:.3g} m^3 < 0), so inside and "
                             "outside would swap; reverse their order (faces[:, ::-1])")
        if not closed:
            warnings.warn(f"{name}: the mesh is not closed and consistently oriented; signed distances take their "
                          "sign from the generalised winding number, uncertain near its holes", stacklevel=2)
        self.closed = closed
        self.sign_method = sign_method(closed)
        self.n_vertices = n_vertices
        self.faces = wp.array(faces_host.astype(np.int32), dtype=wp.int32, device=self.device)
        points = wp.clone(to_warp("vertices", vertices, wp.vec3, self.device))
        self.mesh = wp.Mesh(points=points, indices=self.faces.flatten(), support_winding_number=not closed)
        low, high = (f(to_host(vertices, np.float64), axis=0) for f in (np.min, np.max))
        margin = 0.5 * (high - low).max() + 1e-9  # the Morton grid: the mesh's box, half its size around it
        self.order_lower, self.order_cells = wp.vec3(*(low - margin)), 1024.0 / float((high - low).max() + 2 * margin)

    @property
    def sign(self) -> str:
        """Which sign query runs: "parity" (closed meshes) or "winding" (open meshes)."""
        return SIGN_NAMES[self.sign_method]

    def update(self, vertices) -> None:
        """Move the vertices (same topology) and refit the BVH in place."""
        check_shape("vertices", vertices, (self.n_vertices, 3))
        wp.copy(self.mesh.points, to_warp("vertices", vertices, wp.vec3, self.device))
        self.mesh.refit()

    def spatial_order(self, points: wp.array) -> wp.array:
        """The points' indices sorted by Morton code over the mesh's surroundings (``kernels.morton_codes``)."""
        n = points.shape[0]
        codes = wp.empty(2 * n, dtype=wp.int32, device=self.device)  # radix_sort_pairs needs twice the room
        index = wp.empty(2 * n, dtype=wp.int32, device=self.device)
        wp.launch(kernels.morton_codes, dim=n, inputs=[points, self.order_lower, self.order_cells],
                  outputs=[codes, index], device=self.device)
        wp.utils.radix_sort_pairs(codes, index, n)
        return index[:n]

    def _query(self, points: wp.array, max_distance: float = FAR, sort: bool | None = None) -> Query:
        """The query of every point; ``sort`` (default: on CUDA from ``SORTED_QUERY_MIN_POINTS`` points, outside
        graph captures) runs the points in Morton order, so that the threads of a warp walk the same BVH nodes
        (3.0x faster for 10^7 points on an H200); the results are the same either way."""
        n = points.shape[0]
        q = Query(*(wp.empty(n, dtype=dt, device=self.device)
                    for dt in (wp.float32, wp.vec3, wp.vec3, wp.int32, wp.vec3)))
        outputs = [q.distance, q.gradient, q.closest, q.face, q.barycentric]
        if sort is None:  # not while a CUDA graph is captured: the sort's scratch memory is not graph-owned
            sort = wp.get_device(self.device).is_cuda and n >= SORTED_QUERY_MIN_POINTS and \
                not wp.get_stream(self.device).is_capturing
        if sort and n:
            wp.launch(kernels.mesh_signed_distance, dim=n, inputs=[self.mesh.id, self.sign_method, points,
                      float(max_distance), self.spatial_order(points)], outputs=outputs, device=self.device)
            return q
        no_order = wp.empty(0, dtype=wp.int32, device=self.device)

        def launch(lo: int, hi: int) -> None:
            wp.launch(kernels.mesh_signed_distance, dim=hi - lo,
                      inputs=[self.mesh.id, self.sign_method, points[lo:hi], float(max_distance), no_order],
                      outputs=[a[lo:hi] for a in outputs],
                      device=self.device)

        run_ranges(launch_ranges(self.device, n), launch)
        return q

    def query(self, points, max_distance: float = FAR) -> Query:
        """The closest-point query of ``points [P, 3]`` (any kind) as Warp arrays (not differentiable).

        Points farther than ``max_distance`` from the surface find nothing (face -1, distance ``max_distance``,
        gradient 0): a short radius makes the query of far points cheap (the BVH prunes them early)."""
        check_shape("points", points, ("P", 3))
        check_finite("points", points)
        if not max_distance > 0:
            raise InputError(f"must be positive, got {max_distance}", parameter="max_distance")
        return self._query(to_warp("points", points, wp.vec3, self.device), max_distance)

    def _per_point(self, points, vertices, tape, value_of):
        """Run a per-point value ``value_of(rec, query) -> (value [P], d value / d point [P] vec3)`` on
        ``points`` (and ``vertices``, refitting the mesh to them), differentiable through both."""
        check_shape("points", points, ("P", 3))
        inputs, dtypes = {"points": points}, {"points": wp.vec3}
        if vertices is not None:
            check_shape("vertices", vertices, (self.n_vertices, 3))
            inputs["vertices"], dtypes["vertices"] = vertices, wp.vec3

        def op(rec: Recorder, p_wp: wp.array, v_wp: wp.array | None = None):
            if v_wp is not None:
                wp.copy(self.mesh.points, v_wp)
                self.mesh.refit()
            q = self._query(p_wp)
            value, value_grad = value_of(rec, q)

            def backward():
                with_v = v_wp is not None and v_wp.grad is not None
                if (p_wp.grad is None and not with_v) or not p_wp.shape[0]:
                    return
                empty = wp.empty(0, dtype=wp.vec3, device=self.device)
                wp.launch(kernels.point_value_backward, dim=p_wp.shape[0],
                          inputs=[value.grad, value_grad, self.faces.reshape((-1, 3)), q.face, q.barycentric,
                                  int(p_wp.grad is not None), int(with_v)],
                          outputs=[p_wp.grad if p_wp.grad is not None else empty, v_wp.grad if with_v else empty],
                          device=self.device)

            rec.backward(backward, [p_wp, v_wp, value])
            return value, value_grad

        return apply(op, inputs, dtypes, self.device, tape=tape, nondiff=(1,))

    def signed_distance(self, points, vertices=None, tape: wp.Tape | None = None):
        """Signed distance ``[P]`` of each point (negative inside); same kind as ``points``."""
        def value_of(rec, q):
            distance = rec.alloc(q.distance.shape[0], wp.float32)
            wp.copy(distance, q.distance)
            return distance, q.gradient

        return self._per_point(points, vertices, tape, value_of)[0]

    def penalty_values(self, points, mode: int, threshold: float = DEFAULT_CLEARANCE,
                       steepness: float = DEFAULT_STEEPNESS, vertices=None, tape: wp.Tape | None = None):
        """``(value [P], grad [P, 3])`` of a per-point penalty on the signed distance (see ``penalty``)."""
        if threshold < 0 or steepness <= 0:
            raise InputError(f"threshold must be >= 0 and steepness > 0, got {threshold} and {steepness}")

        def value_of(rec, q):
            n = q.distance.shape[0]
            value = rec.alloc(n, wp.float32)
            grad = wp.empty(n, dtype=wp.vec3, device=self.device)
            if n:
                wp.launch(kernels.point_penalty, dim=n, inputs=[q.distance, q.gradient, mode, float(threshold),
                          float(steepness)], outputs=[value, grad], device=self.device)
            return value, grad

        return self._per_point(points, vertices, tape, value_of)

    def penalty(self, points, mode: int, threshold: float = DEFAULT_CLEARANCE, steepness: float = DEFAULT_STEEPNESS,
                vertices=None, tape: wp.Tape | None = None):
        """``(loss, grad [P, 3])``: the per-point penalty summed over points (a float for numpy input, a scalar
        tensor for torch, a [1] array for Warp) and its closed-form gradient w.r.t. each point."""
        value, grad = self.penalty_values(points, mode, threshold, steepness, vertices, tape)
        return total(value, tape), grad

    def penalty_hessian(self, points, mode: int, threshold: float = DEFAULT_CLEARANCE,
                        steepness: float = DEFAULT_STEEPNESS):
        """Per-point Hessians ``[P, 3, 3]`` of the penalty (see ``kernels.collision.point_penalty_hessian``)."""
        q = self.query(points)
        n = q.distance.shape[0]
        out = wp.empty(n, dtype=wp.mat33, device=self.device)
        if n:
            wp.launch(kernels.point_penalty_hessian, dim=n, inputs=[q.distance, q.gradient, mode, float(threshold),
                      float(steepness)], outputs=[out], device=self.device)
        kind = kind_of(points)
        return out.numpy() if kind == "numpy" else (out if kind == "warp" else wp.to_torch(out, requires_grad=False))

    def contact_attraction(self, points, weights=None):
        """``(loss, grad [P, 3])`` with loss = sum_k w_k ||p_k - a_k||^2, a_k the nearest surface point (held
        fixed, so the gradient is 2 w_k (p_k - a_k)); same kind as ``points`` (torch: differentiable)."""
        q = self.query(points)
        kind = kind_of(points)
        n = q.distance.shape[0]
        if kind == "torch":
            import torch

            closest = wp.to_torch(q.closest, requires_grad=False).to(points.dtype)
            w = torch.ones(n, dtype=points.dtype, device=points.device) if weights is None else weights
            check_shape("weights", w, (n,))
            diff = points - closest
            return (w * (diff * diff).sum(dim=1)).sum(), (2.0 * w[:, None] * diff).detach()
        p = to_host(points, np.float64)
        w = np.ones(n) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
        check_shape("weights", w, (n,))
        diff = p - q.closest.numpy()
        loss, grad = float(np.sum(w * np.sum(diff * diff, axis=1))), 2.0 * w[:, None] * diff
        if kind == "warp":
            return (wp.array([loss], dtype=wp.float32, device=self.device),
                    wp.array(grad.astype(np.float32), dtype=wp.vec3, device=self.device))
        return loss, grad


def total(values, tape: wp.Tape | None = None):
    """The sum of per-point values: a float (numpy), a scalar tensor (torch, differentiable) or a [1] Warp array
    (recorded on ``tape`` when the values carry gradients)."""
    kind = kind_of(values)
    if kind == "numpy":
        return float(np.asarray(values, dtype=np.float64).sum())
    if kind == "torch":
        return values.sum()
    out = wp.zeros(1, dtype=wp.float32, device=values.device, requires_grad=values.requires_grad)
    if values.shape[0]:
        wp.launch(kernels.sum_values, dim=values.shape[0], inputs=[values], outputs=[out], device=values.device,
                  record_tape=False)
        if tape is not None and values.requires_grad:
            tape.record_launch(kernels.sum_values, values.shape[0], 0, [values], [out], values.device)
    return out


def signed_distance(vertices, faces, points, *, device: str | None = None):
    """Signed distance ``[P]`` of ``points`` to the mesh (negative inside)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).signed_distance(points)


def penetration(vertices, faces, points, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = sum_p [-d_p]_+^2: points inside the mesh (RoboEdit supp. §A.2)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).penalty(points, PENETRATION)


def clearance(vertices, faces, points, threshold: float = DEFAULT_CLEARANCE, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = sum_p [threshold - d_p]_+^2: points closer than ``threshold``
    (RoboEdit supp. §A.2)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).penalty(points, CLEARANCE, threshold=threshold)


def sigmoid_contact(vertices, faces, points, steepness: float = DEFAULT_STEEPNESS, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = -sum_p (1 + exp(-k d_p))^-1 (Pokhariya, thesis, eq. 3.8)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).penalty(points, SIGMOID, steepness=steepness)


def contact_attraction(vertices, faces, points, weights=None, *, device: str | None = None):
    """``(loss, grad [P, 3])`` with loss = sum_k w_k ||p_k - a_k||^2, a_k the nearest surface point (held fixed)."""
    return CollisionMesh(vertices, faces, device or device_of(points)).contact_attraction(points, weights)
