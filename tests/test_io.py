"""Loaders and the USD writer: round trips, faithful names, clear errors, whole-or-nothing writes."""

from dataclasses import replace

import numpy as np
import pytest

import pchands_warp as pw
from pchands_warp.core.errors import ManipulatorFileError
from pchands_warp.io.mjcf import load_mjcf
from pchands_warp.io.urdf import load_urdf, to_urdf
from pchands_warp.io.usd import read_manipulator, write_manipulator

BUNDLED = pw.bundled_manipulators()


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_stage_matches_its_urdf(name, data_dir):
    stage = pw.load_manipulator(name)
    urdf = load_urdf(data_dir / "urdf" / f"{name}.urdf", root="eef_link")
    assert stage.body_names == urdf.body_names and stage.joint_names == urdf.joint_names
    np.testing.assert_allclose(stage.lower, urdf.lower, atol=1e-6)
    np.testing.assert_allclose(stage.upper, urdf.upper, atol=1e-6)
    assert stage.has_anchors and stage.eef_body == "eef_link"
    assert stage.collision_shapes  # convex hulls of meshes, or the primitives of the human hand
    meshes = [s for s in stage.collision_shapes if s.kind == "mesh"]
    assert all(s.vertices is not None and len(s.faces) >= 4 for s in meshes)
    q = urdf.sample(16, seed=4)
    np.testing.assert_allclose(pw.fk(stage, q).anchors, pw.fk(urdf, q).anchors, atol=1e-6)


def test_urdf_keeps_every_link_and_all_joints(data_dir):
    m = load_urdf(data_dir / "urdf" / "shadow_hand_right.urdf")
    assert m.n_bodies == 54 and "root0" in m.body_names and "A_21" in m.body_names
    assert m.dof == 24 and m.joint_names[0] == "x_joint"


def test_usd_round_trip_of_a_urdf_load(tmp_path, data_dir):
    m = load_urdf(data_dir / "urdf" / "schunk_hand_right.urdf", root="eef_link")
    m = replace(m, collision_shapes=[s for s in m.collision_shapes if s.kind != "mesh"])  # the copies carry no meshes
    path = write_manipulator(m, tmp_path / "schunk.usda")
    back = read_manipulator(path)
    assert back.body_names == m.body_names and back.joint_names == m.joint_names
    np.testing.assert_allclose(back.body_mass, m.body_mass, rtol=1e-6)
    q = m.sample(8, seed=0)
    np.testing.assert_allclose(pw.fk(back, q).body_pos, pw.fk(m, q).body_pos, atol=1e-6)


def test_usd_stage_opens_as_plain_usd_physics(tmp_path):
    from pxr import Usd, UsdPhysics

    stage = Usd.Stage.Open(str(pw.io.library.stages_dir() / "manipulators" / "allegro_hand_right.usda"))
    joints = [p for p in stage.Traverse() if p.IsA(UsdPhysics.RevoluteJoint)]
    bodies = [p for p in stage.Traverse() if p.HasAPI(UsdPhysics.RigidBodyAPI)]
    assert len(joints) == 16 and len(bodies) == 46
    assert stage.GetDefaultPrim().HasAPI(UsdPhysics.ArticulationRootAPI)


def test_writer_refuses_to_overwrite(tmp_path, data_dir):
    m = pw.load_manipulator("robotiq_2f85")
    target = tmp_path / "out.usda"
    target.write_text("user data")
    with pytest.raises(FileExistsError, match="out.usda"):
        write_manipulator(m, target)
    assert target.read_text() == "user data"
    with pytest.raises(ValueError, match="is an input of this run"):
        write_manipulator(m, m.source, overwrite=True)


def test_writer_leaves_nothing_on_failure(tmp_path):
    m = pw.load_manipulator("robotiq_2f85")
    m = replace(m, collision_shapes=[replace(m.collision_shapes[0], kind="torus"), *m.collision_shapes[1:]])
    with pytest.raises(ValueError, match="unknown kind 'torus'"):
        write_manipulator(m, tmp_path / "bad.usda")
    assert list(tmp_path.iterdir()) == []


def test_urdf_export_round_trips(tmp_path, data_dir):
    m = load_urdf(data_dir / "urdf" / "armar_hand_right.urdf", root="eef_link")
    path = tmp_path / "armar.urdf"
    path.write_text(to_urdf(m))
    back = load_urdf(path)
    q = m.sample(8, seed=1)
    assert back.joint_names == m.joint_names
    np.testing.assert_allclose(pw.fk(back, q).anchors, pw.fk(m, q).anchors, atol=1e-6)


def test_urdf_export_of_mjcf_bodies_with_several_joints_pivots_and_refs(tmp_path, data_dir):
    """finger.xml: a body with two joints, joints off their body origin, leaders with a ref, an MJCF equality
    (ignored). Every body of the URDF lands where the MJCF model puts it."""
    m = load_mjcf(data_dir / "finger.xml")
    path = tmp_path / "finger.urdf"
    path.write_text(to_urdf(m))
    back = load_urdf(path)
    assert back.joint_names == m.joint_names
    q = m.sample(16, seed=2)
    ours, theirs = pw.fk(m, q), pw.fk(back, q)
    for i, body in enumerate(m.body_names):
        j = back.body_index(body)
        np.testing.assert_allclose(theirs.body_pos[:, j], ours.body_pos[:, i], atol=1e-6, err_msg=body)
        np.testing.assert_allclose(np.abs(np.sum(theirs.body_quat[:, j] * ours.body_quat[:, i], axis=-1)), 1.0,
                                   atol=1e-6, err_msg=body)


URDF_HEAD = '<robot name="bad"><link name="a"/><link name="b"/>'


@pytest.mark.parametrize("body, message", [
    ("<robot", "XML"),
    ('<robot name="x"><link/></robot>', "<link>: has no name"),
    (URDF_HEAD + '<joint name="j" type="floating"><parent link="a"/><child link="b"/></joint></robot>',
     "joint 'j': type 'floating'"),
    (URDF_HEAD + '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>',
     "joint 'j' <limit>: is required"),
    (URDF_HEAD + '<joint name="j" type="fixed"><parent link="a"/><child link="c"/></joint></robot>',
     "link 'c' is not defined"),
    (URDF_HEAD + '<joint name="j" type="fixed"><parent link="a"/><child link="b"/><origin xyz="1 2"/></joint></robot>',
     "origin xyz: expected 3 numbers"),
    (URDF_HEAD + '<joint name="j" type="revolute"><parent link="a"/><child link="b"/><limit lower="0" upper="1"/>'
     '<mimic joint="nope"/></joint></robot>', "mimics 'nope'"),
    ('<sdf/>', "must be <robot>"),
])
def test_malformed_urdf_names_file_and_element(tmp_path, body, message):
    path = tmp_path / "bad.urdf"
    path.write_text(body)
    with pytest.raises(ManipulatorFileError, match=message) as info:
        load_urdf(path)
    assert str(path) in str(info.value)


def test_unsupported_mjcf_joint(tmp_path):
    path = tmp_path / "ball.xml"
    path.write_text('<mujoco><worldbody><body name="b"><joint name="ball" type="ball"/><geom size="0.01"/></body>'
                    '</worldbody></mujoco>')
    with pytest.raises(ManipulatorFileError, match="joint 'ball': type mjJNT_BALL is not supported"):
        load_mjcf(path)


def test_malformed_mjcf(tmp_path):
    path = tmp_path / "broken.xml"
    path.write_text("<mujoco><worldbody><body name='b'><joint type='hinge' range='a b'/></body></worldbody></mujoco>")
    with pytest.raises(ManipulatorFileError, match="broken.xml: MJCF"):
        load_mjcf(path)


def test_not_a_manipulator_stage(tmp_path):
    path = tmp_path / "empty.usda"
    path.write_text('#usda 1.0\n(defaultPrim = "x")\ndef Xform "x" {}\n')
    with pytest.raises(ManipulatorFileError, match="not a manipulator stage"):
        read_manipulator(path)


def test_unknown_name_lists_bundled():
    with pytest.raises(FileNotFoundError, match="allegro_hand_right"):
        pw.load_manipulator("no_such_hand")


def test_loading_by_path_and_extension(data_dir):
    assert pw.load_manipulator(data_dir / "urdf" / "robotiq_2f85.urdf").dof == 7
    assert pw.load_manipulator(data_dir / "finger.xml").dof == 6
    with pytest.raises(ValueError, match="unknown manipulator format"):
        pw.load_manipulator(data_dir / "urdf" / "README.md")
