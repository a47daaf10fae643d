"""Surfaces from density grids: Warp's marching cubes, the largest component, proximity vertex colours
(Shen et al. 2026, PCHands capture); kernel ``proximity_colors`` in ``kernels/transmittance.py``."""

from __future__ import annotations

import numpy as np
import warp as wp

from pchands_warp.core.arrays import to_host
from pchands_warp.core.device import device_of
from pchands_warp.core.errors import InputError
from pchands_warp.kernels import transmittance as kernels


def extract_mesh(density, iso: float, lower, upper, colors=None, *, largest_component: bool = True,
                 color_distance: float | None = None, color_samples: int = 16, device=None):
    """Surface of ``density [nx, ny, nz]`` at ``iso`` as a ``trimesh.Trimesh`` in the box ``lower``–``upper``.

    Warp's marching cubes extracts the surface, trimesh keeps its largest connected component, and with
    ``colors [nx, ny, nz, C]`` each vertex is coloured by volume rendering a short ray along its normal, from
    ``color_distance`` outside to as far inside (default: two voxels), with ``color_samples`` samples
    (Shen et al. 2026, PCHands capture), normalised by that ray's opacity. RGB or RGBA colours in [0, 1] become
    ``mesh.visual.vertex_colors`` (kept by ``mesh.export`` to PLY); other channel counts go to
    ``mesh.vertex_attributes["values"]``. Inputs may be numpy, torch or Warp grids (copied to the host for trimesh).
    """
    import trimesh

    device = device_of(density, device)
    grid = np.ascontiguousarray(to_host(density, np.float32))
    if grid.ndim != 3 or min(grid.shape) < 2:
        raise InputError(f"expected a [nx, ny, nz] grid with at least 2 nodes per axis, "
                         f"got {list(grid.shape)}", parameter="density")
    if not np.all(np.isfinite(grid)):
        raise InputError("contains NaN or infinite values", parameter="density")
    lower, upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
    from warp.geometry import IsoSurfaceMarchingCubes

    verts, faces = IsoSurfaceMarchingCubes.extract(
        wp.array(grid, dtype=wp.float32, device=device), float(iso), lower=wp.vec3(*lower), upper=wp.vec3(*upper))
    mesh = trimesh.Trimesh(verts.numpy().astype(np.float64), faces.numpy().reshape(-1, 3), process=True)
    if largest_component and len(mesh.faces):
        parts = mesh.split(only_watertight=False)
        mesh = max(parts, key=lambda part: len(part.faces))
    if len(mesh.faces) and mesh.volume < 0:  # face the normals outwards, where the density falls
        mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:, ::-1], process=False)
    if colors is None or not len(mesh.vertices):
        return mesh
    colors = np.ascontiguousarray(to_host(colors, np.float32))
    if colors.shape[:3] != grid.shape or colors.ndim != 4:
        raise InputError(f"expected shape {list(grid.shape) + ['C']}, got {list(colors.shape)}",
                         parameter="colors")
    spacing = (upper - lower) / (np.array(grid.shape) - 1)
    distance = float(color_distance if color_distance is not None else 2.0 * spacing.max())
    normals = mesh.vertex_normals
    out = wp.zeros((len(mesh.vertices), colors.shape[3]), dtype=wp.float32, device=device)
    opacity = wp.zeros(len(mesh.vertices), dtype=wp.float32, device=device)
    wp.launch(kernels.proximity_colors, dim=len(mesh.vertices),
              inputs=[wp.array(grid[..., None], dtype=wp.float32, device=device), wp.array(colors, dtype=wp.float32,
                                                                                           device=device),
                      wp.vec3(*lower), wp.vec3(*spacing), wp.array(mesh.vertices.astype(np.float32), dtype=wp.vec3,
                                                                   device=device),
                      wp.array(normals.astype(np.float32), dtype=wp.vec3, device=device), distance, int(color_samples)],
              outputs=[out, opacity], device=device)
    values = out.numpy()
    if values.shape[1] in (3, 4):
        mesh.visual.vertex_colors = np.round(255.0 * np.clip(values, 0.0, 1.0)).astype(np.uint8)
    else:
        mesh.vertex_attributes["values"] = values
    return mesh
