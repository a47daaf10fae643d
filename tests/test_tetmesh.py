"""Tet meshing of a closed surface and USD TetMesh round trips."""

import numpy as np
import pytest
import trimesh

from pchands_warp.physics import elastic, tetmesh


def test_tetrahedralize_fills_the_surface_with_positive_tets():
    surface = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    nodes, tets = tetmesh.tetrahedralize(surface.vertices, surface.faces, max_volume=2e-6)
    shape = np.stack([nodes[tets[:, k]] - nodes[tets[:, 0]] for k in (1, 2, 3)], axis=-1)
    volumes = np.linalg.det(shape) / 6
    assert np.all(volumes > 0)
    np.testing.assert_allclose(volumes.sum(), surface.volume, rtol=1e-6)
    assert np.abs(volumes).max() <= 2e-6 * 1.0001
    energy, grad = elastic.arap_volume(nodes, tets, nodes)  # usable as a rest shape
    np.testing.assert_allclose(energy, 0.0, atol=1e-12)


def test_open_surface_is_refused():
    surface = trimesh.creation.icosphere(subdivisions=1)
    with pytest.raises(ValueError, match="watertight"):
        tetmesh.tetrahedralize(surface.vertices, surface.faces[:-3])


def test_usd_round_trip(tmp_path):
    from pxr import Usd, UsdGeom

    surface = trimesh.creation.box(extents=[0.1, 0.05, 0.02])
    nodes, tets = tetmesh.tetrahedralize(surface.vertices, surface.faces)
    path = tetmesh.write_tetmesh(tmp_path / "box.usda", nodes, tets)
    back_nodes, back_tets = tetmesh.read_tetmesh(path)
    np.testing.assert_allclose(back_nodes, nodes, atol=1e-7)
    np.testing.assert_array_equal(back_tets, tets)
    stage = Usd.Stage.Open(str(path))
    faces = np.asarray(UsdGeom.TetMesh(stage.GetDefaultPrim()).GetSurfaceFaceVertexIndicesAttr().Get()).reshape(-1, 3)
    np.testing.assert_allclose(trimesh.Trimesh(nodes, faces).area, surface.area, rtol=1e-6)  # the box's boundary
    with pytest.raises(FileExistsError):
        tetmesh.write_tetmesh(path, nodes, tets)
    with pytest.raises(ValueError, match="tets: indices must lie in"):
        tetmesh.write_tetmesh(tmp_path / "bad.usda", nodes, tets + 1000)
    assert not (tmp_path / "bad.usda").exists()
