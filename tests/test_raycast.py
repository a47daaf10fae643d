"""Ray-cast renders against trimesh's ray queries; cameras against their closed forms; edge cases."""

import numpy as np
import pytest
import trimesh
import warp as wp

from pchands_warp.render import Camera, MeshScene, render_meshes

LIGHT = np.array([0.2, -0.5, 0.84])
AMBIENT = 0.3


def scene():
    box = trimesh.creation.box(extents=[0.10, 0.20, 0.15])
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.06).apply_translation([0.05, 0.05, 0.05])
    return [box, ball], [(1.0, 0.2, 0.1), (0.1, 0.8, 0.3)]


def shade(normals, directions, light):
    """Lambert with the normal turned towards the camera (numpy reference)."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    n = np.where((np.sum(n * directions, axis=1) > 0)[:, None], -n, n)
    to_light = -directions if light is None else np.broadcast_to(light / np.linalg.norm(light), n.shape)
    return AMBIENT + (1 - AMBIENT) * np.maximum(np.sum(n * to_light, axis=1), 0.0)


@pytest.mark.parametrize("light", [None, LIGHT])
def test_render_matches_trimesh_ray_queries(light):
    meshes, colors = scene()
    camera = Camera.look_at([0.35, 0.12, 0.22], [0, 0, 0], 0.8, 48, 40)
    rgb, depth, mask = render_meshes(meshes, colors, camera, background=(0.0, 0.0, 1.0), light=light,
                                     ambient=AMBIENT)
    origins, directions = camera.rays()
    # the closest hit over both meshes, from trimesh's own ray tests
    best = np.full(len(origins), np.inf)
    expected = np.tile([0.0, 0.0, 1.0], (len(origins), 1))
    for mesh, color in zip(meshes, colors):
        locations, rays, faces = mesh.ray.intersects_location(origins, directions, multiple_hits=True)
        t = np.linalg.norm(locations - origins[rays], axis=1)
        for r, distance, face in zip(rays, t, faces):
            if distance < best[r]:
                best[r] = distance
                expected[r] = np.asarray(color) * shade(mesh.face_normals[face][None], directions[r][None], light)[0]
    hit = np.isfinite(best)
    assert 0.2 < hit.mean() < 0.9
    np.testing.assert_array_equal(mask.ravel(), hit)
    np.testing.assert_allclose(depth.ravel()[hit], best[hit], atol=1e-5)
    assert np.all(np.isinf(depth.ravel()[~hit]))
    np.testing.assert_allclose(rgb.reshape(-1, 3), expected, atol=1e-5)


def test_vertex_colours_blend_barycentrically():
    triangle = (np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.array([[0, 1, 2]]))
    colors = np.eye(3)
    weights = np.array([[0.2, 0.3, 0.5], [0.6, 0.2, 0.2], [1 / 3, 1 / 3, 1 / 3]])
    points = weights @ triangle[0]
    origins = points + [0.0, 0.0, 1.0]
    directions = np.tile([0.0, 0.0, -1.0], (len(points), 1))
    rgb, depth, mesh, face = MeshScene([triangle], [colors]).cast(origins, directions, ambient=1.0)
    np.testing.assert_allclose(rgb, weights, atol=1e-6)
    np.testing.assert_allclose(depth, 1.0, atol=1e-6)
    assert np.all(mesh == 0) and np.all(face == 0)


def test_rays_through_a_shared_edge_hit():
    box = trimesh.creation.box(extents=[1.0, 1.0, 1.0])
    t = np.linspace(-0.45, 0.45, 7)
    origins = np.stack([t, t, np.full_like(t, 2.0)], axis=1)  # along the top face's diagonal
    _, depth, mesh, _ = MeshScene([box]).cast(origins, np.tile([0.0, 0.0, -1.0], (len(t), 1)))
    assert np.all(mesh == 0)
    np.testing.assert_allclose(depth, 1.5, atol=1e-6)


def test_camera_projects_its_rays_back_to_pixel_centres():
    camera = Camera.look_at([0.3, -0.4, 0.5], [0.01, 0.02, 0.0], 0.6, 20, 16)
    origins, directions = camera.rays()
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(camera.center, [0.3, -0.4, 0.5], atol=1e-12)
    pixels, z = camera.project(origins + 0.7 * directions)
    y, x = np.meshgrid(np.arange(16), np.arange(20), indexing="ij")
    np.testing.assert_allclose(pixels, np.stack([x.ravel(), y.ravel()], axis=1), atol=1e-9)
    assert np.all(z > 0)
    centre, _ = camera.project(np.array([[0.01, 0.02, 0.0]]))
    np.testing.assert_allclose(centre[0], [9.5, 7.5], atol=1e-9)
    sub_o, sub_d = camera.rays(supersample=2)
    assert sub_d.shape == (20 * 16 * 4, 3)
    np.testing.assert_allclose(sub_d.reshape(-1, 4, 3).mean(axis=1) / np.linalg.norm(
        sub_d.reshape(-1, 4, 3).mean(axis=1), axis=1, keepdims=True), directions, atol=1e-3)


def test_supersampling_averages_background_and_surface():
    meshes, colors = scene()
    camera = Camera.look_at([0.35, 0.12, 0.22], [0, 0, 0], 0.8, 24, 20)
    one = render_meshes(meshes, colors, camera, background=(0.0, 0.0, 1.0), light=LIGHT)
    three = render_meshes(meshes, colors, camera, background=(0.0, 0.0, 1.0), light=LIGHT, supersample=3)
    untouched = np.isinf(three[1])  # no sub-pixel ray hit: pure background
    assert untouched.any() and np.abs(three[0][untouched] - [0.0, 0.0, 1.0]).max() < 1e-6
    edge = three[0][..., 2]
    assert np.any((edge > 0.05) & (edge < 0.95))  # partly covered pixels blend
    assert abs(one[2].mean() - three[2].mean()) < 0.05


def test_backgrounds_empty_scenes_and_warp_meshes():
    camera = Camera.look_at([0.0, -1.0, 0.0], [0, 0, 0], 0.5, 8, 6)
    image = np.random.default_rng(0).random((6, 8, 3))
    rgb, depth, mask = render_meshes([], None, camera, background=image)
    np.testing.assert_allclose(rgb, image, atol=1e-6)
    assert not mask.any() and np.all(np.isinf(depth))
    rgb, _, _ = render_meshes([], None, camera, background=lambda o, d: 0.5 + 0.5 * d)
    np.testing.assert_allclose(rgb.reshape(-1, 3), 0.5 + 0.5 * camera.rays()[1], atol=1e-6)
    box = trimesh.creation.box(extents=[0.2, 0.2, 0.2])
    built = wp.Mesh(points=wp.array(box.vertices.astype(np.float32), dtype=wp.vec3, device="cpu"),
                    indices=wp.array(box.faces.astype(np.int32).ravel(), dtype=wp.int32, device="cpu"))
    a = render_meshes([built], [(0.3, 0.6, 0.9)], camera, device="cpu")
    b = render_meshes([box], [(0.3, 0.6, 0.9)], camera, device="cpu")
    np.testing.assert_allclose(a[0], b[0], atol=1e-6)
    empty = trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))
    np.testing.assert_allclose(render_meshes([empty, box], None, camera)[0], render_meshes([box], None, camera)[0])


def test_bad_input_names_the_array():
    camera = Camera.look_at([0.0, -1.0, 0.0], [0, 0, 0], 0.5, 8, 6)
    box = trimesh.creation.box()
    with pytest.raises(ValueError, match=r"colors\[0\]: expected an RGB colour"):
        render_meshes([box], [np.ones((3, 3))], camera)
    with pytest.raises(ValueError, match="colors: expected one entry per mesh"):
        render_meshes([box], [], camera)
    with pytest.raises(ValueError, match=r"meshes\[0\] faces: indices"):
        render_meshes([(box.vertices, box.faces + 100)], None, camera)
    with pytest.raises(ValueError, match="background: expected shape"):
        render_meshes([box], None, camera, background=np.zeros((5, 5, 3)))
    with pytest.raises(ValueError, match="directions: expected unit vectors"):
        MeshScene([box]).cast(np.zeros((2, 3)), np.ones((2, 3)))
    with pytest.raises(ValueError, match="world_to_camera: its upper-left"):
        Camera(np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]), 4, 4)
    with pytest.raises(ValueError, match="K: expected"):
        Camera(np.zeros((3, 3)), np.eye(4), 4, 4)
    with pytest.raises(ValueError, match="eye and target coincide"):
        Camera.look_at([0, 0, 0], [0, 0, 0], 0.5, 4, 4)
