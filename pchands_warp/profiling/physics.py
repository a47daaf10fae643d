"""`pchands profile elastic` and `pchands profile collision`: kernel throughput against baselines timed in the
same process (vectorised numpy for the energies; trimesh for signed distances)."""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import warp as wp

from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.core.timing import best_of
from pchands_warp.physics.collision import SIGN_NAMES, CollisionMesh, mesh_topology, sign_method
from pchands_warp.physics.elastic import TetModel, lame_parameters
from pchands_warp.profiling.bandwidth import PEAK_NOTE, bandwidth, copy_bandwidth
from pchands_warp.profiling.options import PhysicsProfile

DEFAULT_TETS = (10_000, 100_000, 1_000_000)
DEFAULT_POINTS = (1_000, 100_000, 1_000_000, 10_000_000)
CPU_DEFAULT_POINTS = (1_000, 10_000, 100_000)  # winding-number queries take ~15 us a point on one core
NUMPY_MAX_TETS = 1_000_000
TRIMESH_MAX_POINTS = 10_000
QUERY_BYTES_PER_POINT = 56  # the point in; distance, gradient, closest point, face and barycentrics out


def tet_grid(n_tets: int) -> tuple[np.ndarray, np.ndarray]:
    """A cube lattice split into 6 tets per cell with at least ``n_tets`` tets."""
    cells = int(np.ceil((n_tets / 6) ** (1 / 3)))
    ax = np.arange(cells + 1) / cells
    nodes = np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)
    idx = np.arange((cells + 1) ** 3).reshape(cells + 1, cells + 1, cells + 1)
    c = [idx[i:i + cells or None, j:j + cells or None, k:k + cells or None].ravel()
         for i in (0, 1) for j in (0, 1) for k in (0, 1)]
    v = dict(zip(range(8), c))  # corner (i, j, k) -> 4i + 2j + k
    split = [[0, 4, 6, 7], [0, 6, 2, 7], [0, 2, 3, 7], [0, 3, 1, 7], [0, 1, 5, 7], [0, 5, 4, 7]]
    tets = np.concatenate([np.stack([v[a] for a in t], 1) for t in split])
    return nodes, tets


def numpy_neo_hookean(rest, tets, x, mu, lam):
    """Baseline: energies and gradients of stable Neo-Hookean, vectorised over tets."""
    dm = np.stack([rest[tets[:, k]] - rest[tets[:, 0]] for k in (1, 2, 3)], -1)
    b = np.linalg.inv(dm)
    vol = np.abs(np.linalg.det(dm)) / 6
    f = np.stack([x[tets[:, k]] - x[tets[:, 0]] for k in (1, 2, 3)], -1) @ b
    ic = np.einsum("tij,tij->t", f, f)
    j = np.linalg.det(f)
    alpha = 1 + mu / lam - mu / (4 * lam)
    energy = vol * (mu / 2 * (ic - 3) + lam / 2 * (j - alpha) ** 2 - mu / 2 * np.log(ic + 1))
    cof = np.stack([np.cross(f[..., 1], f[..., 2]), np.cross(f[..., 2], f[..., 0]), np.cross(f[..., 0], f[..., 1])], -1)
    p = (mu * (1 - 1 / (ic + 1)))[:, None, None] * f + (lam * (j - alpha))[:, None, None] * cof
    h = vol[:, None, None] * p @ np.swapaxes(b, 1, 2)
    grad = np.zeros_like(x)
    for k in range(3):
        np.add.at(grad, tets[:, k + 1], h[..., k])
        np.add.at(grad, tets[:, 0], -h[..., k])
    return energy, grad


ENERGY_BYTES_PER_TET = 168  # x of 4 vertices, tet, D_m^-1, volume, mu, lambda, weight in; energy and 4 gradients out
HESSIAN_MAX_TETS = 200_000


def project_blocks_on_host(h: np.ndarray) -> np.ndarray:
    """Baseline: the 12 x 12 blocks projected onto the PSD cone by numpy's eigh (the previous, host-side path)."""
    h = 0.5 * (h + np.swapaxes(h, -1, -2))
    values, vectors = np.linalg.eigh(h)
    return (vectors * np.maximum(values, 0.0)[..., None, :]) @ np.swapaxes(vectors, -1, -2)


def profile_elastic(sizes=DEFAULT_TETS, device: str | None = None, repeats: int = PhysicsProfile.repeats,
                    baselines: bool = True) -> Iterator[dict]:
    """Neo-Hookean energy + gradient (``TetModel.energy``) on a tet lattice per tet count, against numpy on the same
    input; and the per-tet Hessian blocks, projected on the device, against projecting them with numpy's eigh.
    Yields each row, its baseline included, as soon as it is measured."""
    init_warp()
    device = resolve_device(device)
    mu, lam = lame_parameters(1e5, 0.45)
    peak = copy_bandwidth(device)
    for n in sizes:
        rest, tets = tet_grid(n)
        x = rest + np.random.default_rng(0).normal(scale=0.01 / len(rest) ** (1 / 3), size=rest.shape)
        model = TetModel(rest, tets, device)
        x_wp = wp.array(x.astype(np.float32), dtype=wp.vec3, device=device)

        def energy():
            model.energy(x_wp, "neo_hookean", mu, lam)
            wp.synchronize_device(device)

        row = {"device": device, "what": "energy + gradient", "tets": len(tets), "seconds": best_of(energy, repeats)}
        row.update(bandwidth(ENERGY_BYTES_PER_TET * len(tets), row["seconds"], peak))
        if baselines and len(tets) <= NUMPY_MAX_TETS:
            row["baseline"], row["baseline_seconds"] = "numpy", best_of(
                lambda: numpy_neo_hookean(rest, tets, x, mu, lam), max(1, repeats // 3))
        yield row
        if len(tets) > HESSIAN_MAX_TETS:
            continue

        def hessian():
            model.hessian(x_wp, "neo_hookean", mu, lam, project_spd=True)
            wp.synchronize_device(device)

        row = {"device": device, "what": "Hessian blocks, PSD", "tets": len(tets), "seconds": best_of(hessian, repeats)}
        if baselines:
            raw = model.hessian(x_wp, "neo_hookean", mu, lam).numpy()
            row["baseline"], row["baseline_seconds"] = "numpy eigh projection", best_of(
                lambda: project_blocks_on_host(raw), max(1, repeats // 3))
        yield row


def benchmark_mesh():
    """A watertight torus of 50,000 triangles (the size the benchmark targets name)."""
    import trimesh

    return trimesh.creation.torus(major_radius=0.04, minor_radius=0.015, major_sections=250, minor_sections=100)


def benchmark_sign() -> str:
    """The sign query ``CollisionMesh`` runs on ``benchmark_mesh`` (``sign_method``), known before any timing so
    that the table's header can name it."""
    mesh = benchmark_mesh()
    closed, _ = mesh_topology(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64))
    return SIGN_NAMES[sign_method(closed)]


def _open3d_sdf(mesh):
    """Open3D's RaycastingScene (Embree) signed distance, the usual fast CPU choice; None when not installed."""
    try:
        import open3d as o3d
    except ImportError:
        return None
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.faces.astype(np.uint32)))
    return lambda points: scene.compute_signed_distance(o3d.core.Tensor(points)).numpy()


def profile_collision(sizes=None, device: str | None = None, repeats: int = PhysicsProfile.repeats,
                      baselines: bool = True) -> Iterator[dict]:
    """Signed distance (``CollisionMesh.signed_distance``, the mesh built once) against a 50,000-triangle torus per
    point count (default: up to 10^7 on CUDA, 10^5 on the CPU), against trimesh and Open3D (when installed, the
    CPU only); yields each row, its baselines included, as soon as it is measured."""
    import trimesh

    init_warp()
    device = resolve_device(device)
    sizes = sizes or (CPU_DEFAULT_POINTS if device == "cpu" else DEFAULT_POINTS)
    mesh = benchmark_mesh()
    collision = CollisionMesh(mesh.vertices, mesh.faces, device)
    peak = copy_bandwidth(device)
    open3d = _open3d_sdf(mesh) if baselines and device == "cpu" else None
    for n in sizes:
        points = np.random.default_rng(0).uniform(-0.07, 0.07, (n, 3)).astype(np.float32)
        p_wp = wp.array(points, dtype=wp.vec3, device=device)

        def run():
            collision.signed_distance(p_wp)
            wp.synchronize_device(device)

        row = {"device": device, "points": n, "triangles": len(mesh.faces), "sign": collision.sign,
               "seconds": best_of(run, repeats)}
        row.update(bandwidth(QUERY_BYTES_PER_POINT * n, row["seconds"], peak))
        if baselines and n <= TRIMESH_MAX_POINTS:
            row["trimesh_seconds"] = best_of(lambda: trimesh.proximity.signed_distance(mesh, points), 2)
        if open3d is not None:
            row["open3d_seconds"] = best_of(lambda: open3d(points), repeats)
        yield row


def format_elastic_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield (f"Stable Neo-Hookean per tet (best of repeats); GB/s = the arrays the energy pass must move "
           f"({ENERGY_BYTES_PER_TET} bytes a tet); tets: the smallest cube lattice of 6 tets per cell holding each "
           f"requested size; {PEAK_NOTE}")
    yield f"{'device':>8} {'what':<20} {'tets':>9} {'time':>10} {'tets/s':>10} {'GB/s':>7} {'% peak':>6}  speed-up"
    for r in rows:
        ratio = f"{r['baseline_seconds'] / r['seconds']:.1f}x vs {r['baseline']}" if "baseline" in r else "-"
        gbs = f"{r['gb_per_s']:>7.1f} {100 * r['of_peak']:>6.1f}" if "gb_per_s" in r else f"{'-':>7} {'-':>6}"
        yield (f"{r['device']:>8} {r['what']:<20} {r['tets']:>9} {r['seconds'] * 1e3:>8.3f}ms "
               f"{r['tets'] / r['seconds']:>10.3g} {gbs}  {ratio}")


def format_collision_rows(rows: Iterable[dict], sign: str = "parity") -> Iterator[str]:
    """The table's lines: the header (naming ``sign``, the rows' sign query: ``benchmark_sign()``) first, then one
    line per row as ``rows`` yields it."""
    yield (f"Signed distance ({sign} sign) to a triangle mesh (best of repeats); GB/s = the arrays a query must "
           f"move ({QUERY_BYTES_PER_POINT} bytes a point); {PEAK_NOTE}")
    yield (f"{'device':>8} {'points':>9} {'triangles':>9} {'time':>10} {'points/s':>10} {'GB/s':>7} {'% peak':>6} "
           f"{'vs trimesh':>10} {'vs Open3D':>10}")
    for r in rows:
        vs_trimesh = f"{r['trimesh_seconds'] / r['seconds']:.1f}x" if "trimesh_seconds" in r else "-"
        vs_open3d = f"{r['open3d_seconds'] / r['seconds']:.2f}x" if "open3d_seconds" in r else "-"
        yield (f"{r['device']:>8} {r['points']:>9} {r['triangles']:>9} {r['seconds'] * 1e3:>8.3f}ms "
               f"{r['points'] / r['seconds']:>10.3g} {r['gb_per_s']:>7.2f} {100 * r['of_peak']:>6.2f} "
               f"{vs_trimesh:>10} {vs_open3d:>10}")
