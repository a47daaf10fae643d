"""Tetrahedral elasticity: deformation gradients, stable Neo-Hookean and volumetric ARAP energies, their
vertex gradients, cell rotations and surface regularisers (Warp kernels only; Hessians in
``elasticity_hessian.py``).

Per tet: D_s = [x1 - x0, x2 - x0, x3 - x0], F = D_s D_m^{-1}, rest volume V = |det D_m| / 6, energy V psi(F).
With B = D_m^{-1} and P = d psi / dF: d E / d x_k = V P B^T e_k (k = 1..3), d E / d x_0 = -sum of those.
"""

import warp as wp

NUMERICAL_FLOOR = wp.constant(1.0e-8)


@wp.func
def tet_shape(x: wp.array(dtype=wp.vec3), tet: wp.vec4i) -> wp.mat33:
    x0 = x[tet[0]]
    return wp.matrix_from_cols(x[tet[1]] - x0, x[tet[2]] - x0, x[tet[3]] - x0)


@wp.kernel(enable_backward=False)
def rest_shapes(
    rest: wp.array(dtype=wp.vec3),
    tets: wp.array(dtype=wp.vec4i),
    # Data out:
    dm_inv: wp.array(dtype=wp.mat33),
    volume: wp.array(dtype=float),
):
    t = wp.tid()
    dm = tet_shape(rest, tets[t])
    volume[t] = wp.abs(wp.determinant(dm)) / 6.0
    dm_inv[t] = wp.inverse(dm)


@wp.func
def rotation_svd(f: wp.mat33):
    """Rotation-variant SVD F = U diag(s) V^T with det U = det V = +1 (a reflection moves into s[2])."""
    u, s, v = wp.svd3(f)
    if wp.determinant(u) < 0.0:
        u = wp.matrix_from_cols(u[:, 0], u[:, 1], -u[:, 2])
        s = wp.vec3(s[0], s[1], -s[2])
    if wp.determinant(v) < 0.0:
        v = wp.matrix_from_cols(v[:, 0], v[:, 1], -v[:, 2])
        s = wp.vec3(s[0], s[1], -s[2])
    return u, s, v


@wp.func
def neo_hookean_psi(f: wp.mat33, mu: float, lam: float) -> float:
    """Stable Neo-Hookean (Smith et al. 2018): mu/2 (I_C - 3) + lam/2 (J - alpha)^2 - mu/2 log(I_C + 1)."""
    ic = wp.ddot(f, f)
    alpha = 1.0 + mu / lam - mu / (4.0 * lam)
    d = wp.determinant(f) - alpha
    return 0.5 * mu * (ic - 3.0) + 0.5 * lam * d * d - 0.5 * mu * wp.log(ic + 1.0)


@wp.func
def cofactor(f: wp.mat33) -> wp.mat33:
    """dJ/dF: columns f1 x f2, f2 x f0, f0 x f1."""
    return wp.matrix_from_cols(wp.cross(f[:, 1], f[:, 2]), wp.cross(f[:, 2], f[:, 0]), wp.cross(f[:, 0], f[:, 1]))


@wp.func
def neo_hookean_stress(f: wp.mat33, mu: float, lam: float) -> wp.mat33:
    """P = mu (1 - 1 / (I_C + 1)) F + lam (J - alpha) dJ/dF."""
    ic = wp.ddot(f, f)
    alpha = 1.0 + mu / lam - mu / (4.0 * lam)
    return mu * (1.0 - 1.0 / (ic + 1.0)) * f + lam * (wp.determinant(f) - alpha) * cofactor(f)


@wp.func
def scatter_gradient(grad: wp.array(dtype=wp.vec3), tet: wp.vec4i, p: wp.mat33, dm_inv: wp.mat33, scale: float):
    h = scale * p * wp.transpose(dm_inv)
    g1 = h[:, 0]
    g2 = h[:, 1]
    g3 = h[:, 2]
    wp.atomic_add(grad, tet[0], -(g1 + g2 + g3))
    wp.atomic_add(grad, tet[1], g1)
    wp.atomic_add(grad, tet[2], g2)
    wp.atomic_add(grad, tet[3], g3)


@wp.kernel(enable_backward=False)
def neo_hookean_energy(
    x: wp.array(dtype=wp.vec3),
    tets: wp.array(dtype=wp.vec4i),
    dm_inv: wp.array(dtype=wp.mat33),
    volume: wp.array(dtype=float),
    mu: wp.array(dtype=float),
    lam: wp.array(dtype=float),
    tet_weight: wp.array(dtype=float),
    # Data out (grad accumulated):
    energy: wp.array(dtype=float),
    grad: wp.array(dtype=wp.vec3),
):
    """energy[t] = V psi(F); grad += tet_weight[t] * d energy[t] / d x."""
    t = wp.tid()
    f = tet_shape(x, tets[t]) * dm_inv[t]
    energy[t] = volume[t] * neo_hookean_psi(f, mu[t], lam[t])
    scatter_gradient(grad, tets[t], neo_hookean_stress(f, mu[t], lam[t]), dm_inv[t], tet_weight[t] * volume[t])


@wp.kernel(enable_backward=False)
def arap_energy(
    x: wp.array(dtype=wp.vec3),
    tets: wp.array(dtype=wp.vec4i),
    dm_inv: wp.array(dtype=wp.mat33),
    volume: wp.array(dtype=float),
    tet_weight: wp.array(dtype=float),
    # Data out (grad accumulated):
    energy: wp.array(dtype=float),
    grad: wp.array(dtype=wp.vec3),
):
    """energy[t] = V ||F - R||_F^2 with R the rotation of F's polar decomposition; P = 2 (F - R)."""
    t = wp.tid()
    f = tet_shape(x, tets[t]) * dm_inv[t]
    u, s, v = rotation_svd(f)
    r = u * wp.transpose(v)
    d = f - r
    energy[t] = volume[t] * wp.ddot(d, d)
    scatter_gradient(grad, tets[t], 2.0 * d, dm_inv[t], tet_weight[t] * volume[t])


@wp.kernel(enable_backward=False)
def cell_rotations(
    rest: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    adjacency_start: wp.array(dtype=int),
    adjacency: wp.array(dtype=int),
    weight: wp.array(dtype=float),
    # Data out:
    rotation: wp.array(dtype=wp.mat33),
):
    """R_i = argmin_R sum_j w_ij ||(x_i - x_j) - R (r_i - r_j)||^2: the polar rotation of
    S_i = sum_j w_ij (x_i - x_j)(r_i - r_j)^T (Sorkine and Alexa 2007)."""
    i = wp.tid()
    s = wp.mat33(0.0)
    for k in range(adjacency_start[i], adjacency_start[i + 1]):
        j = adjacency[k]
        s += weight[k] * wp.outer(x[i] - x[j], rest[i] - rest[j])
    u, sigma, v = rotation_svd(s)
    rotation[i] = u * wp.transpose(v)


@wp.kernel(enable_backward=False)
def surface_arap_energy(
    rest: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    adjacency_start: wp.array(dtype=int),
    adjacency: wp.array(dtype=int),
    weight: wp.array(dtype=float),
    rotation: wp.array(dtype=wp.mat33),
    cell_weight: wp.array(dtype=float),
    # Data out (grad accumulated):
    energy: wp.array(dtype=float),
    grad: wp.array(dtype=wp.vec3),
):
    """Cell energy E_i = sum_j w_ij ||r_ij||^2, r_ij = e_ij - R_i e'_ij (e = x_i - x_j, e' = r_i - r_j); with the
    fitted R_i stationary, grad += c_i dE_i/dx: 2 w_ij r_ij into x_i and -2 w_ij r_ij into x_j (c = cell_weight)."""
    i = wp.tid()
    e_total = float(0.0)
    g = wp.vec3(0.0)
    for k in range(adjacency_start[i], adjacency_start[i + 1]):
        j = adjacency[k]
        r = (x[i] - x[j]) - rotation[i] * (rest[i] - rest[j])
        e_total += weight[k] * wp.dot(r, r)
        contribution = 2.0 * cell_weight[i] * weight[k] * r
        g += contribution
        wp.atomic_add(grad, j, -contribution)
    energy[i] = e_total
    wp.atomic_add(grad, i, g)


@wp.kernel(enable_backward=False)
def laplacian_residual(
    rest: wp.array(dtype=wp.vec3),
    x: wp.array(dtype=wp.vec3),
    adjacency_start: wp.array(dtype=int),
    adjacency: wp.array(dtype=int),
    weight: wp.array(dtype=float),
    cell_weight: wp.array(dtype=float),
    # Data out (grad accumulated):
    energy: wp.array(dtype=float),
    grad: wp.array(dtype=wp.vec3),
):
    """E_i = ||d_i(x) - d_i(rest)||^2 with Laplacian coordinates d_i(p) = p_i - sum_j w_ij p_j / sum_j w_ij;
    grad += c_i dE_i/dx: 2 res_i into x_i and -2 (w_ij / W_i) res_i into x_j (c = cell_weight)."""
    i = wp.tid()
    total = float(0.0)
    for k in range(adjacency_start[i], adjacency_start[i + 1]):
        total += weight[k]
    mean_x = wp.vec3(0.0)
    mean_rest = wp.vec3(0.0)
    for k in range(adjacency_start[i], adjacency_start[i + 1]):
        mean_x += weight[k] * x[adjacency[k]]
        mean_rest += weight[k] * rest[adjacency[k]]
    res = wp.vec3(0.0)
    if total > 0.0:
        res = (x[i] - mean_x / total) - (rest[i] - mean_rest / total)
    energy[i] = wp.dot(res, res)
    wp.atomic_add(grad, i, 2.0 * cell_weight[i] * res)
    for k in range(adjacency_start[i], adjacency_start[i + 1]):
        if total > 0.0:
            wp.atomic_add(grad, adjacency[k], -2.0 * cell_weight[i] * weight[k] / total * res)
