"""Capture: rig files, synthetic rigs, metrics against skimage and closed forms, and a sphere reconstructed from
8 views."""

import json

import numpy as np
import pytest
import torch
import trimesh
from scipy import ndimage

from pchands_warp.capture import metrics
from pchands_warp.capture.options import FitConfig, Stage
from pchands_warp.capture.reconstruct import reconstruct, registration_input, select_views, write_reconstruction
from pchands_warp.capture.rig import load_rig
from pchands_warp.capture.synth import ClutterBackdrop, hemisphere_directions, manipulator_source, synthesize
from pchands_warp.io.library import load_manipulator

RADIUS = 0.05


@pytest.fixture(autouse=True)
def one_torch_thread():
    """torch's CPU threads spin against other processes on a shared 2-core machine: one thread is faster."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def striped_sphere(q):
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=RADIUS)
    u = sphere.vertices / RADIUS
    rgb = 0.5 + 0.4 * np.stack([np.sin(9 * u[:, 0]), np.sin(9 * u[:, 1] + 1), np.sin(9 * u[:, 2] + 2)], axis=1)
    sphere.visual.vertex_colors = np.concatenate([np.round(255 * rgb), np.full((len(rgb), 1), 255)], 1).astype(np.uint8)
    return [sphere]


@pytest.fixture(scope="module")
def sphere_rig(tmp_path_factory):
    return load_rig(synthesize(striped_sphere, np.zeros(0), tmp_path_factory.mktemp("sphere"), views=8, held_out=1,
                               size=48, supersample=2))


def test_synthetic_rig_files_and_calibration(sphere_rig):
    rig = sphere_rig
    assert len(rig.split("train")) == 8 and len(rig.split("test")) == 1
    center = 0.5 * (rig.lower + rig.upper)
    np.testing.assert_allclose(center, 0.0, atol=1e-3)
    for view in rig.views:
        pixel, z = view.camera.project(center[None])
        np.testing.assert_allclose(pixel[0], [23.5, 23.5], atol=1e-6)  # every camera looks at the centre
        image, mask = rig.image(view), rig.mask(view)
        assert image.shape == (48, 48, 3) and 0.1 < mask.mean() < 0.9
        assert image[~mask].std() > 0.05  # a cluttered backdrop
    assert np.isclose(rig.true_surface().area, striped_sphere(None)[0].area)
    distances = np.linalg.norm(np.array([v.camera.center for v in rig.views]) - center, axis=1)
    assert np.all(distances < rig.background_radius)


def test_rig_json_errors_name_the_field(sphere_rig, tmp_path):
    data = json.loads((sphere_rig.folder / "cameras.json").read_text())

    def broken(edit, match):
        bad = json.loads(json.dumps(data))
        edit(bad)
        (tmp_path / "cameras.json").write_text(json.dumps(bad))
        with pytest.raises(ValueError, match=match):
            load_rig(tmp_path)

    broken(lambda d: d.update(format="other"), "expected \"format\"")
    broken(lambda d: d["cameras"][0].pop("K"), r"cameras\[0\]: missing K")
    broken(lambda d: d["cameras"][1].update(split="val"), r"cameras\[1\].split: expected one of")
    broken(lambda d: d["bounds"].update(upper=d["bounds"]["lower"]), "bounds: upper .* must exceed")
    broken(lambda d: d["background"].update(radius=0.01), "background.radius 0.01 m must enclose every camera")
    broken(lambda d: d["cameras"][2].update(world_to_camera=np.diag([1, 1, -1, 1]).tolist()), "not a rotation")
    broken(lambda d: d["cameras"][3].update(clean_plate=3), r"cameras\[3\].clean_plate: expected a path")
    with pytest.raises(FileNotFoundError, match="no camera file"):
        load_rig(tmp_path / "nowhere")
    small = sphere_rig.views[0]
    bad = json.loads(json.dumps(data))
    bad["cameras"][0]["width"] = 47
    (tmp_path / "cameras.json").write_text(json.dumps(bad))
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / f"{small.name}.png").write_bytes((sphere_rig.folder / small.image).read_bytes())
    with pytest.raises(ValueError, match="is 48 x 48 pixels, the calibration says 47 x 48"):
        rig = load_rig(tmp_path)
        rig.image(rig.views[0])


def test_clean_plates_show_the_backdrop_alone(sphere_rig):
    """Each camera's clean plate is its image without the subject: equal where no sub-pixel ray hits the sphere."""
    for view in sphere_rig.views:
        image, plate, mask = sphere_rig.image(view), sphere_rig.clean_plate(view), sphere_rig.mask(view)
        assert plate.shape == image.shape
        clear = ~ndimage.binary_dilation(mask, iterations=2)
        assert np.abs(image - plate)[clear].max() <= 1.0 / 255 + 1e-6
        assert np.abs(image - plate)[mask].mean() > 0.05  # the sphere is not in the plate


def test_a_rig_with_clean_plates_for_some_views_only_is_refused(sphere_rig, tmp_path):
    from pchands_warp.capture.reconstruct import uses_clean_plates

    train = sphere_rig.split("train")
    assert uses_clean_plates(sphere_rig, train, True) and not uses_clean_plates(sphere_rig, train, False)
    data = json.loads((sphere_rig.folder / "cameras.json").read_text())
    del data["cameras"][2]["clean_plate"]
    (tmp_path / "cameras.json").write_text(json.dumps(data))
    partial = load_rig(tmp_path)
    with pytest.raises(ValueError, match="cameras cam_02 have no clean_plate while others do"):
        uses_clean_plates(partial, partial.split("train"), True)
    for camera in data["cameras"]:
        camera.pop("clean_plate", None)
    (tmp_path / "cameras.json").write_text(json.dumps(data))
    without = load_rig(tmp_path)
    assert not uses_clean_plates(without, without.split("train"), True)  # none: the backdrop is learned


@pytest.mark.parametrize("clean_plates", [True, False])
def test_reconstruction_outputs(sphere_rig, tmp_path, clean_plates):
    config = FitConfig(stages=(Stage(12, 40), Stage(16, 20)), rays=256, warmup=5, occupancy_every=5)
    result = reconstruct(sphere_rig, config, device="cpu", clean_plates=clean_plates)
    assert result.metrics["backdrop"] == ("clean plates" if clean_plates else "learned")
    assert (result.fit.backdrop is None) == clean_plates
    assert np.isfinite(result.metrics["psnr"]) and result.metrics["held_out"] == 1
    written = write_reconstruction(result, tmp_path / "out")
    assert {p.name for p in written} >= {"mesh.ply", "field.npz", "metrics.json", "views.png", "cam_08.png"}
    assert ("backdrop" in np.load(tmp_path / "out" / "field.npz")) != clean_plates
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["backdrop"] == result.metrics["backdrop"]
    if clean_plates:  # a learned backdrop needs a longer fit than this for any surface
        mesh = trimesh.load(tmp_path / "out" / "mesh.ply", process=False, force="mesh")
        assert len(mesh.vertices) == len(result.mesh.vertices) > 0 and mesh.visual.vertex_colors.shape[1] == 4
    with pytest.raises(FileExistsError, match="pass overwrite=True"):
        write_reconstruction(result, tmp_path / "out")


def test_manipulator_source_poses_link_meshes_and_an_object():
    m = load_manipulator("robotiq_2f85")
    meshes = manipulator_source(m)(m.clipped_zero)
    assert len(meshes) == len(m.collision_shapes)
    assert all(mesh.visual.kind == "vertex" for mesh in meshes)
    with_object = manipulator_source(m, "tomato_soup_can")(m.clipped_zero)
    assert len(with_object) == len(meshes) + 1
    with pytest.raises(ValueError, match=rf"q: expected \[{m.dof}\] joint values"):
        manipulator_source(m)(np.zeros(3))


def test_cameras_and_backdrop():
    d = hemisphere_directions(20)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    assert np.degrees(np.arcsin(d[:, 2])).min() > -25 and np.degrees(np.arcsin(d[:, 2])).max() < 75
    backdrop = ClutterBackdrop(np.zeros(3), 2.0, seed=3)
    origins = np.random.default_rng(0).uniform(-0.5, 0.5, (100, 3))
    directions = np.random.default_rng(1).normal(size=(100, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    np.testing.assert_allclose(np.linalg.norm(backdrop.points(origins, directions), axis=1), 1.0, atol=1e-9)
    colors = backdrop(origins, directions)
    assert colors.shape == (100, 3) and colors.min() >= 0 and colors.max() <= 1
    # consistent across views: the same backdrop point seen from two origins has one colour
    p = backdrop.points(origins, directions) * 2.0
    other = origins[::-1]
    toward = (p - other) / np.linalg.norm(p - other, axis=1, keepdims=True)
    np.testing.assert_allclose(backdrop(other, toward), colors, atol=1e-6)


def test_backdrop_texels_match_the_pixel_footprint():
    from pchands_warp.capture.background import TEXEL_PIXELS, backdrop_size
    from pchands_warp.render import Camera

    camera = Camera.look_at([0.0, -1.0, 0.0], [0.0, 0.0, 0.0], 0.7, 64, 64)
    f = camera.K[0, 0]
    # along the axis the backdrop sphere (radius 1.5 around the target) is 2.5 away: footprint 2.5 / 1.5 / f
    expected = int(np.ceil(2 * np.pi / (TEXEL_PIXELS * 2.5 / 1.5 / f)))
    assert backdrop_size([camera], np.zeros(3), 1.5) == (expected + expected % 2, (expected + expected % 2) // 2)
    at_infinity = int(np.ceil(2 * np.pi * f / TEXEL_PIXELS))
    assert backdrop_size([camera], None, None)[0] == at_infinity + at_infinity % 2


def test_held_out_backdrop_of_the_bundled_rig_is_seen_by_training_views():
    """Mask-free capture learns the backdrop from the training views; a held-out view can only be predicted where
    some training view saw the same backdrop point past the hand (the backdrop stands 1.5 camera distances from
    the centre: at 4, a fifth of each held-out view's backdrop was unseen)."""
    from pchands_warp.capture.background import sphere_exit
    from pchands_warp.capture.rays import view_rays
    from pchands_warp.profiling.capture import default_rig

    rig = load_rig(default_rig())
    for view in rig.split("test"):
        o, d = (x.numpy().astype(np.float64) for x in view_rays([view.camera], "cpu"))
        mask = rig.mask(view).reshape(-1)
        points = (o + sphere_exit(o, d, rig.background_center, rig.background_radius)[:, None] * d)[~mask]
        seen = np.zeros(len(points), bool)
        for train in rig.split("train"):
            pixel, z = train.camera.project(points)
            ij = np.round(pixel).astype(int)
            inside = (z > 0) & np.all((ij >= 0) & (ij < [train.camera.width, train.camera.height]), axis=1)
            clear = np.zeros(len(points), bool)
            clear[inside] = ~rig.mask(train)[ij[inside, 1], ij[inside, 0]]
            seen |= clear
        assert seen.mean() > 0.95, (view.name, seen.mean())


def test_psnr_and_ssim_against_references():
    from skimage.metrics import structural_similarity

    rng = np.random.default_rng(0)
    truth = rng.random((40, 50, 3))
    noisy = np.clip(truth + rng.normal(scale=0.05, size=truth.shape), 0, 1)
    expected = structural_similarity(noisy, truth, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                     data_range=1.0, channel_axis=-1)
    assert abs(metrics.ssim(noisy, truth) - expected) < 1e-6
    assert metrics.ssim(truth, truth) == pytest.approx(1.0)
    assert metrics.psnr(noisy, truth) == pytest.approx(-10 * np.log10(np.mean((noisy - truth) ** 2)))
    assert metrics.psnr(truth, truth) == np.inf
    mask = np.zeros((40, 50), bool)
    mask[:10] = True
    assert metrics.psnr(noisy, truth, mask) == pytest.approx(-10 * np.log10(np.mean((noisy - truth)[:10] ** 2)))
    with pytest.raises(ValueError, match="images: expected two"):
        metrics.psnr(truth, truth[:5])
    with pytest.raises(ValueError, match="SSIM needs at least 11 x 11"):
        metrics.ssim(truth[:8, :8], truth[:8, :8])


def test_chamfer_of_concentric_spheres_and_the_union_surface():
    a = trimesh.creation.icosphere(subdivisions=5, radius=0.05)
    b = trimesh.creation.icosphere(subdivisions=5, radius=0.052)
    assert metrics.chamfer_distance(b, a, count=5000) == pytest.approx(0.002, rel=0.02)
    assert metrics.chamfer_distance(a, a, count=5000) < 1e-4
    # two overlapping balls: samples inside the other ball are not on the outer surface
    pair = trimesh.util.concatenate([a, a.copy().apply_translation([0.06, 0, 0])])
    outer = metrics.visible_surface_samples(pair, 4000)
    centres = np.array([[0, 0, 0], [0.06, 0, 0]])
    distance = np.linalg.norm(outer[:, None] - centres[None], axis=2)
    assert np.all(distance.min(axis=1) > 0.0499 - 1e-4)
    assert np.all(distance.max(axis=1) >= 0.0499 - 1e-4)


def test_select_views_spreads_them(sphere_rig):
    train = sphere_rig.split("train")
    assert len(select_views(train, 3)) == 3 and select_views(train, None) == train
    with pytest.raises(ValueError, match="at least 1 training view"):
        select_views(train, 0)


def test_sphere_from_8_views_recovers_its_radius(sphere_rig):
    """With the rig's clean plates, carved from a denser starting fog (space that no view shows empty stays filled,
    so the mesh has no inner walls) and without the opacity penalty (the plates explain the background): README,
    Capture."""
    config = FitConfig(stages=(Stage(24, 150), Stage(48, 250)), rays=1024, warmup=30, occupancy_every=25,
                       opacity_weight=0.0, initial_raw_density=-3.0)
    result = reconstruct(sphere_rig, config, device="cpu")
    radii = np.linalg.norm(registration_input(result).vertices, axis=1)
    assert abs(np.median(radii) / RADIUS - 1) < 0.02
    assert result.metrics["chamfer_mm"] < 2.0


def test_hidden_inside_of_a_hollow_ball_is_filled_before_meshing():
    """A ball shell (radius 5 cm) with an empty core: every camera sees only its outside, so the core's nodes are
    hidden and filled, and the iso-surface keeps the outer sphere alone (without the fill it has an inner one)."""
    from pchands_warp.capture.field import DensityField
    from pchands_warp.capture.fit import Renderer
    from pchands_warp.capture.reconstruct import fill_hidden, hidden_nodes
    from pchands_warp.render import Camera, extract_mesh

    n, half, radius = 41, 0.08, 0.05
    axis = np.linspace(-half, half, n)
    r = np.linalg.norm(np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1), axis=-1)
    voxel = axis[1] - axis[0]
    sigma_voxel = np.where((r < radius) & (r > 0.6 * radius), 20.0, 0.0)  # sigma x voxel: opaque shell
    raw = np.log(np.expm1(np.maximum(sigma_voxel, 1e-6)))  # softplus^-1
    field = DensityField(torch.tensor(raw[..., None], dtype=torch.float32), torch.zeros((n, n, n, 3)),
                         [-half] * 3, [half] * 3, 1.0 / voxel)
    renderer = Renderer(field, voxel / 2, "cpu")
    cameras = [Camera.look_at(0.4 * d, [0.0, 0.0, 0.0], 0.7, 48, 48) for d in hemisphere_directions(12)]
    cameras += [Camera.look_at([0.0, 0.0, -0.4], [0.0, 0.0, 0.0], 0.7, 48, 48, up=[0.0, 1.0, 0.0])]
    hidden = hidden_nodes(renderer, cameras, 2 * voxel)
    assert hidden[r < 0.5 * radius].all() and not hidden[r > radius + 2 * voxel].any()
    density = field.node_density().numpy()
    iso = 1.0 / voxel
    plain = extract_mesh(density, iso, field.lower, field.upper, largest_component=False)
    filled = extract_mesh(fill_hidden(density, hidden, iso), iso, field.lower, field.upper, largest_component=False)
    assert np.linalg.norm(plain.vertices, axis=1).min() < 0.7 * radius  # the inner wall of the shell
    np.testing.assert_allclose(np.linalg.norm(filled.vertices, axis=1), radius, atol=1.5 * voxel)


def test_template_source_renders_the_templates_own_posed_skin():
    from pchands_warp.capture.synth import relaxed_pose, template_source
    from pchands_warp.registration import load_template

    template = load_template("human_hand_right")
    q = relaxed_pose(template.manipulator)
    (mesh,) = template_source(template)(q)
    vertices, faces = template.surface(q)
    np.testing.assert_allclose(mesh.vertices, vertices, atol=1e-9)
    assert mesh.is_watertight and mesh.visual.vertex_colors.shape == (len(vertices), 4)
    with pytest.raises(ValueError, match="joint values of 'human_hand_right'"):
        template_source(template)(q[:3])


def test_a_ray_batch_too_large_for_memory_is_refused_before_the_fit(sphere_rig):
    config = FitConfig(stages=(Stage(8, 1),), rays=10 ** 11)
    with pytest.raises(ValueError, match=r"rays 100000000000: needs about .* GiB on cpu"):
        reconstruct(sphere_rig, config, device="cpu")
