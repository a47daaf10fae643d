"""Volume-rendering transmittance, weights and compositing along rays (Warp kernels only).

Samples are packed: ray ``r`` owns samples ``offsets[r] : offsets[r + 1]`` in depth order (a dense
``[R, S]`` layout is the special case ``offsets[r] = r * S``). Two ways to the weights, with the same maths:

- per ray (``ray_weights``, ``volume_weights_backward``): one thread walks a ray, carrying T in a register, and
  a reverse walk carries the adjoint (Pokhariya, thesis, eqs. 2.2-2.3). Fewest operations; the CPU path.
- per ray in a block (``ray_weights_tiled``, ``volume_weights_backward_tiled``, launched with
  ``wp.launch_tiled``): log T_i = sum_{j<i} log(1 - alpha_j) is a block-wide scan (``wp.tile_scan_inclusive``)
  over chunks of ``RAY_BLOCK`` samples, carrying each chunk's total; the backward is the same scan of the adjoint
  terms read as a suffix sum. Neighbouring threads touch neighbouring samples, so loads and stores coalesce, and
  the sums stay within a ray; the CUDA path (as nerfacc scans packed rays per ray).

The compositing kernels keep transmittance in an output array read back for the next sample, so Warp's
generated adjoint (which replays the loop in reverse) carries their gradients along the ray.
"""

import warp as wp

FIELD_ADDITIVE = wp.constant(0)
FIELD_MIXTURE = wp.constant(1)
PENALTY_NEAR = wp.constant(0)
PENALTY_FAR = wp.constant(1)
RAY_BLOCK = 64  # threads per ray of the tiled kernels (fastest of 32-256 on an H200 for 100-sample rays), also
# the module's block size, so one build serves tiled and plain launches
wp.set_module_options({"block_dim": RAY_BLOCK})
LOG_T_FLOOR = wp.constant(-50.0)  # log(1 - alpha) per sample is clamped here: T below e^-50 counts as 0


@wp.func
def non_negative(value: float) -> float:
    """max(value, 0) whose generated adjoint passes the gradient at 0 (wp.max would send it to the constant)."""
    return wp.where(value < 0.0, 0.0, value)


@wp.func
def sample_opacity(value: float, delta: float, use_alpha: int) -> float:
    """alpha_i = 1 - exp(-sigma_i * delta_i) (Pokhariya, thesis, eq. 3.1), or a given alpha; clamped into [0, 1]."""
    if use_alpha != 0:
        return wp.clamp(value, 0.0, 1.0)
    return 1.0 - wp.exp(-wp.max(value, 0.0) * wp.max(delta, 0.0))


@wp.kernel(enable_backward=False)
def ray_weights(
    offsets: wp.array(dtype=int),
    values: wp.array(dtype=float),
    delta: wp.array(dtype=float),
    use_alpha: int,
    min_transmittance: float,
    # Data out:
    weights: wp.array(dtype=float),
    transmittance: wp.array(dtype=float),
):
    """T_i = prod_{j<i} (1 - alpha_j) = exp(-sum_{j<i} sigma_j delta_j) (Pokhariya, thesis, eq. 2.3) and w_i = T_i
    alpha_i (eq. 2.2), T carried in a register along the ray; samples with T_i below ``min_transmittance`` get w_i = 0
    (early termination; 0 disables it)."""
    r = wp.tid()
    i = offsets[r]
    end = offsets[r + 1]
    t = float(1.0)
    while i < end:
        alpha = sample_opacity(values[i], delta[i], use_alpha)
        transmittance[i] = t
        weights[i] = wp.where(t < min_transmittance, 0.0, t * alpha)
        t = t * (1.0 - alpha)
        i += 1


@wp.kernel(enable_backward=False)
def dense_offsets(
    samples: int,
    # Data out:
    offsets: wp.array(dtype=int),
):
    """offsets[r] = r * samples (launched over R + 1): the packed offsets of a dense [R, S] layout."""
    r = wp.tid()
    offsets[r] = r * samples


@wp.kernel(enable_backward=False)
def sample_rays(
    offsets: wp.array(dtype=int),
    # Data out:
    sample_ray: wp.array(dtype=int),
):
    """sample_ray[i] = r for every sample i of ray r (built once per layout for the per-sample compositing)."""
    r = wp.tid()
    for i in range(offsets[r], offsets[r + 1]):
        sample_ray[i] = r


@wp.func
def log_one_minus_alpha(value: float, delta: float, use_alpha: int) -> float:
    """log(1 - alpha_i): -sigma_i delta_i, or log(1 - alpha) for given alphas; clamped at LOG_T_FLOOR."""
    tau = -wp.max(value, 0.0) * wp.max(delta, 0.0)
    if use_alpha != 0:
        tau = wp.log(wp.max(1.0 - wp.clamp(value, 0.0, 1.0), 1.0e-30))
    return wp.max(tau, LOG_T_FLOOR)


@wp.func
def accumulate_sample_gradient(
    j: int,
    g_tau: float,
    values: wp.array(dtype=float),
    delta: wp.array(dtype=float),
    use_alpha: int,
    min_transmittance: float,
    transmittance: wp.array(dtype=float),
    grad_weights: wp.array(dtype=float),
    grad_values: wp.array(dtype=float),
    grad_delta: wp.array(dtype=float),
):
    """Sample j's gradients from g_tau = dL/dtau_j (the suffix sum of the backward terms u after j) and
    dL/dalpha_j = m_j gw_j T_j; tau = -sigma delta (density: dL/dsigma = delta ((1 - alpha) dL/dalpha - dL/dtau))
    or log(1 - alpha) (alpha: dL/dalpha - dL/dtau / (1 - alpha)); the clamps pass gradients at their bounds, as
    in the per-ray backward."""
    t = transmittance[j]
    g_alpha = wp.where(t < min_transmittance, 0.0, grad_weights[j]) * t
    value = values[j]
    if use_alpha != 0:
        if value >= 0.0 and value <= 1.0:
            keep = 1.0 - value
            if keep > 0.0 and wp.log(keep) > float(LOG_T_FLOOR):
                g_alpha = g_alpha - g_tau / keep
            grad_values[j] += g_alpha
    elif value >= 0.0:
        a = sample_opacity(value, delta[j], use_alpha)
        if -value * delta[j] > float(LOG_T_FLOOR):
            grad_values[j] += delta[j] * ((1.0 - a) * g_alpha - g_tau)
            grad_delta[j] += value * ((1.0 - a) * g_alpha - g_tau)
        else:
            grad_values[j] += delta[j] * (1.0 - a) * g_alpha
            grad_delta[j] += value * (1.0 - a) * g_alpha


@wp.kernel(enable_backward=False)
def volume_weights_backward(
    offsets: wp.array(dtype=int),
    values: wp.array(dtype=float),
    delta: wp.array(dtype=float),
    use_alpha: int,
    min_transmittance: float,
    transmittance: wp.array(dtype=float),
    grad_weights: wp.array(dtype=float),
    grad_transmittance: wp.array(dtype=float),
    # Data out (accumulated):
    grad_values: wp.array(dtype=float),
    grad_delta: wp.array(dtype=float),
):
    """Adjoint of ``sample_alpha`` + ``transmittance_scan``, back to front along each ray. With G_i = dL/dT_i:
    G_i = gT_i + m_i gw_i a_i + G_{i+1} (1 - a_i) and dL/da_i = T_i (m_i gw_i - G_{i+1}), m_i = [T_i >= min];
    da/dsigma = delta (1 - a), da/ddelta = sigma (1 - a) for sigma >= 0; da/dalpha = 1 on [0, 1] (the clamps
    pass gradients at their bounds, as torch's clamp does, so a density of exactly 0 still learns)."""
    r = wp.tid()
    start = offsets[r]
    i = offsets[r + 1] - 1
    g_next = float(0.0)
    while i >= start:
        t = transmittance[i]
        a = sample_opacity(values[i], delta[i], use_alpha)
        gw = wp.where(t < min_transmittance, 0.0, grad_weights[i])
        g_alpha = t * (gw - g_next)
        g_next = grad_transmittance[i] + gw * a + g_next * (1.0 - a)
        if use_alpha != 0:
            if values[i] >= 0.0 and values[i] <= 1.0:
                grad_values[i] += g_alpha
        elif values[i] >= 0.0:
            grad_values[i] += g_alpha * delta[i] * (1.0 - a)
            grad_delta[i] += g_alpha * values[i] * (1.0 - a)
        i -= 1


@wp.kernel(enable_backward=False)
def ray_weights_tiled(
    offsets: wp.array(dtype=int),
    values: wp.array(dtype=float),
    delta: wp.array(dtype=float),
    use_alpha: int,
    min_transmittance: float,
    # Data out:
    weights: wp.array(dtype=float),
    transmittance: wp.array(dtype=float),
):
    """One block per ray (``wp.launch_tiled``): log T_i = sum_{j<i} log(1 - alpha_j) (Pokhariya, thesis, eq. 2.3) as a
    block-wide scan over chunks of ``block_dim`` samples, carrying the chunk totals; neighbouring threads touch
    neighbouring samples, so loads and stores coalesce, and the sum stays within the ray (float32 suffices)."""
    r, lane = wp.tid()
    end = offsets[r + 1]
    base = offsets[r]
    carry = float(0.0)
    while base < end:  # the same trip count for every thread of the block
        i = base + lane
        tau = float(0.0)
        if i < end:
            tau = log_one_minus_alpha(values[i], delta[i], use_alpha)
        scan = wp.tile_scan_inclusive(wp.tile(tau))
        if i < end:
            t = wp.exp(carry + wp.untile(scan) - tau)
            transmittance[i] = t
            weights[i] = wp.where(t < min_transmittance, 0.0, t * sample_opacity(values[i], delta[i], use_alpha))
        carry += scan[wp.block_dim() - 1]
        base += wp.block_dim()


@wp.kernel(enable_backward=False)
def volume_weights_backward_tiled(
    offsets: wp.array(dtype=int),
    values: wp.array(dtype=float),
    delta: wp.array(dtype=float),
    use_alpha: int,
    min_transmittance: float,
    transmittance: wp.array(dtype=float),
    grad_weights: wp.array(dtype=float),
    grad_transmittance: wp.array(dtype=float),
    # Data out (accumulated):
    grad_values: wp.array(dtype=float),
    grad_delta: wp.array(dtype=float),
):
    """One block per ray, chunks back to front: dL/dtau_j = sum_{i > j} u_i with
    u_i = T_i (gT_i + m_i gw_i alpha_i) (a block-wide scan per chunk plus the later chunks' total), then
    ``accumulate_sample_gradient``."""
    r, lane = wp.tid()
    start = offsets[r]
    end = offsets[r + 1]
    base = end - 1 - (end - 1 - start) % wp.block_dim()  # the last chunk's first sample
    carry = float(0.0)
    while base >= start and end > start:
        j = base + lane
        u = float(0.0)
        if j < end:
            t = transmittance[j]
            gw = wp.where(t < min_transmittance, 0.0, grad_weights[j])
            u = t * (grad_transmittance[j] + gw * sample_opacity(values[j], delta[j], use_alpha))
        scan = wp.tile_scan_inclusive(wp.tile(u))
        total = scan[wp.block_dim() - 1]
        if j < end:
            accumulate_sample_gradient(j, carry + total - wp.untile(scan), values, delta, use_alpha,
                                       min_transmittance, transmittance, grad_weights, grad_values, grad_delta)
        carry += total
        base -= wp.block_dim()


@wp.kernel
def composite(
    offsets: wp.array(dtype=int),
    weights: wp.array(dtype=float),
    values: wp.array2d(dtype=float),
    # Data out (zeroed by the caller):
    out: wp.array2d(dtype=float),
):
    """out[r, c] = sum_i w_i v_ic over the samples of ray r (colour, depth or any channel)."""
    r = wp.tid()
    for i in range(offsets[r], offsets[r + 1]):
        for c in range(values.shape[1]):
            out[r, c] += weights[i] * values[i, c]


@wp.kernel
def composite_samples(
    sample_ray: wp.array(dtype=int),
    weights: wp.array(dtype=float),
    values: wp.array2d(dtype=float),
    # Data out (zeroed by the caller):
    out: wp.array2d(dtype=float),
):
    """out[ray(i), c] += w_i v_ic: one thread per sample (coalesced reads; the adds of a ray meet in its row)."""
    i = wp.tid()
    r = sample_ray[i]
    for c in range(values.shape[1]):
        wp.atomic_add(out, r, c, weights[i] * values[i, c])


@wp.kernel
def composite_two_fields(
    offsets: wp.array(dtype=int),
    sigma_a: wp.array(dtype=float),
    color_a: wp.array2d(dtype=float),
    sigma_b: wp.array(dtype=float),
    color_b: wp.array2d(dtype=float),
    delta: wp.array(dtype=float),
    mode: int,
    # Data out (``out`` zeroed by the caller):
    transmittance: wp.array(dtype=float),
    out: wp.array2d(dtype=float),
):
    """Two density fields sharing one transmittance T_i = exp(-sum_{j<i} (sa_j + sb_j) delta_j).

    additive (Pokhariya, thesis, eq. 3.2): C = sum_i T_i ((1 - e^{-sa_i d_i}) ca_i + (1 - e^{-sb_i d_i}) cb_i);
    mixture: C = sum_i T_i (1 - e^{-(sa_i + sb_i) d_i}) (sa_i ca_i + sb_i cb_i) / (sa_i + sb_i).
    """
    r = wp.tid()
    start = offsets[r]
    end = offsets[r + 1]
    if end > start:
        transmittance[start] = 1.0
    for i in range(start, end):
        t = transmittance[i]
        sa = non_negative(sigma_a[i])
        sb = non_negative(sigma_b[i])
        keep = wp.exp(-(sa + sb) * delta[i])
        wa = t * (1.0 - wp.exp(-sa * delta[i]))
        wb = t * (1.0 - wp.exp(-sb * delta[i]))
        if mode == FIELD_MIXTURE:
            total = sa + sb
            wa = 0.0
            wb = 0.0
            if total > 0.0:
                wa = t * (1.0 - keep) * sa / total
                wb = t * (1.0 - keep) * sb / total
        for c in range(color_a.shape[1]):
            out[r, c] += wa * color_a[i, c] + wb * color_b[i, c]
        if i + 1 < end:
            transmittance[i + 1] = t * keep


@wp.func
def penalty_profile(mode: int, t: float, distance: float, scale: float) -> float:
    """near: max(0, 1 - t / distance), the transport cost of weight out of the near field;
    far: exp((t - distance) / scale) - 1 beyond ``distance``, 0 before it."""
    if mode == PENALTY_NEAR:
        return wp.max(1.0 - t / distance, 0.0)
    if t > distance:
        return wp.exp((t - distance) / scale) - 1.0
    return 0.0


@wp.kernel
def weight_penalty(
    offsets: wp.array(dtype=int),
    weights: wp.array(dtype=float),
    t: wp.array(dtype=float),
    mode: int,
    distance: float,
    scale: float,
    # Data out (zeroed by the caller):
    loss: wp.array(dtype=float),
):
    """loss[r] = sum_i w_i psi(t_i) with psi from ``penalty_profile`` (density regularisers of Shen et al. 2026)."""
    r = wp.tid()
    for i in range(offsets[r], offsets[r + 1]):
        loss[r] += weights[i] * penalty_profile(mode, t[i], distance, scale)


@wp.func
def trilinear(grid: wp.array4d(dtype=float), channel: int, p: wp.vec3) -> float:
    """Grid value at continuous index-space point p (clamped to the grid)."""
    nx, ny, nz = grid.shape[0], grid.shape[1], grid.shape[2]
    x = wp.clamp(p[0], 0.0, float(nx - 1))
    y = wp.clamp(p[1], 0.0, float(ny - 1))
    z = wp.clamp(p[2], 0.0, float(nz - 1))
    i = wp.min(int(x), nx - 2)
    j = wp.min(int(y), ny - 2)
    k = wp.min(int(z), nz - 2)
    fx, fy, fz = x - float(i), y - float(j), z - float(k)
    c00 = wp.lerp(grid[i, j, k, channel], grid[i + 1, j, k, channel], fx)
    c10 = wp.lerp(grid[i, j + 1, k, channel], grid[i + 1, j + 1, k, channel], fx)
    c01 = wp.lerp(grid[i, j, k + 1, channel], grid[i + 1, j, k + 1, channel], fx)
    c11 = wp.lerp(grid[i, j + 1, k + 1, channel], grid[i + 1, j + 1, k + 1, channel], fx)
    return wp.lerp(wp.lerp(c00, c10, fy), wp.lerp(c01, c11, fy), fz)


@wp.kernel(enable_backward=False)
def proximity_colors(
    density: wp.array4d(dtype=float),  # [nx, ny, nz, 1]
    colors: wp.array4d(dtype=float),  # [nx, ny, nz, C]
    lower: wp.vec3,
    spacing: wp.vec3,
    points: wp.array(dtype=wp.vec3),
    normals: wp.array(dtype=wp.vec3),
    distance: float,
    n_samples: int,
    # Data out (zeroed by the caller):
    out: wp.array2d(dtype=float),
    opacity: wp.array(dtype=float),
):
    """Colour of each surface point by volume rendering a short ray along -normal, from distance outside to
    distance inside (proximity vertex colours, Shen et al. 2026); ``out`` is normalised by the ray's opacity."""
    v = wp.tid()
    step = 2.0 * distance / float(n_samples)
    for k in range(n_samples):
        x = points[v] + normals[v] * (distance - (float(k) + 0.5) * step)
        index = wp.cw_div(x - lower, spacing)
        t = 1.0 - opacity[v]
        w = t * (1.0 - wp.exp(-wp.max(trilinear(density, 0, index), 0.0) * step))
        opacity[v] = opacity[v] + w
        for c in range(colors.shape[3]):
            out[v, c] += w * trilinear(colors, c, index)
    if opacity[v] > 0.0:
        for c in range(colors.shape[3]):
            out[v, c] = out[v, c] / opacity[v]


# ---- Mesh ray casting and voxel-grid sampling (render.raycast, render.grid; used by capture) ---------------

@wp.kernel(enable_backward=False)
def cast_mesh_rays(
    # Model:
    mesh_ids: wp.array(dtype=wp.uint64),
    vertex_start: wp.array(dtype=int),  # first row of each mesh's vertices in vertex_colors
    vertex_colors: wp.array(dtype=wp.vec3),
    # Data in:
    origins: wp.array(dtype=wp.vec3),
    directions: wp.array(dtype=wp.vec3),  # unit
    background: wp.array(dtype=wp.vec3),
    max_t: float,
    light: wp.vec3,  # unit, towards the light; ignored with headlight
    headlight: int,
    ambient: float,
    # Data out:
    rgb: wp.array(dtype=wp.vec3),
    depth: wp.array(dtype=float),
    hit_mesh: wp.array(dtype=int),
    hit_face: wp.array(dtype=int),
):
    """Closest hit of each ray over all meshes (``wp.mesh_query_ray``), coloured by the barycentric blend of its
    face's vertex colours and Lambert-shaded: c (ambient + (1 - ambient) max(0, n . l)), with n the face normal
    turned towards the camera and l = -d for a headlight. Misses get the background, depth inf and index -1."""
    r = wp.tid()
    o = origins[r]
    d = directions[r]
    best = max_t
    mesh = int(-1)
    face = int(-1)
    u = float(0.0)
    v = float(0.0)
    normal = wp.vec3(0.0, 0.0, 1.0)
    for m in range(mesh_ids.shape[0]):
        query = wp.mesh_query_ray(mesh_ids[m], o, d, best)
        if query.result and query.t < best:
            best = query.t
            mesh = m
            face = query.face
            u = query.u
            v = query.v
            normal = query.normal
    hit_mesh[r] = mesh
    hit_face[r] = face
    if mesh < 0:
        rgb[r] = background[r]
        depth[r] = wp.inf
        return
    mesh_id = mesh_ids[mesh]
    start = vertex_start[mesh]
    c = vertex_colors[start + wp.mesh_get_index(mesh_id, face * 3 + 0)] * u
    c += vertex_colors[start + wp.mesh_get_index(mesh_id, face * 3 + 1)] * v
    c += vertex_colors[start + wp.mesh_get_index(mesh_id, face * 3 + 2)] * (1.0 - u - v)
    n = wp.normalize(normal)
    if wp.dot(n, d) > 0.0:
        n = -n
    to_light = light
    if headlight != 0:
        to_light = -d
    rgb[r] = c * (ambient + (1.0 - ambient) * wp.max(wp.dot(n, to_light), 0.0))
    depth[r] = best


@wp.kernel
def sample_grid(
    # Model:
    grid: wp.array4d(dtype=float),  # [nx, ny, nz, C], nodes on the box corners
    lower: wp.vec3,
    inv_spacing: wp.vec3,
    # Data in:
    points: wp.array(dtype=wp.vec3),
    # Data out:
    values: wp.array2d(dtype=float),  # [N, C]
):
    """Trilinear value of every channel at each point (clamped to the box). Warp's generated adjoint scatters
    the gradient into the 8 surrounding nodes (and into the point inside the box)."""
    i = wp.tid()
    p = wp.cw_mul(points[i] - lower, inv_spacing)
    for c in range(grid.shape[3]):
        values[i, c] = trilinear(grid, c, p)
