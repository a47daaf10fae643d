"""Collision penalties against triangle meshes (Warp kernels only).

Signed distance is negative inside. Its sign comes from the parity of ray crossings (``SIGN_PARITY``: exact and
fast for closed meshes) or from the generalised winding number (``SIGN_WINDING``: robust where a mesh has holes).
Warp's pseudo-normal sign (``mesh_query_point_sign_normal``) is not used: it flips for points equidistant from
two faces, such as the mid-plane of a box.
Its gradient w.r.t. the query point is the outward face normal where the closest point lies inside a face, else
the unit vector from the closest point (an edge or a vertex); w.r.t. a vertex of the closest face it is
-barycentric weight times that (the closest point's barycentric coordinates are stationary to first order).
"""

import warp as wp

from . import fk

SIGN_WINDING = wp.constant(0)
SIGN_PARITY = wp.constant(1)
PENALTY_PENETRATION = wp.constant(0)
PENALTY_CLEARANCE = wp.constant(1)
PENALTY_SIGMOID = wp.constant(2)


@wp.func
def distance_gradient(mesh: wp.uint64, face: int, u: float, v: float, diff: wp.vec3, sign: float) -> wp.vec3:
    """d signed distance / d point (see the module docstring); the face normal also covers points on the surface."""
    normal = wp.mesh_eval_face_normal(mesh, face)
    length = wp.length(diff)
    inside_face = u > 1.0e-6 and v > 1.0e-6 and 1.0 - u - v > 1.0e-6
    if inside_face or length <= 1.0e-9:
        return normal
    return diff / length * sign


@wp.func
def store_query(
    mesh: wp.uint64,
    query: wp.MeshQueryPoint,
    x: wp.vec3,
    p: int,
    max_distance: float,
    distance: wp.array(dtype=float),
    gradient: wp.array(dtype=wp.vec3),
    closest: wp.array(dtype=wp.vec3),
    face: wp.array(dtype=int),
    barycentric: wp.array(dtype=wp.vec3),
):
    """Write one point's signed distance, its gradient, closest point, face and barycentrics (face -1 and
    ``max_distance`` when nothing lies within it)."""
    if not query.result:
        distance[p] = max_distance
        gradient[p] = wp.vec3(0.0)
        closest[p] = x
        face[p] = -1
        barycentric[p] = wp.vec3(0.0)
        return
    c = wp.mesh_eval_position(mesh, query.face, query.u, query.v)
    diff = x - c
    distance[p] = query.sign * wp.length(diff)
    gradient[p] = distance_gradient(mesh, query.face, query.u, query.v, diff, query.sign)
    closest[p] = c
    face[p] = query.face
    barycentric[p] = wp.vec3(query.u, query.v, 1.0 - query.u - query.v)


@wp.kernel(enable_backward=False)
def morton_codes(
    points: wp.array(dtype=wp.vec3),
    lower: wp.vec3,
    cells_per_metre: float,
    # Data out:
    codes: wp.array(dtype=int),
    index: wp.array(dtype=int),
):
    """A 30-bit Morton (Z-order) code per point over 1024^3 cells from ``lower`` (points outside fall in the
    border cells) and its index: sorted by code, neighbouring queries traverse the BVH alike."""
    p = wp.tid()
    cell = (points[p] - lower) * cells_per_metre
    code = int(0)
    for axis in range(3):
        c = wp.clamp(int(cell[axis]), 0, 1023)
        for bit in range(10):
            code = code | (((c >> bit) & 1) << (3 * bit + axis))
    codes[p] = code
    index[p] = p


@wp.kernel(enable_backward=False)
def mesh_signed_distance(
    mesh: wp.uint64,
    sign_method: int,
    points: wp.array(dtype=wp.vec3),
    max_distance: float,
    order: wp.array(dtype=int),  # the points in query order (empty: as given)
    # Data out:
    distance: wp.array(dtype=float),
    gradient: wp.array(dtype=wp.vec3),
    closest: wp.array(dtype=wp.vec3),
    face: wp.array(dtype=int),
    barycentric: wp.array(dtype=wp.vec3),
):
    p = wp.tid()
    if order.shape[0] > 0:
        p = order[p]
    x = points[p]
    if sign_method == SIGN_PARITY:
        store_query(mesh, wp.mesh_query_point(mesh, x, max_distance), x, p, max_distance, distance, gradient, closest,
                    face, barycentric)
    else:
        store_query(mesh, wp.mesh_query_point_sign_winding_number(mesh, x, max_distance, 2.0, 0.5), x, p,
                    max_distance, distance, gradient, closest, face, barycentric)


@wp.func
def penalty(mode: int, d: float, threshold: float, steepness: float) -> wp.vec2:
    """(value, d value / d d) of one point's penalty on its signed distance d.

    penetration [-d]_+^2; clearance [threshold - d]_+^2 (RoboEdit supp. §A.2); sigmoid contact
    -(1 + exp(-k d))^-1 (Pokhariya, thesis, eq. 3.8)."""
    if mode == PENALTY_PENETRATION:
        s = wp.min(d, 0.0)
        return wp.vec2(s * s, 2.0 * s)
    if mode == PENALTY_CLEARANCE:
        s = wp.max(threshold - d, 0.0)
        return wp.vec2(s * s, -2.0 * s)
    e = wp.exp(-steepness * d)
    sig = 1.0 / (1.0 + e)
    return wp.vec2(-sig, -steepness * e * sig * sig)


@wp.func
def penalty_curvature(mode: int, d: float, threshold: float, steepness: float) -> float:
    """d^2 value / d d^2 of ``penalty``: 2 [d < 0], 2 [d < threshold], or -k^2 s (1 - s)(1 - 2 s) with s the sigmoid."""
    if mode == PENALTY_PENETRATION:
        return wp.where(d < 0.0, 2.0, 0.0)
    if mode == PENALTY_CLEARANCE:
        return wp.where(d < threshold, 2.0, 0.0)
    sig = 1.0 / (1.0 + wp.exp(-steepness * d))
    return -steepness * steepness * sig * (1.0 - sig) * (1.0 - 2.0 * sig)


@wp.kernel(enable_backward=False)
def point_penalty_hessian(
    distance: wp.array(dtype=float),
    gradient: wp.array(dtype=wp.vec3),
    mode: int,
    threshold: float,
    steepness: float,
    # Data out:
    hessian: wp.array(dtype=wp.mat33),
):
    """Per-point 3x3 Hessian v''(d) grad d grad d^T; the v'(d) Hess(d) term is left out: exact where the closest
    point lies inside a face (the distance to a plane has no curvature), Gauss-Newton elsewhere."""
    p = wp.tid()
    hessian[p] = penalty_curvature(mode, distance[p], threshold, steepness) * wp.outer(gradient[p], gradient[p])


@wp.kernel(enable_backward=False)
def point_penalty(
    distance: wp.array(dtype=float),
    gradient: wp.array(dtype=wp.vec3),
    mode: int,
    threshold: float,
    steepness: float,
    # Data out:
    value: wp.array(dtype=float),
    point_grad: wp.array(dtype=wp.vec3),
):
    p = wp.tid()
    v = penalty(mode, distance[p], threshold, steepness)
    value[p] = v[0]
    point_grad[p] = v[1] * gradient[p]


@wp.kernel(enable_backward=False)
def point_value_backward(
    adj_value: wp.array(dtype=float),
    value_grad: wp.array(dtype=wp.vec3),
    faces: wp.array2d(dtype=int),
    face: wp.array(dtype=int),
    barycentric: wp.array(dtype=wp.vec3),
    with_points: int,
    with_vertices: int,
    # Data out (accumulated):
    point_grad: wp.array(dtype=wp.vec3),
    vertex_grad: wp.array(dtype=wp.vec3),
):
    """Backward of a per-point value s_p with d s_p / d x_p = value_grad[p]: dL/dx_p += a_p value_grad[p], and
    dL/dv_k += -b_k a_p value_grad[p] for the three vertices of the point's closest face (a = adj_value)."""
    p = wp.tid()
    g = adj_value[p] * value_grad[p]
    if with_points != 0:
        point_grad[p] = point_grad[p] + g
    f = face[p]
    if with_vertices != 0 and f >= 0:
        b = barycentric[p]
        wp.atomic_add(vertex_grad, faces[f, 0], -b[0] * g)
        wp.atomic_add(vertex_grad, faces[f, 1], -b[1] * g)
        wp.atomic_add(vertex_grad, faces[f, 2], -b[2] * g)


@wp.kernel
def sum_values(values: wp.array(dtype=float), total: wp.array(dtype=float)):
    """total[0] += sum of values (a differentiable reduction)."""
    wp.atomic_add(total, 0, values[wp.tid()])


@wp.kernel(enable_backward=False)
def nearest_within(
    grid: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    queries: wp.array(dtype=wp.vec3),
    radius: float,
    # Data out:
    distance: wp.array(dtype=float),
):
    """Distance from each query to its nearest point within ``radius`` (``distance`` keeps its value, e.g. inf,
    when there is none)."""
    i = wp.tid()
    x = queries[i]
    best = distance[i]
    neighbours = wp.hash_grid_query(grid, x, radius)
    j = int(0)
    while wp.hash_grid_query_next(neighbours, j):
        d = wp.length(x - points[j])
        if d <= radius and d < best:
            best = d
    distance[i] = best


@wp.kernel(enable_backward=False)
def link_pair_penetration(
    # Model (one manipulator, frame indices local):
    frame_parent: wp.array(dtype=int),
    joint_type: wp.array(dtype=int),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_pivot: wp.array(dtype=wp.vec3),
    joint_dof: wp.array(dtype=int),
    joint_scale: wp.array(dtype=float),
    # Items: a vertex of link A's hull tested against link B's hull mesh (in B's frame)
    item_frame_a: wp.array(dtype=int),
    item_point: wp.array(dtype=wp.vec3),
    item_frame_b: wp.array(dtype=int),
    item_mesh_b: wp.array(dtype=wp.uint64),
    item_group: wp.array(dtype=int),
    n_groups: int,
    margin: float,
    max_distance: float,
    sign_method: int,
    # Data in:
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    # Data out (accumulated):
    loss: wp.array(dtype=float),
    grad: wp.array2d(dtype=float),
):
    """loss[row] += [margin - d]_+^2 with d the signed distance of A's vertex to B's hull and
    row = b * n_groups + item_group[k]; grad[row] += its derivative w.r.t. q, through both links' motion:
    dd/dq = n_w . (J_A(x) - J_B(x)). Vertices farther than ``max_distance`` from B's surface are skipped. The sign
    comes from ray parity (closed hulls) or the winding number (``sign_method``)."""
    b, k = wp.tid()
    fa = item_frame_a[k]
    fb = item_frame_b[k]
    x = frame_pos[b, fa] + wp.quat_rotate(frame_quat[b, fa], item_point[k])
    q_b = frame_quat[b, fb]
    local = wp.quat_rotate_inv(q_b, x - frame_pos[b, fb])
    if sign_method == SIGN_PARITY:
        query = wp.mesh_query_point(item_mesh_b[k], local, max_distance)
    else:
        query = wp.mesh_query_point_sign_winding_number(item_mesh_b[k], local, max_distance, 2.0, 0.5)
    if not query.result:
        return
    c = wp.mesh_eval_position(item_mesh_b[k], query.face, query.u, query.v)
    diff = local - c
    length = wp.length(diff)
    d = query.sign * length
    s = margin - d
    if s <= 0.0:
        return
    normal = distance_gradient(item_mesh_b[k], query.face, query.u, query.v, diff, query.sign)
    row = b * n_groups + item_group[k]
    wp.atomic_add(loss, row, s * s)
    direction = -2.0 * s * wp.quat_rotate(q_b, normal)
    fk.accumulate_point_jacobian(frame_parent, joint_type, joint_axis, joint_pivot, joint_dof, joint_scale,
                                 frame_pos, frame_quat, b, fa, x, direction, row, grad)
    fk.accumulate_point_jacobian(frame_parent, joint_type, joint_axis, joint_pivot, joint_dof, joint_scale,
                                 frame_pos, frame_quat, b, fb, x, -direction, row, grad)


@wp.kernel(enable_backward=False)
def accumulate_scaled_rows(
    scale: wp.array(dtype=float),
    rows: wp.array2d(dtype=float),
    # Data out (accumulated):
    out: wp.array2d(dtype=float),
):
    """out[b, j] += scale[b] rows[b, j]: the backward of per-configuration values whose gradients are rows."""
    b, j = wp.tid()
    out[b, j] = out[b, j] + scale[b] * rows[b, j]


# ---- Simulation records: per control tick, targets in and state out on the device -----------------------------
# (the tick index lives on the device, so one captured CUDA graph serves every tick)


@wp.kernel(enable_backward=False)
def load_tick_targets(
    tick: wp.array(dtype=int),  # states recorded so far: the last one is tick[0] - 1, whose targets apply now
    targets: wp.array2d(dtype=float),  # [ticks, coords]
    # Data out:
    joint_target: wp.array(dtype=float),
):
    i = wp.tid()
    joint_target[i] = targets[tick[0] - 1, i]


@wp.kernel(enable_backward=False)
def record_bodies(
    tick: wp.array(dtype=int),
    body_q: wp.array(dtype=wp.transform),
    body_qd: wp.array(dtype=wp.spatial_vector),
    max_linear: float,
    max_angular: float,
    # Data out:
    history: wp.array2d(dtype=wp.transform),  # [ticks + 1, bodies]
    first_bad: wp.array(dtype=int),  # [ticks + 1]: the lowest body index with a NaN or exploding state
):
    """Store every body's pose at this tick and flag a NaN state or a speed past the limits (linear part first)."""
    i = wp.tid()
    t = tick[0]
    x = body_q[i]
    history[t, i] = x
    v = body_qd[i]
    linear = wp.vec3(v[0], v[1], v[2])
    angular = wp.vec3(v[3], v[4], v[5])
    p = wp.transform_get_translation(x)
    r = wp.transform_get_rotation(x)
    finite = wp.isfinite(p) and wp.isfinite(r) and wp.isfinite(linear) and wp.isfinite(angular)
    if not finite or wp.length(linear) > max_linear or wp.length(angular) > max_angular:
        wp.atomic_min(first_bad, t, i)


@wp.kernel(enable_backward=False)
def record_values(
    tick: wp.array(dtype=int),
    values: wp.array(dtype=float),
    # Data out:
    history: wp.array2d(dtype=float),
):
    i = wp.tid()
    history[tick[0], i] = values[i]


@wp.kernel(enable_backward=False)
def record_vectors(
    tick: wp.array(dtype=int),
    values: wp.array(dtype=wp.vec3),
    # Data out:
    history: wp.array2d(dtype=wp.vec3),
):
    i = wp.tid()
    history[tick[0], i] = values[i]


@wp.kernel(enable_backward=False)
def advance_tick(tick: wp.array(dtype=int)):
    tick[0] = tick[0] + 1


# ---------------------------------------------------------------------------------------------------------------
# Nearest points (registration, Shen et al. 2026: template -> target correspondences)


@wp.kernel(enable_backward=False)
def nearest_index_within(
    grid: wp.uint64,
    points: wp.array(dtype=wp.vec3),
    queries: wp.array(dtype=wp.vec3),
    radius: float,
    # Data out:
    index: wp.array(dtype=int),
    distance: wp.array(dtype=float),
):
    """Index of each query's nearest point within ``radius`` (-1 and ``radius`` when there is none; ties go to
    the lower index)."""
    i = wp.tid()
    x = queries[i]
    best = radius
    found = int(-1)
    neighbours = wp.hash_grid_query(grid, x, radius)
    j = int(0)
    while wp.hash_grid_query_next(neighbours, j):
        d = wp.length(x - points[j])
        if d <= radius and (found < 0 or d < best or (d == best and j < found)):
            best = d
            found = j
    index[i] = found
    distance[i] = best
