"""Reconstruction metrics: PSNR and SSIM of rendered views, Chamfer distance between surfaces.

SSIM is Wang et al. (2004) with an 11-tap Gaussian window of sigma 1.5, written in numpy (what
``skimage.metrics.structural_similarity(..., gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
data_range=1, channel_axis=-1)`` computes, against which it is tested) so the package needs no image library.
"""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError

SSIM_SIGMA = 1.5
SSIM_TRUNCATE = 3.5  # window radius int(3.5 * 1.5 + 0.5) = 5: 11 taps
SSIM_K1, SSIM_K2 = 0.01, 0.03


def _images(a, b) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape != b.shape or a.ndim not in (2, 3):
        raise InputError(f"images: expected two [H, W] or [H, W, C] images of one shape, got {list(a.shape)} and "
                         f"{list(b.shape)}")
    return (a[..., None], b[..., None]) if a.ndim == 2 else (a, b)


def psnr(image, reference, mask=None) -> float:
    """10 log10(1 / MSE) in dB of images in [0, 1] (inf when equal); ``mask [H, W]`` restricts the pixels."""
    a, b = _images(image, reference)
    error = (a - b) ** 2
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != a.shape[:2]:
            raise InputError(f"expected shape {list(a.shape[:2])}, got {list(mask.shape)}", parameter="mask")
        error = error[mask]
    mse = float(error.mean()) if error.size else 0.0
    return float("inf") if mse == 0 else float(-10.0 * np.log10(mse))


def _gaussian_filter(x: np.ndarray) -> np.ndarray:
    """Separable Gaussian blur of each channel of ``x [H, W, C]`` with mirrored borders (``d c b a | a b c d``)."""
    radius = int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5)
    taps = np.exp(-0.5 * (np.arange(-radius, radius + 1) / SSIM_SIGMA) ** 2)
    taps /= taps.sum()
    for axis in (0, 1):
        pad = [(0, 0)] * x.ndim
        pad[axis] = (radius, radius)
        padded = np.pad(x, pad, mode="symmetric")
        n = x.shape[axis]
        x = sum(w * np.take(padded, np.arange(k, k + n), axis=axis) for k, w in enumerate(taps))
    return x


def ssim(image, reference) -> float:
    """Mean structural similarity of images in [0, 1] over channels and pixels (the border of half a window
    excluded, as skimage does)."""
    a, b = _images(image, reference)
    radius = int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5)
    if min(a.shape[:2]) < 2 * radius + 1:
        raise InputError(f"images: SSIM needs at least {2 * radius + 1} x {2 * radius + 1} pixels, "
                         f"got {a.shape[1]} x {a.shape[0]}")
    c1, c2 = SSIM_K1 ** 2, SSIM_K2 ** 2
    mu_a, mu_b = _gaussian_filter(a), _gaussian_filter(b)
    var_a = _gaussian_filter(a * a) - mu_a ** 2
    var_b = _gaussian_filter(b * b) - mu_b ** 2
    cov = _gaussian_filter(a * b) - mu_a * mu_b
    index = ((2 * mu_a * mu_b + c1) * (2 * cov + c2)) / ((mu_a ** 2 + mu_b ** 2 + c1) * (var_a + var_b + c2))
    return float(index[radius:-radius, radius:-radius].mean())


def visible_surface_samples(mesh, count: int, seed: int = 0) -> np.ndarray:
    """About ``count`` points ``[P, 3]`` spread over the outer surface of ``mesh``: each connected part is
    sampled by its area, and samples inside another closed part (overlapping link meshes) are dropped, so what
    remains lies on the union's boundary."""
    import trimesh

    parts = mesh.split(only_watertight=False)
    if len(parts) < 2:
        return trimesh.sample.sample_surface_even(mesh, count, seed=seed)[0]
    solids = [(k, _collision_mesh(p)) for k, p in enumerate(parts) if p.is_watertight]
    total = sum(p.area for p in parts)
    kept = []
    for k, part in enumerate(parts):
        points = trimesh.sample.sample_surface_even(part, max(1, round(count * part.area / total)), seed=seed + k)[0]
        inside = np.zeros(len(points), dtype=bool)
        for j, solid in solids:
            if j != k:
                inside |= solid.signed_distance(points) < -1e-6
        kept.append(points[~inside])
    return np.concatenate(kept)


def _collision_mesh(mesh):
    import warnings

    from pchands_warp.physics.collision import CollisionMesh

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an open surface is fine where only unsigned distances are used
        return CollisionMesh(mesh.vertices, mesh.faces)


def surface_distances(points, mesh) -> np.ndarray:
    """Unsigned distance ``[P]`` of ``points [P, 3]`` to the surface of ``mesh`` (Warp's BVH)."""
    return np.abs(_collision_mesh(mesh).signed_distance(np.asarray(points, dtype=np.float64)))


def chamfer_distance(mesh, reference, count: int = 50_000, seed: int = 0) -> float:
    """Symmetric mean surface distance (m): the mean of (points of ``mesh`` to the ``reference`` surface) and
    (points of the reference's outer surface to ``mesh``), ``count`` area-uniform samples each."""
    import trimesh

    if not len(mesh.faces):
        return float("inf")
    ours = trimesh.sample.sample_surface_even(mesh, count, seed=seed)[0]
    theirs = visible_surface_samples(reference, count, seed=seed)
    return float(0.5 * (surface_distances(ours, reference).mean() + surface_distances(theirs, mesh).mean()))
