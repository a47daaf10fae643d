"""Grasp synthesis: each energy term against a reference on a case with a known answer (a sphere between the two
pads of a box gripper built here), gradients against finite differences, the union signed distance of an
object's parts, the synergy-space decoding, and a synthesis run that finds a clean grasp of a box."""

import numpy as np
import pytest
import torch
import trimesh
from numdiff import central_difference

import pchands_warp as pw
from pchands_warp.grasp import energy
from pchands_warp.grasp.problem import GraspParameters, GraspProblem, JointSpace, contact_set, fibonacci_hemisphere
from pchands_warp.grasp.target import GraspObject
from pchands_warp.io.objects import write_object_stage
from pchands_warp.model.anchors import FINGERTIPS, THUMB_TIP

PAD = (0.02, 0.01, 0.04)  # box pad extents (x, y, z), m
SPHERE_RADIUS = 0.025


def gripper_urdf(path) -> str:
    """Two box pads on prismatic joints closing along y (q = half the gap between their inner faces), a box
    palm, the 22 anchors on the pads' inner faces (thumb anchors on the left pad, the rest on the right)."""
    links = ['<link name="palm"><collision><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.12 0.01"/>'
             '</geometry></collision></link>']
    joints = []
    for side, sign, mimic in (("left", -1, ""), ("right", 1, '<mimic joint="left_joint" multiplier="1"/>')):
        links.append(f'<link name="{side}"><collision><origin xyz="0 {sign * PAD[1] / 2} 0.05"/><geometry>'
                     f'<box size="{PAD[0]} {PAD[1]} {PAD[2]}"/></geometry></collision></link>')
        joints.append(f'<joint name="{side}_joint" type="prismatic"><parent link="palm"/><child link="{side}"/>'
                      f'<axis xyz="0 {sign} 0"/><limit lower="0.0" upper="0.05" effort="10" velocity="1"/>{mimic}'
                      '</joint>')
    heights = (0.035, 0.045, 0.065, 0.05)  # per finger: three phalanx anchors, then the tip at the pad's centre
    for a in range(22):
        if a >= 20:
            parent, xyz = "palm", f"0 {0.02 * (1 if a == 21 else -1)} 0.01"
        else:
            finger, k = divmod(a, 4)
            parent = "left" if finger == 0 else "right"
            xyz = f"0 0 {heights[k]}"
        links.append(f'<link name="A_{a:02d}"/>')
        joints.append(f'<joint name="A_{a:02d}_joint" type="fixed"><parent link="{parent}"/>'
                      f'<child link="A_{a:02d}"/><origin xyz="{xyz}"/></joint>')
    text = f'<robot name="box_gripper">{"".join(links)}{"".join(joints)}</robot>'
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def gripper(tmp_path_factory):
    return pw.load_manipulator(gripper_urdf(tmp_path_factory.mktemp("gripper") / "box_gripper.urdf"))


def object_stage(path, mesh, name):
    return write_object_stage(path / f"{name}.usda", name, mesh, [mesh], mass=0.2)


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    """A UV sphere whose poles lie on the y axis (where the pads touch it), standing on the origin."""
    mesh = trimesh.creation.uv_sphere(radius=SPHERE_RADIUS, count=[64, 64])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    return GraspObject(object_stage(tmp_path_factory.mktemp("sphere"), mesh, "sphere"), table_height=-1.0)


def pads_around(problem: GraspProblem, half_gap: float) -> GraspParameters:
    """Leaves with the gripper's pad centres at the sphere's centre, closing along world y, the palm below."""
    centre = problem.target.centre
    pose = np.array([[centre[0], centre[1], centre[2] - 0.05, 0.0, 0.0, 0.0, 1.0]])
    return problem.leaves_at(pose, np.array([[half_gap]]))


def test_contact_anchors_are_distinct_and_the_thumb_opposes_the_fingers(gripper):
    c = contact_set(gripper)
    assert sorted(c.anchors) == [0, 1, 2, 3, 4, 5, 6, 7]  # fingers 2-4 repeat finger 1 on the right pad
    np.testing.assert_allclose(c.force[np.isin(c.anchors, FINGERTIPS)], [1.0, 1.0])
    assert np.all(c.force[~np.isin(c.anchors, FINGERTIPS)] == 0)
    hand = contact_set(pw.load_manipulator("allegro_hand_right"))
    tips = np.isin(hand.anchors, FINGERTIPS)
    np.testing.assert_allclose(hand.force[hand.anchors == THUMB_TIP], [1.0])
    np.testing.assert_allclose(hand.force[tips & (hand.anchors != THUMB_TIP)], [1 / 3] * 3)


def test_contact_distance_matches_numpy_and_its_gradient():
    rng = np.random.default_rng(0)
    d = rng.uniform(-0.02, 0.02, (4, 6))
    w = rng.uniform(0.2, 1.0, 6)
    expected = (w * (np.sqrt(d ** 2 + energy.CONTACT_EPS ** 2) - energy.CONTACT_EPS)).sum(1)
    t = torch.tensor(d, requires_grad=True)
    value = energy.contact_distance(t, w)
    np.testing.assert_allclose(value.detach().numpy(), expected, rtol=1e-12)
    value.sum().backward()
    fd = central_difference(lambda: energy.contact_distance(torch.tensor(d), w).sum().item(), d, 1e-7)
    np.testing.assert_allclose(t.grad.numpy(), fd, rtol=1e-6, atol=1e-9)


def test_force_closure_vanishes_for_antipodal_contacts_and_matches_numpy():
    centre = np.array([0.1, -0.2, 0.05])
    antipodal = np.array([[centre + [0.0, -0.03, 0.0], centre + [0.0, 0.03, 0.0]]])
    inward = np.array([[[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]])
    value = energy.force_closure(torch.tensor(antipodal), torch.tensor(inward), [1.0, 1.0], centre, 0.05)
    assert value.item() == pytest.approx(0.0, abs=1e-15)
    same_way = energy.force_closure(torch.tensor(antipodal), torch.tensor(-np.abs(inward)), [1.0, 1.0], centre, 0.05)
    assert same_way.item() == pytest.approx(4.0)  # two unit forces along -y, no torque (both act along their arm)
    rng = np.random.default_rng(1)
    x, n, w = rng.normal(size=(3, 5, 3)), rng.normal(size=(3, 5, 3)), rng.uniform(0, 1, 5)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    g = np.zeros((3, 6, 15))  # the grasp matrix G = [I ...; [x_i]x ...] of DexGraspNet, one per candidate
    for b in range(3):
        for i in range(5):
            r = (x[b, i] - centre) / 0.05
            g[b, :3, 3 * i:3 * i + 3] = np.eye(3) * w[i]
            g[b, 3:, 3 * i:3 * i + 3] = w[i] * np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    expected = np.sum(np.einsum("bij,bj->bi", g, n.reshape(3, 15)) ** 2, axis=1)
    xt = torch.tensor(x, requires_grad=True)
    value = energy.force_closure(xt, torch.tensor(n), w, centre, 0.05)
    np.testing.assert_allclose(value.detach().numpy(), expected, rtol=1e-10)
    value.sum().backward()
    fd = central_difference(lambda: energy.force_closure(torch.tensor(x), torch.tensor(n), w, centre,
                                                         0.05).sum().item(), x, 1e-7)
    np.testing.assert_allclose(xt.grad.numpy(), fd, rtol=1e-6, atol=1e-6)


def test_sliding_normals_keep_the_face_normal_and_turn_like_a_sphere_of_their_radius():
    rng = np.random.default_rng(2)
    radius = 0.04
    n = rng.normal(size=(6, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    closest = radius * n  # points of a sphere of that radius about the origin, with its outward normals
    points = closest + 0.003 * n  # queried 3 mm outside
    x = torch.tensor(points, requires_grad=True)
    sliding = energy.sliding_normals(x, torch.tensor(closest), torch.tensor(n), radius)
    np.testing.assert_allclose(sliding.detach().numpy(), n, atol=1e-15)  # the value where queried
    step = 1e-4 * np.cross(n, rng.normal(size=(6, 3)))  # a small slide along the surface
    moved = energy.sliding_normals(torch.tensor(points + step), torch.tensor(closest), torch.tensor(n), radius)
    on_sphere = (closest + step) / np.linalg.norm(closest + step, axis=1, keepdims=True)
    np.testing.assert_allclose(moved.numpy(), on_sphere, atol=2e-7)  # = the sphere's normal to first order
    weights = rng.normal(size=(6, 3))
    (sliding * torch.tensor(weights)).sum().backward()
    fd = central_difference(lambda: float((energy.sliding_normals(torch.tensor(points), torch.tensor(closest),
                                                                  torch.tensor(n), radius).numpy() * weights).sum()),
                            points, 1e-7)
    np.testing.assert_allclose(x.grad.numpy(), fd, rtol=1e-6, atol=1e-6)


def test_penetration_terms_match_numpy():
    d = np.array([[-0.01, -0.001, 0.0, 0.002, 0.5]])
    np.testing.assert_allclose(energy.penetration(torch.tensor(d)).numpy(), [1e-4 + 1e-6])
    np.testing.assert_allclose(energy.penetration(torch.tensor(d), "sigmoid").numpy(),
                               [-np.sum(1.0 / (1.0 + np.exp(-20.0 * d)))])  # Pokhariya, thesis, eq. 3.8, k = 20
    with pytest.raises(ValueError, match="penetration mode"):
        energy.penetration(torch.tensor(d), "cubic")


def test_union_of_parts_signed_distance_and_gradient(tmp_path):
    """Two overlapping boxes: the union's distance is the smaller of the two (numpy reference of a box SDF),
    negative inside either, and its gradient matches finite differences."""
    a = trimesh.creation.box(extents=[0.06, 0.04, 0.04])
    b = trimesh.creation.box(extents=[0.04, 0.04, 0.08])
    b.apply_translation([0.03, 0.0, 0.0])
    stage = write_object_stage(tmp_path / "two.usda", "two", trimesh.util.concatenate([a, b]), [a, b], mass=0.1)
    target = GraspObject(stage)
    shift = -np.array([(-0.03 + 0.05) / 2, 0.0, -0.04])  # the stage puts the bottom centre at the origin

    def box_sdf(p, centre, half):
        q = np.abs(p - centre) - half
        return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)

    rng = np.random.default_rng(2)
    points = rng.uniform([-0.06, -0.04, -0.02], [0.08, 0.04, 0.1], (400, 3))
    expected = np.minimum(box_sdf(points, shift, [0.03, 0.02, 0.02]),
                          box_sdf(points, shift + [0.03, 0, 0], [0.02, 0.02, 0.04]))
    t = torch.tensor(points, requires_grad=True)
    d = target.signed_distance(t)
    np.testing.assert_allclose(d.detach().numpy(), expected, atol=2e-6)
    away = np.abs(expected) > 2e-3  # away from the surface, where the closest feature cannot switch under eps
    d.sum().backward()
    fd = central_difference(lambda: target.signed_distance(torch.tensor(points)).sum().item(), points, 1e-5)
    np.testing.assert_allclose(t.grad.numpy()[away], fd[away], atol=2e-3)
    near = target.surface(torch.tensor(points), max_distance=0.005)
    far = expected > 0.005 + 1e-4  # outside, beyond the radius (points deeper inside are not seen either)
    assert not near.hit.numpy()[far].any() and np.all(near.d.numpy()[far] == 0.005)
    assert target.narrowest_width()[0] == pytest.approx(0.04)
    with pytest.raises(ValueError, match="max_distance"):
        target.surface(torch.tensor(points), max_distance=0.0)


def test_sphere_between_the_pads_known_answers(gripper, sphere):
    """At a half gap just above the radius: no penetration, force closure zero, the tips on the surface; closed
    2 mm further the pads penetrate by the numpy depth of their points inside the sphere."""
    problem = GraspProblem(gripper, sphere).exact()
    with torch.no_grad():
        e = problem.energies(pads_around(problem, SPHERE_RADIUS + 2e-4))
    assert e["penetration"].item() == 0.0
    assert e["closure"].item() < 1e-8
    offsets = np.array([-0.015, -0.005, 0.015, 0.0])  # anchor heights about the equator (tips on it)
    d = np.sqrt((SPHERE_RADIUS + 2e-4) ** 2 + offsets ** 2) - SPHERE_RADIUS
    rho = np.sqrt(d ** 2 + energy.CONTACT_EPS ** 2) - energy.CONTACT_EPS
    assert e["contact"].item() == pytest.approx(2 * np.dot([0.3, 0.3, 0.3, 1.0], rho), rel=0.02)
    assert e["table"].item() == 0.0 and e["self_collision"].item() == 0.0 and e["limits"].item() == 0.0
    tip_distance = problem.state(pads_around(problem, SPHERE_RADIUS + 2e-4), fresh=True).contact_surface.d
    tips = np.isin(problem.contacts.anchors, [3, 7])
    np.testing.assert_allclose(tip_distance.detach().numpy()[tips], 2e-4, atol=1e-5)
    params = pads_around(problem, SPHERE_RADIUS - 2e-3)
    with torch.no_grad():
        squeezed = problem.energies(params)
        hull = problem.state(params, fresh=True).hull[0].numpy()
    depth = np.maximum(SPHERE_RADIUS - np.linalg.norm(hull - problem.target.centre, axis=1), 0.0)
    assert squeezed["penetration"].item() == pytest.approx(np.sum(depth ** 2), rel=0.1)
    assert squeezed["penetration"].item() > 1e-5
    with torch.no_grad():
        wider = problem.energies(pads_around(problem, SPHERE_RADIUS + 0.01))
    assert wider["contact"].item() > e["contact"].item() and wider["penetration"].item() == 0.0


def test_composed_gradient_matches_finite_differences(gripper, sphere):
    problem = GraspProblem(gripper, sphere)
    pads = pads_around(problem, SPHERE_RADIUS - 1.5e-3)
    params = GraspParameters(**{k: v.detach().double().clone() for k, v in pads.tensors().items()})
    params.position[0, 0] += 0.04  # 2 mm off-centre and tilted, so every term but the limits is active
    params.rotation[0] = torch.tensor([1.0, 0.0, 0.05, 0.0, 1.0, 0.03], dtype=torch.float64)
    for v in params.tensors().values():
        v.requires_grad_(True)
    objective = problem.objective()
    total, terms = objective.evaluate(params)
    assert terms["penetration"].item() > 0 and terms["closure"].item() > 0
    total.sum().backward()
    for name in ("position", "rotation", "coordinates"):
        value = getattr(params, name).detach().numpy().copy()

        def f(value=value, name=name):
            probe = GraspParameters(**{**{k: v.detach() for k, v in params.tensors().items()},
                                       name: torch.tensor(value)})
            return float(objective.evaluate(probe)[0].sum())

        fd = central_difference(f, value, 2e-5)
        np.testing.assert_allclose(getattr(params, name).grad.numpy(), fd, rtol=3e-2, atol=3e-3 * np.abs(fd).max())


def test_candidates_start_around_the_object_with_the_palm_facing_it(gripper, sphere):
    directions = fibonacci_hemisphere(32)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert directions[:, 2].min() >= 0.0 and directions[:, 2].max() > 0.9
    problem = GraspProblem(gripper, sphere)
    params = problem.initial(16, seed=0)
    approach, _, palm, _, _ = problem.approach_frame()
    poses = problem.poses(params)
    from pchands_warp.core.transforms import quat_rotate

    to_object = problem.target.centre - (poses[:, :3] + quat_rotate(poses[:, 3:], np.broadcast_to(palm, (16, 3))))
    facing = np.einsum("bi,bi->b", quat_rotate(poses[:, 3:], np.broadcast_to(approach, (16, 3))),
                       to_object / np.linalg.norm(to_object, axis=1, keepdims=True))
    np.testing.assert_allclose(facing, 1.0, atol=1e-6)
    with torch.no_grad():
        e = problem.exact().energies(params)
    assert e["penetration"].max().item() < 1e-6  # open jaws straddle the sphere or stand off it
    assert JointSpace(gripper).configuration(params).shape == (16, 1)


@pytest.fixture(scope="module")
def synergy_model():
    from pchands_warp.synergy.model import SynergyModel

    return SynergyModel.fit(["robotiq_2f85", "allegro_hand_right"], samples_per_manipulator=300, epochs=20,
                            align_rounds=0)


def test_synergy_space_decodes_like_the_model_and_its_ik_step_is_differentiable(synergy_model):
    from pchands_warp.grasp.synergy_space import SynergySpace
    from pchands_warp.kinematics.ik import solve_anchors
    from pchands_warp.model.anchors import ANCHOR_WEIGHTS

    hand = pw.load_manipulator("allegro_hand_right")
    space = SynergySpace(synergy_model, hand, k=3)
    rng = np.random.default_rng(3)
    s = rng.normal(0.0, 0.5, (4, 3)) * np.sqrt(synergy_model.pca_variance[:3])
    root = synergy_model.frames[1].inverse_apply(synergy_model.decode_anchors(hand, s))
    with torch.no_grad():
        np.testing.assert_allclose(space.anchors(torch.tensor(s, dtype=torch.float32)).numpy(), root, atol=1e-5)
    leaf = space.leaf(np.clip(hand.sample(4, seed=0), hand.lower, hand.upper))
    params = GraspParameters(None, None, leaf)  # the space reads the coordinates only
    for _ in range(30):  # one IK iteration per refresh converges to the IK solution of the decoded anchors
        space.refresh(params)
    with torch.no_grad():
        q = space.configuration(params).numpy()
    target = space.anchors(leaf).detach().double().numpy()
    reference = solve_anchors(hand, target, ANCHOR_WEIGHTS, iterations=80).q
    def residual(qq):
        return np.average(np.linalg.norm(pw.fk(hand, qq).anchors - target, axis=-1), axis=1, weights=ANCHOR_WEIGHTS)

    assert np.all(residual(np.clip(q, hand.lower, hand.upper)) <= residual(reference) + 2e-3)
    s64 = leaf.detach().double().numpy().copy()
    probe = torch.tensor(s64, requires_grad=True)
    weights = torch.tensor(rng.normal(size=(4, hand.dof)))
    (space.configuration(GraspParameters(None, None, probe.float())).double() * weights).sum().backward()
    fd = central_difference(lambda: float((space.configuration(
        GraspParameters(None, None, torch.tensor(s64, dtype=torch.float32))).double() * weights).sum()), s64, 1e-3)
    np.testing.assert_allclose(probe.grad.numpy(), fd, rtol=5e-2, atol=5e-2 * np.abs(fd).max())


def test_synthesis_in_synergy_space_runs_and_reports_every_term(synergy_model):
    from pchands_warp.grasp.problem import TERMS
    from pchands_warp.grasp.synergy_space import SynergySpace
    from pchands_warp.grasp.synthesis import synthesize

    gripper = pw.load_manipulator("robotiq_2f85")
    grasps = synthesize(gripper, "tomato_soup_can", candidates=8, steps=40,
                        space=SynergySpace(synergy_model, gripper, k=2))
    assert grasps.space == "synergy" and len(grasps) == 8
    assert set(grasps.energies) == set(TERMS) and np.all(np.isfinite(grasps.total))
    assert np.all(grasps.q >= gripper.lower - 1e-9) and np.all(grasps.q <= gripper.upper + 1e-9)
    assert grasps.history["total"][-1] < grasps.history["total"][0]
