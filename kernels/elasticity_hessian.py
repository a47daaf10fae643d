"""Tetrahedral elasticity Hessians: 12 x 12 blocks of the stable Neo-Hookean and volumetric ARAP energies, with
their projection onto the PSD cone (Warp kernels only).

A module of its own so that energy + gradient users (registration, Adam) never build it. Its fixed 9 x 9 loops
stay loops (``max_unroll`` 1): unrolled body by body they made a CUDA build of minutes.
Hessians: H_12 = V C^T (d^2 psi / dF^2) C with C = d vec(F) / d x (rows of B, and minus their sum for x_0).
"""

import warp as wp

from pchands_warp.kernels.elasticity import NUMERICAL_FLOOR, cofactor, rotation_svd, tet_shape

wp.set_module_options({"max_unroll": 1})

mat99 = wp.types.matrix(shape=(9, 9), dtype=wp.float32)  # d^2 psi / dF^2, rows and columns vec(F)_(3a + j)
JACOBI_SWEEPS = wp.constant(12)


@wp.func
def levi_civita(i: int, j: int, k: int) -> float:
    return float((i - j) * (j - k) * (k - i)) / 2.0


@wp.func
def shape_column(dm_inv: wp.mat33, k: int, j: int) -> float:
    """d F[a, j] / d x_k[a]: row k - 1 of B for k >= 1, minus their sum for k = 0."""
    if k == 0:
        return -(dm_inv[0, j] + dm_inv[1, j] + dm_inv[2, j])
    return dm_inv[k - 1, j]


@wp.func
def neo_hookean_hf(f: wp.mat33, mu: float, lam: float) -> mat99:
    """d^2 psi / dF_aj dF_bm = mu (1 - 1/(I_C+1)) d_ab d_jm + 2 mu/(I_C+1)^2 F_aj F_bm + lam g_aj g_bm
    + lam (J - alpha) e_abc e_jmn F_cn, g = dJ/dF (Smith et al. 2018)."""
    ic = wp.ddot(f, f)
    alpha = 1.0 + mu / lam - mu / (4.0 * lam)
    g = cofactor(f)
    stretch = lam * (wp.determinant(f) - alpha)
    h = mat99()
    for a in range(3):
        for j in range(3):
            for b in range(3):
                for m in range(3):
                    value = 2.0 * mu / ((ic + 1.0) * (ic + 1.0)) * f[a, j] * f[b, m] + lam * g[a, j] * g[b, m]
                    if a == b and j == m:
                        value += mu * (1.0 - 1.0 / (ic + 1.0))
                    for c in range(3):
                        for n in range(3):
                            value += stretch * levi_civita(a, b, c) * levi_civita(j, m, n) * f[c, n]
                    h[3 * a + j, 3 * b + m] = value
    return h


@wp.func
def project_psd(h: mat99) -> mat99:
    """The nearest positive semi-definite matrix: cyclic Jacobi eigen-decomposition, negative eigenvalues set to 0
    (Warp has no 9 x 9 eigensolver)."""
    a = h
    v = wp.identity(n=9, dtype=float)
    for _sweep in range(JACOBI_SWEEPS):
        for p in range(8):
            for q in range(p + 1, 9):
                apq = a[p, q]
                if wp.abs(apq) > 1.0e-12 * (wp.abs(a[p, p]) + wp.abs(a[q, q])) + 1.0e-30:
                    theta = 0.5 * (a[q, q] - a[p, p]) / apq
                    tan = wp.sign(theta) / (wp.abs(theta) + wp.sqrt(theta * theta + 1.0))
                    if theta == 0.0:
                        tan = 1.0
                    c = 1.0 / wp.sqrt(tan * tan + 1.0)
                    s = tan * c
                    for k in range(9):  # A <- J^T A J, columns then rows
                        akp = a[k, p]
                        akq = a[k, q]
                        a[k, p] = c * akp - s * akq
                        a[k, q] = s * akp + c * akq
                    for k in range(9):
                        apk = a[p, k]
                        aqk = a[q, k]
                        a[p, k] = c * apk - s * aqk
                        a[q, k] = s * apk + c * aqk
                    for k in range(9):
                        vkp = v[k, p]
                        vkq = v[k, q]
                        v[k, p] = c * vkp - s * vkq
                        v[k, q] = s * vkp + c * vkq
    out = mat99()
    for i in range(9):
        for j in range(9):
            total = float(0.0)
            for k in range(9):
                total += v[i, k] * wp.max(a[k, k], 0.0) * v[j, k]
            out[i, j] = total
    return out


@wp.func
def store_tet_hessian(hessian: wp.array3d(dtype=float), t: int, h: mat99, dm_inv: wp.mat33, volume: float):
    """hessian[t, 3k + a, 3n + b] = V sum_jm h[(a, j), (b, m)] dF_aj/dx_k dF_bm/dx_n (C^T H_F C)."""
    for k in range(4):
        for n in range(4):
            for a in range(3):
                for b in range(3):
                    total = float(0.0)
                    for j in range(3):
                        for m in range(3):
                            total += h[3 * a + j, 3 * b + m] * shape_column(dm_inv, k, j) * shape_column(dm_inv, n, m)
                    hessian[t, 3 * k + a, 3 * n + b] = volume * total


@wp.kernel(enable_backward=False)
def neo_hookean_hessian(
    x: wp.array(dtype=wp.vec3),
    tets: wp.array(dtype=wp.vec4i),
    dm_inv: wp.array(dtype=wp.mat33),
    volume: wp.array(dtype=float),
    mu: wp.array(dtype=float),
    lam: wp.array(dtype=float),
    project_spd: int,
    # Data out:
    hessian: wp.array3d(dtype=float),
):
    """One thread per tet: its 12 x 12 block, with d^2 psi / dF^2 projected onto the PSD cone when asked (which
    makes the block PSD: C has full row rank)."""
    t = wp.tid()
    h = neo_hookean_hf(tet_shape(x, tets[t]) * dm_inv[t], mu[t], lam[t])
    if project_spd != 0:
        h = project_psd(h)
    store_tet_hessian(hessian, t, h, dm_inv[t], volume[t])


@wp.func
def twist(u: wp.mat33, v: wp.mat33, axis: int) -> wp.mat33:
    """Unit twist mode U K_axis V^T / sqrt(2) of the rotation about ``axis`` (Smith et al. 2019)."""
    k = wp.mat33(0.0)
    if axis == 0:
        k = wp.mat33(0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0)
    elif axis == 1:
        k = wp.mat33(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0)
    else:
        k = wp.mat33(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return (u * k * wp.transpose(v)) / wp.sqrt(2.0)


@wp.func
def twist_shift(pair_sum: float) -> float:
    """lambda_k - 2 = -4 / (s_i + s_j); the sum is kept a floor away from 0, where it is singular."""
    safe = pair_sum
    if wp.abs(safe) < NUMERICAL_FLOOR:
        safe = NUMERICAL_FLOOR
    return -4.0 / safe


@wp.kernel(enable_backward=False)
def arap_hessian(
    x: wp.array(dtype=wp.vec3),
    tets: wp.array(dtype=wp.vec4i),
    dm_inv: wp.array(dtype=wp.mat33),
    volume: wp.array(dtype=float),
    project_spd: int,
    # Data out:
    hessian: wp.array3d(dtype=float),
):
    """One thread per tet: d^2 psi / dF^2 = 2 I_9 + sum_k (lambda_k - 2) t_k t_k^T with twist eigenvalues
    lambda_k = 2 - 4 / (s_i + s_j) (Smith et al. 2019); projection clamps them at 0."""
    t = wp.tid()
    u, s, v = rotation_svd(tet_shape(x, tets[t]) * dm_inv[t])
    shifts = wp.vec3(twist_shift(s[1] + s[2]), twist_shift(s[0] + s[2]), twist_shift(s[0] + s[1]))
    h = mat99()
    for k in range(3):
        tk = twist(u, v, k)
        c = shifts[k]
        if project_spd != 0:
            c = wp.max(c, -2.0)
        for a in range(3):
            for j in range(3):
                for b in range(3):
                    for m in range(3):
                        h[3 * a + j, 3 * b + m] = h[3 * a + j, 3 * b + m] + c * tk[a, j] * tk[b, m]
    for i in range(9):
        h[i, i] = h[i, i] + 2.0
    store_tet_hessian(hessian, t, h, dm_inv[t], volume[t])
