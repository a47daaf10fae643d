"""Batched forward kinematics and point Jacobians of kinematic trees (Warp kernels only).

A model is a list of *frames* in topological order (parent index < own index). Frame ``f`` of a
configuration is ``X_f = X_parent(f) * origin_f * J_f(v_f)`` with ``v_f = scale_f * q[dof_f] + offset_f``
(mimic joints share a ``dof``), where ``J_f`` is a rotation about ``axis_f`` through ``pivot_f`` or a
translation along ``axis_f``, both in the frame's own coordinates. Several models can share one
launch: configurations are grouped in contiguous segments, each segment naming its model.
"""

import warp as wp

JOINT_FIXED = wp.constant(-1)
JOINT_REVOLUTE = wp.constant(0)
JOINT_PRISMATIC = wp.constant(1)


@wp.func
def joint_motion(joint_type: int, axis: wp.vec3, pivot: wp.vec3, value: float) -> wp.transform:
    if joint_type == JOINT_REVOLUTE:
        r = wp.quat_from_axis_angle(axis, value)
        return wp.transform(pivot - wp.quat_rotate(r, pivot), r)
    if joint_type == JOINT_PRISMATIC:
        return wp.transform(axis * value, wp.quat_identity())
    return wp.transform_identity()


@wp.func
def find_segment(segment_start: wp.array(dtype=int), config: int) -> int:
    s = int(0)
    while segment_start[s + 1] <= config:
        s += 1
    return s


@wp.kernel
def forward_kinematics(
    # Model:
    model_frame_start: wp.array(dtype=int),
    model_point_start: wp.array(dtype=int),
    frame_parent: wp.array(dtype=int),
    frame_origin: wp.array(dtype=wp.transform),
    joint_type: wp.array(dtype=int),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_pivot: wp.array(dtype=wp.vec3),
    joint_dof: wp.array(dtype=int),
    joint_scale: wp.array(dtype=float),
    joint_offset: wp.array(dtype=float),
    point_frame: wp.array(dtype=int),
    point_offset: wp.array(dtype=wp.vec3),
    # Data in:
    segment_start: wp.array(dtype=int),
    segment_model: wp.array(dtype=int),
    q: wp.array2d(dtype=float),
    # Data out:
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    points: wp.array2d(dtype=wp.vec3),
):
    b = wp.tid()
    m = segment_model[find_segment(segment_start, b)]
    first = model_frame_start[m]
    for f in range(first, model_frame_start[m + 1]):
        local = frame_origin[f]
        if joint_dof[f] >= 0:
            value = joint_scale[f] * q[b, joint_dof[f]] + joint_offset[f]
            local = local * joint_motion(joint_type[f], joint_axis[f], joint_pivot[f], value)
        parent = frame_parent[f]
        if parent >= 0:
            local = wp.transform(frame_pos[b, parent], frame_quat[b, parent]) * local
        frame_pos[b, f - first] = wp.transform_get_translation(local)
        frame_quat[b, f - first] = wp.transform_get_rotation(local)
    first_point = model_point_start[m]
    for p in range(first_point, model_point_start[m + 1]):
        k = point_frame[p]
        points[b, p - first_point] = frame_pos[b, k] + wp.quat_rotate(frame_quat[b, k], point_offset[p])


@wp.func
def accumulate_point_jacobian(
    frame_parent: wp.array(dtype=int),
    joint_type: wp.array(dtype=int),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_pivot: wp.array(dtype=wp.vec3),
    joint_dof: wp.array(dtype=int),
    joint_scale: wp.array(dtype=float),
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    b: int,
    frame: int,
    x: wp.vec3,
    direction: wp.vec3,
    row: int,
    grad: wp.array2d(dtype=float),
):
    """grad[row, :] += direction . d x / d q for the point x moving rigidly with ``frame`` in configuration b
    (geometric Jacobian)."""
    f = frame
    while f >= 0:
        jt = joint_type[f]
        if jt != JOINT_FIXED:
            axis = wp.quat_rotate(frame_quat[b, f], joint_axis[f])
            column = axis
            if jt == JOINT_REVOLUTE:
                pivot = frame_pos[b, f] + wp.quat_rotate(frame_quat[b, f], joint_pivot[f])
                column = wp.cross(axis, x - pivot)
            wp.atomic_add(grad, row, joint_dof[f], joint_scale[f] * wp.dot(direction, column))
        f = frame_parent[f]


@wp.kernel(enable_backward=False)
def point_jacobian(
    # Model (one model, frame indices local):
    frame_parent: wp.array(dtype=int),
    joint_type: wp.array(dtype=int),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_pivot: wp.array(dtype=wp.vec3),
    joint_dof: wp.array(dtype=int),
    joint_scale: wp.array(dtype=float),
    point_frame: wp.array(dtype=int),
    point_offset: wp.array(dtype=wp.vec3),
    # Data in:
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    # Data out (zeroed by the caller): [B * P * 3, dof], a view of the Jacobian [B, P, 3, dof]
    jac: wp.array2d(dtype=float),
):
    """d x_p / d q for every point, one coordinate row at a time (see ``accumulate_point_jacobian``)."""
    b, p = wp.tid()
    f = point_frame[p]
    x = frame_pos[b, f] + wp.quat_rotate(frame_quat[b, f], point_offset[p])
    row = (b * point_frame.shape[0] + p) * 3
    for c in range(3):
        e = wp.vec3(0.0)
        e[c] = 1.0
        accumulate_point_jacobian(frame_parent, joint_type, joint_axis, joint_pivot, joint_dof, joint_scale,
                                  frame_pos, frame_quat, b, f, x, e, row + c, jac)


@wp.kernel
def gather_frames(
    body_frame: wp.array(dtype=int),
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    body_pos: wp.array2d(dtype=wp.vec3),
    body_quat: wp.array2d(dtype=wp.quat),
):
    b, i = wp.tid()
    body_pos[b, i] = frame_pos[b, body_frame[i]]
    body_quat[b, i] = frame_quat[b, body_frame[i]]


@wp.kernel
def attached_points(
    # Model:
    point_frame: wp.array(dtype=int),
    point_offset: wp.array(dtype=wp.vec3),
    # Data in:
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    # Data out:
    points: wp.array2d(dtype=wp.vec3),
):
    """points[b, p] = X_frame(p) * offset_p: points fixed in frames (link surface samples, any point set)."""
    b, p = wp.tid()
    k = point_frame[p]
    points[b, p] = frame_pos[b, k] + wp.quat_rotate(frame_quat[b, k], point_offset[p])


@wp.func
def moving_joint(
    j: int,
    q_value: float,
    joint_pre: wp.array(dtype=wp.transform),
    joint_type: wp.array(dtype=int),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_pivot: wp.array(dtype=wp.vec3),
    joint_scale: wp.array(dtype=float),
    joint_offset: wp.array(dtype=float),
) -> wp.transform:
    """``pre_j * J_j(scale_j q + offset_j)``: moving frame j relative to the moving frame above it."""
    value = joint_scale[j] * q_value + joint_offset[j]
    return joint_pre[j] * joint_motion(joint_type[j], joint_axis[j], joint_pivot[j], value)


@wp.func
def store_target(
    b: int,
    t: int,
    n_frames: int,
    x: wp.transform,
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    points: wp.array2d(dtype=wp.vec3),
):
    """Write target ``t`` of configuration ``b``: a frame pose (t < n_frames) or the point ``t - n_frames``."""
    if t < n_frames:
        frame_pos[b, t] = wp.transform_get_translation(x)
        frame_quat[b, t] = wp.transform_get_rotation(x)
    else:
        points[b, t - n_frames] = wp.transform_get_translation(x)


@wp.kernel(enable_backward=False)
def forward_kinematics_moving(
    # Model (one model, frame indices local):
    moving_frame: wp.array(dtype=int),  # the frames with a joint of their own
    chain_start: wp.array(dtype=int),
    chain_frame: wp.array(dtype=int),  # per moving frame: the moving frames on its root path, top-down
    joint_pre: wp.array(dtype=wp.transform),
    joint_type: wp.array(dtype=int),
    joint_axis: wp.array(dtype=wp.vec3),
    joint_pivot: wp.array(dtype=wp.vec3),
    joint_dof: wp.array(dtype=int),
    joint_scale: wp.array(dtype=float),
    joint_offset: wp.array(dtype=float),
    # Data in:
    q: wp.array2d(dtype=float),
    # Data out:
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
):
    """First of two passes: one thread per (configuration, moving frame) composes ``pre_j * J_j`` down the
    moving frames on its root path, so no thread waits for another. Forward only: see forward_kinematics."""
    b, k = wp.tid()
    x = wp.transform_identity()
    for c in range(chain_start[k], chain_start[k + 1]):
        j = chain_frame[c]
        x = x * moving_joint(j, q[b, joint_dof[j]], joint_pre, joint_type, joint_axis, joint_pivot, joint_scale,
                             joint_offset)
    f = moving_frame[k]
    frame_pos[b, f] = wp.transform_get_translation(x)
    frame_quat[b, f] = wp.transform_get_rotation(x)


@wp.kernel(enable_backward=False)
def forward_kinematics_attached(
    # Model (one model, frame indices local):
    target_id: wp.array(dtype=int),  # a fixed frame (< n_frames) or n_frames + point
    target_anchor: wp.array(dtype=int),  # its moving frame (-1: the root's fixed part)
    target_tail: wp.array(dtype=wp.transform),  # from that frame to the target
    n_frames: int,
    # Data in/out (the moving frames read, the targets written):
    frame_pos: wp.array2d(dtype=wp.vec3),
    frame_quat: wp.array2d(dtype=wp.quat),
    points: wp.array2d(dtype=wp.vec3),
):
    """Second pass: one thread per (configuration, frame without a joint of its own or FK point),
    X_anchor * tail; neighbouring threads read one configuration's frames and write neighbouring outputs."""
    b, k = wp.tid()
    anchor = target_anchor[k]
    x = target_tail[k]
    if anchor >= 0:
        x = wp.transform(frame_pos[b, anchor], frame_quat[b, anchor]) * x
    store_target(b, target_id[k], n_frames, x, frame_pos, frame_quat, points)
