"""CPU and CUDA agree (runs where CUDA is present)."""

import numpy as np
import pytest
from conftest import cuda_available

import pchands_warp as pw

pytestmark = pytest.mark.skipif(not cuda_available(), reason="no CUDA device")


@pytest.mark.parametrize("name", pw.bundled_manipulators())
def test_fk_cpu_and_cuda_agree(name):
    m = pw.load_manipulator(name)
    q = m.sample(256, seed=0)
    cpu, gpu = pw.fk(m, q, device="cpu"), pw.fk(m, q, device="cuda:0")
    np.testing.assert_allclose(gpu.body_pos, cpu.body_pos, atol=1e-6)
    np.testing.assert_allclose(gpu.anchors, cpu.anchors, atol=1e-6)
    np.testing.assert_allclose(pw.jacobian(m, q, device="cuda:0"), pw.jacobian(m, q, device="cpu"), atol=1e-5)


def test_fk_many_on_cuda():
    ms = [pw.load_manipulator(n) for n in ("shadow_hand_right", "robotiq_2f85")]
    batches = [(m, m.sample(100, seed=1)) for m in ms]
    for cpu, gpu in zip(pw.fk_many(batches, device="cpu"), pw.fk_many(batches, device="cuda:0")):
        np.testing.assert_allclose(gpu.anchors, cpu.anchors, atol=1e-6)


def test_torch_cuda_gradients_match_cpu():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    m = pw.load_manipulator("shadow_hand_right")
    q_np = m.sample(8, seed=2)
    grads = []
    for dev in ("cpu", "cuda"):
        q = torch.tensor(q_np, dtype=torch.float32, device=dev, requires_grad=True)
        pw.fk(m, q).anchors.square().sum().backward()
        grads.append(q.grad.cpu().numpy())
    np.testing.assert_allclose(grads[1], grads[0], atol=1e-5)


def test_render_cpu_and_cuda_agree():
    from pchands_warp import render

    rng = np.random.default_rng(0)
    lengths = rng.integers(0, 40, 300)
    lengths[::7] = rng.integers(60, 300, len(lengths[::7]))  # rays over several chunks of the tiled kernels
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    sigma, delta = rng.uniform(0, 3, offsets[-1]), rng.uniform(0.01, 0.2, offsets[-1])
    colors = rng.random((offsets[-1], 3))
    for dev_a, dev_b in (("cpu", "cuda:0"),):
        wa, ta = render.volume_weights(sigma, delta, offsets, device=dev_a)
        wb, tb = render.volume_weights(sigma, delta, offsets, device=dev_b)
        np.testing.assert_allclose(wb, wa, atol=1e-6)
        np.testing.assert_allclose(tb, ta, atol=1e-6)
        np.testing.assert_allclose(render.composite(wb, colors, offsets, device=dev_b),
                                   render.composite(wa, colors, offsets, device=dev_a), atol=1e-5)
        for mode in ("additive", "mixture"):
            np.testing.assert_allclose(
                render.composite_two_fields(sigma, colors, sigma[::-1].copy(), colors[::-1].copy(), delta, offsets,
                                            mode=mode, device=dev_b),
                render.composite_two_fields(sigma, colors, sigma[::-1].copy(), colors[::-1].copy(), delta, offsets,
                                            mode=mode, device=dev_a),
                atol=1e-5)


def test_render_gradients_cpu_and_cuda_agree():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    from pchands_warp import render

    rng = np.random.default_rng(1)
    sigma, delta = rng.uniform(0, 3, (64, 150)), rng.uniform(0.01, 0.2, (64, 150))
    grads = []
    for dev in ("cpu", "cuda"):
        s = torch.tensor(sigma, dtype=torch.float32, device=dev, requires_grad=True)
        w, t = render.volume_weights(s, torch.tensor(delta, dtype=torch.float32, device=dev))
        (w.square().sum() + t.sum()).backward()
        grads.append(s.grad.cpu().numpy())
    np.testing.assert_allclose(grads[1], grads[0], atol=1e-5)


def test_mesh_extraction_on_cuda():
    from pchands_warp import render

    x = np.linspace(-1, 1, 32)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    density = 50.0 / (1 + np.exp((np.sqrt(X ** 2 + Y ** 2 + Z ** 2) - 0.5) / 0.03))
    a = render.extract_mesh(density, 25.0, [-1] * 3, [1] * 3, device="cpu")
    b = render.extract_mesh(density, 25.0, [-1] * 3, [1] * 3, device="cuda:0")
    assert len(a.faces) == len(b.faces)
    np.testing.assert_allclose(np.sort(b.vertices, axis=0), np.sort(a.vertices, axis=0), atol=1e-5)


def test_collision_cpu_and_cuda_agree():
    import trimesh

    from pchands_warp.physics import collision

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    points = np.random.default_rng(2).uniform(-0.07, 0.07, (500, 3))
    cpu = collision.CollisionMesh(mesh.vertices, mesh.faces, device="cpu")
    gpu = collision.CollisionMesh(mesh.vertices, mesh.faces, device="cuda:0")
    np.testing.assert_allclose(gpu.signed_distance(points), cpu.signed_distance(points), atol=1e-6)
    for mode in (collision.PENETRATION, collision.CLEARANCE, collision.SIGMOID):
        (la, ga), (lb, gb) = cpu.penalty(points, mode), gpu.penalty(points, mode)
        np.testing.assert_allclose(lb, la, rtol=1e-5)
        np.testing.assert_allclose(gb, ga, atol=1e-5)
    many = np.random.default_rng(3).uniform(-0.07, 0.07, (collision.SORTED_QUERY_MIN_POINTS + 123, 3))
    np.testing.assert_allclose(gpu.signed_distance(many), cpu.signed_distance(many), atol=1e-6)  # in Morton order


def test_elastic_cpu_and_cuda_agree():
    from pchands_warp.physics import elastic
    from pchands_warp.profiling.physics import tet_grid

    rest, tets = tet_grid(300)
    x = rest + np.random.default_rng(3).normal(scale=0.05, size=rest.shape)
    for material in ("neo_hookean", "arap"):
        cpu = elastic.TetModel(rest, tets, "cpu")
        gpu = elastic.TetModel(rest, tets, "cuda:0")
        (ea, ga), (eb, gb) = cpu.energy(x, material, 1e4, 4e4), gpu.energy(x, material, 1e4, 4e4)
        # per-tet energies of near-rest tets cancel in float32: compare at the scale of the largest one
        np.testing.assert_allclose(eb, ea, rtol=1e-4, atol=1e-6 * np.abs(ea).max())
        np.testing.assert_allclose(gb, ga, rtol=1e-3, atol=1e-3 * np.abs(ga).max())
        np.testing.assert_allclose(gpu.hessian(x, material, 1e4, 4e4), cpu.hessian(x, material, 1e4, 4e4),
                                   rtol=1e-3, atol=1e-3 * np.abs(cpu.hessian(x, material, 1e4, 4e4)).max())


def test_surface_contact_and_self_collision_on_cuda():
    import trimesh

    from pchands_warp.physics import contact, surface
    from pchands_warp.physics.self_collision import SelfCollision

    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    x = mesh.vertices + np.random.default_rng(4).normal(scale=0.003, size=mesh.vertices.shape)
    for fn in (surface.surface_arap, surface.laplacian_smoothing):
        (ea, ga), (eb, gb) = fn(mesh.vertices, mesh.faces, x, device="cpu"), fn(mesh.vertices, mesh.faces, x,
                                                                                device="cuda:0")
        np.testing.assert_allclose(eb, ea, rtol=1e-3, atol=1e-9)
        np.testing.assert_allclose(gb, ga, atol=1e-3 * np.abs(ga).max())
    a, b = np.random.default_rng(5).uniform(0, 0.05, (2, 500, 3))
    np.testing.assert_array_equal(contact.contact_map(a, b, device="cuda:0"), contact.contact_map(a, b, device="cpu"))
    m = pw.load_manipulator("allegro_hand_right")
    q = m.sample(32, seed=1)
    (la, ga), (lb, gb) = SelfCollision(m, device="cpu").penetration(q), SelfCollision(m, device="cuda:0").penetration(q)
    np.testing.assert_allclose(lb, la, rtol=1e-3, atol=1e-9)
    np.testing.assert_allclose(gb, ga, atol=1e-3 * max(np.abs(ga).max(), 1e-9))


def test_simulation_on_cuda_matches_the_cpu():
    from pchands_warp.sim.runner import Jitter, simulate
    from pchands_warp.sim.scene import PlacedObject, Scene
    from pchands_warp.sim.stage import open_scene
    from pchands_warp.sim.trajectory import hold

    scene = open_scene(Scene("robotiq_2f85", base_pos=(0.3, 0.3, 0.4),
                             objects=[PlacedObject("tomato_soup_can", (0.0, 0.0, 0.03))]))
    m = scene.manipulator
    traj = hold(m, scene.base0, np.clip(np.zeros(m.dof), m.lower, m.upper), 1.0)
    cpu = simulate(scene, traj, jitter=Jitter(0.0, 0.0), device="cpu").arrays()
    gpu = simulate(scene, traj, worlds=4, jitter=Jitter(0.0, 0.0), device="cuda:0").arrays()
    assert str(gpu["solver"]) == "mujoco-warp" and gpu["object_pose"].shape[1] == 4
    np.testing.assert_allclose(gpu["object_pose"][-1, :, 0, :3], np.repeat(cpu["object_pose"][-1, :, 0, :3], 4, 0),
                               atol=2e-3)
    np.testing.assert_allclose(gpu["body_q"][-1, 0, 0, :3], cpu["body_q"][-1, 0, 0, :3], atol=1e-3)


def test_raycast_and_grid_sampling_cpu_and_cuda_agree():
    import trimesh

    from pchands_warp import render

    box = trimesh.creation.box(extents=[0.1, 0.2, 0.15])
    camera = render.Camera.look_at([0.3, 0.1, 0.2], [0, 0, 0], 0.8, 32, 24)
    cpu = render.render_meshes([box], [(0.8, 0.3, 0.2)], camera, light=(0.2, 0.3, 0.9), device="cpu")
    gpu = render.render_meshes([box], [(0.8, 0.3, 0.2)], camera, light=(0.2, 0.3, 0.9), device="cuda:0")
    np.testing.assert_array_equal(gpu[2], cpu[2])
    np.testing.assert_allclose(gpu[0], cpu[0], atol=1e-5)
    rng = np.random.default_rng(4)
    grid, points = rng.normal(size=(8, 9, 7, 4)), rng.uniform(-1, 1, (5000, 3))
    np.testing.assert_allclose(render.sample_grid(grid, points, [-1] * 3, [1] * 3, device="cuda:0"),
                               render.sample_grid(grid, points, [-1] * 3, [1] * 3, device="cpu"), atol=1e-5)
    torch = pytest.importorskip("torch")
    if torch.cuda.is_available():
        grads = []
        for dev in ("cpu", "cuda"):
            g = torch.tensor(grid, dtype=torch.float32, device=dev, requires_grad=True)
            render.sample_grid(g, torch.tensor(points, dtype=torch.float32, device=dev), [-1] * 3, [1] * 3).sum() \
                .backward()
            grads.append(g.grad.cpu().numpy())
        np.testing.assert_allclose(grads[1], grads[0], atol=1e-4)


def test_grasp_energies_and_gradients_cpu_and_cuda_agree():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    from pchands_warp.grasp.problem import GraspProblem
    from pchands_warp.grasp.target import GraspObject

    m = pw.load_manipulator("allegro_hand_right")
    results = []
    for dev in ("cpu", "cuda:0"):
        problem = GraspProblem(m, GraspObject("tomato_soup_can", dev))
        params = problem.initial(8, seed=0)
        with torch.no_grad():
            params.position.mul_(0.9)  # closer in, so contact, penetration and closure are all active
        total, terms = problem.objective().evaluate(params)
        total.sum().backward()
        results.append(({k: v.detach().cpu().numpy() for k, v in terms.items()},
                        {k: v.grad.cpu().numpy() for k, v in params.tensors().items()}))
    (cpu_terms, cpu_grads), (gpu_terms, gpu_grads) = results
    for name in cpu_terms:
        np.testing.assert_allclose(gpu_terms[name], cpu_terms[name], rtol=1e-3, atol=1e-7)
    for name in cpu_grads:
        scale = np.abs(cpu_grads[name]).max()
        np.testing.assert_allclose(gpu_grads[name], cpu_grads[name], rtol=1e-2, atol=1e-3 * scale)


def test_grasp_synthesis_replayed_as_a_cuda_graph_matches_eager_steps():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    from pchands_warp.grasp.synthesis import synthesize

    runs = [synthesize("allegro_hand_right", "tomato_soup_can", candidates=16, steps=12, device="cuda:0",
                       cuda_graph=graph) for graph in (False, True)]
    eager, graphed = ({t: e[np.argsort(g.candidate)] for t, e in g.energies.items()} for g in runs)
    for term in eager:  # the same steps: only the order of atomic sums differs
        np.testing.assert_allclose(graphed[term], eager[term], rtol=1e-2, atol=1e-6, err_msg=term)
    np.testing.assert_allclose(runs[1].history["total"], runs[0].history["total"], rtol=1e-3)


def test_retarget_and_refinement_cpu_and_cuda_agree():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("torch has no CUDA")
    from pchands_warp.retarget.contacts import fingertip_contacts
    from pchands_warp.retarget.metrics import hull_points_world
    from pchands_warp.retarget.motion import default_motion_path, load_motion
    from pchands_warp.retarget.objects import ObjectGeometry
    from pchands_warp.retarget.pointspace import finger_maps
    from pchands_warp.retarget.refine import refine
    from pchands_warp.retarget.solve import retarget

    motion = load_motion(default_motion_path())
    maps = finger_maps("allegro_hand_right", samples=512)
    cpu = retarget(motion, "allegro_hand_right", "points", maps=maps, device="cpu")
    gpu = retarget(motion, "allegro_hand_right", "points", maps=maps, device="cuda:0")
    # per frame and finger the errors agree; q is not compared: a finger whose three flexion joints reach an
    # in-plane target has a null space, along which the two devices' rounding drifts apart (0.3 rad on an H100)
    np.testing.assert_allclose(gpu.error, cpu.error, atol=1e-5)
    objects = {d: ObjectGeometry.load(motion.object, motion.object_pose, d) for d in ("cpu", "cuda:0")}
    points = hull_points_world(cpu, 0.01)
    terms = {d: [t.cpu().numpy() for t in o.penalties(o.to_local(torch.tensor(points, dtype=torch.float32,
                                                                                device=d)))]
             for d, o in objects.items()}
    for a, b in zip(terms["cuda:0"], terms["cpu"]):
        np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-9)
    human = fingertip_contacts(objects["cpu"], motion.fingertips)
    results = {d: refine(cpu, objects[d], human, steps=5, spacing=0.01, device=d) for d in objects}
    for name, value in results["cpu"].after.items():
        assert results["cuda:0"].after[name] == pytest.approx(value, rel=1e-3, abs=1e-7)


def test_registration_nearest_points_and_fit_on_cuda():
    torch = pytest.importorskip("torch")
    from pchands_warp.physics.nearest import NearestPoints
    from pchands_warp.registration.register import DEFAULT_STAGES, register, with_stages
    from pchands_warp.registration.stage import load_template
    from pchands_warp.registration.synthetic import synthetic_scan

    rng = np.random.default_rng(0)
    points, queries = rng.random((2000, 3)) * 0.1, rng.random((500, 3)) * 0.1
    cpu = NearestPoints(points, 0.01).query(queries)
    gpu = NearestPoints(torch.tensor(points, dtype=torch.float32, device="cuda:0"), 0.01).query(
        torch.tensor(queries, dtype=torch.float32, device="cuda:0"))
    np.testing.assert_array_equal(gpu[0].cpu().numpy(), cpu[0])
    human = load_template("human_hand_right")
    scan = synthetic_scan(human, seed=1, n_points=3000, partial=True)
    stages = with_stages(DEFAULT_STAGES, 0.5)
    on_cpu = register(human, scan.target, stages=stages, device="cpu")
    on_gpu = register(human, scan.target, stages=stages, device="cuda:0")
    assert abs(on_gpu.surface_error_mm - on_cpu.surface_error_mm) < 0.05
    np.testing.assert_allclose(on_gpu.q, on_cpu.q, atol=np.radians(1.0))

