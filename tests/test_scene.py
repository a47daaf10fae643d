"""Scenes and objects: composed stages validate, Newton's importer reads them faithfully, bad stages are named."""

import numpy as np
import pytest
import trimesh
from pxr import Sdf, Usd, UsdGeom, UsdPhysics
from stage_compare import assert_stages_match

from pchands_warp.io.files import save_stage_atomically
from pchands_warp.io.objects import bundled_objects, import_mesh_object, object_info
from pchands_warp.sim.scene import RAD, PlacedObject, Scene, bundled_scenes
from pchands_warp.sim.stage import describe_stage, open_scene, validate_stage

YCB = {"tomato_soup_can": 0.349, "mustard_bottle": 0.603, "potted_meat_can": 0.370, "mug": 0.118,
       "bleach_cleanser": 1.131}


def test_bundled_objects_carry_mass_parts_and_licence():
    assert bundled_objects() == sorted(YCB)
    for name, mass in YCB.items():
        info = object_info(name)
        assert info.mass == pytest.approx(mass, rel=1e-6)
        assert 0.05 < info.height < 0.3 and 0.02 < info.radius < 0.08
    from pchands_warp.io.library import stages_dir

    assert "CC BY 4.0" in (stages_dir() / "objects" / "LICENSE").read_text()


def test_object_mass_properties_match_trimesh_for_one_part(tmp_path):
    box = trimesh.creation.box((0.1, 0.2, 0.3))
    path = import_mesh_object(_write(box, tmp_path / "box.obj"), tmp_path / "objects", mass=2.0)
    stage = Usd.Stage.Open(str(path))
    api = UsdPhysics.MassAPI(stage.GetDefaultPrim())
    assert api.GetMassAttr().Get() == pytest.approx(2.0)
    np.testing.assert_allclose(api.GetCenterOfMassAttr().Get(), [0, 0, 0.15], atol=1e-3)  # origin: bottom centre
    expected = np.sort(np.diag(box.moment_inertia) * 2.0 / box.mass)
    np.testing.assert_allclose(np.sort(api.GetDiagonalInertiaAttr().Get()), expected, rtol=0.05)


def _write(mesh, path):
    mesh.export(path)
    return path


def test_mesh_import_caches_coacd_parts_next_to_the_stage(tmp_path, monkeypatch):
    import coacd

    mesh = _write(trimesh.creation.annulus(0.03, 0.05, 0.04), tmp_path / "ring.stl")
    first = import_mesh_object(mesh, tmp_path / "objects", mass=0.1)
    assert list((tmp_path / "objects" / ".coacd").glob("coacd_*.npz"))
    stage = Usd.Stage.Open(str(first))
    parts = [p for p in stage.GetDefaultPrim().GetChildren() if p.HasAPI(UsdPhysics.CollisionAPI)]
    assert len(parts) > 1  # a ring is not one convex hull

    def refuse(*args, **kwargs):
        raise AssertionError("coacd ran although its parts were cached")

    monkeypatch.setattr(coacd, "run_coacd", refuse)
    second = import_mesh_object(mesh, tmp_path / "objects", mass=0.1, name="ring_again")
    assert second.exists() and second != first


def test_mesh_import_rejects_unknown_formats_and_empty_meshes(tmp_path):
    (tmp_path / "x.txt").write_text("not a mesh")
    with pytest.raises(ValueError, match="x.txt: unsupported mesh format"):
        import_mesh_object(tmp_path / "x.txt", tmp_path, mass=1.0)
    with pytest.raises(ValueError, match="mass must be a positive number"):
        import_mesh_object(_write(trimesh.creation.box((0.1, 0.1, 0.1)), tmp_path / "b.obj"), tmp_path, mass=0.0)


def test_composed_scene_validates_and_newton_reads_it():
    import newton

    scene = Scene("robotiq_2f85", base_pos=(0.1, 0.0, 0.4), objects=[PlacedObject("tomato_soup_can", (0.0, 0.0, 0.0))])
    opened = open_scene(scene)
    assert validate_stage(opened.stage) == []
    text = describe_stage(opened.stage)
    assert "articulation /World/robotiq_2f85" in text and "object /World/Objects/tomato_soup_can: 0.349 kg" in text
    builder = newton.ModelBuilder()
    builder.add_usd(opened.stage, collapse_fixed_joints=True)
    labels = list(builder.joint_label)
    base = labels.index("/World/robotiq_2f85/base_joint")
    assert builder.joint_type[base] == newton.JointType.D6
    start = builder.joint_qd_start[base]
    np.testing.assert_allclose(builder.joint_target_ke[start:start + 6], [2e4] * 3 + [2e3] * 3, rtol=1e-5)
    finger = builder.joint_qd_start[labels.index("/World/robotiq_2f85/joints/r_00outer_knuckle_joint")]
    assert builder.joint_target_ke[finger] == pytest.approx(5.0, rel=1e-5)  # SI units back from per-degree USD
    assert builder.joint_armature[finger] == pytest.approx(1e-3)
    assert sum(j >= 0 for j in builder.joint_mimic_joint) == 5  # the 2F-85 linkage, from NewtonMimicAPI
    assert "/World/Objects/tomato_soup_can" in list(builder.body_label)


def test_scene_write_is_whole_and_never_overwrites(tmp_path):
    scene = Scene("franka_gripper")
    path = scene.write(tmp_path / "s.usda")
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match="s.usda: exists"):
        scene.write(path)
    assert path.read_bytes() == before and list(tmp_path.iterdir()) == [path]
    assert open_scene(path).manipulator.name == "franka_gripper"


def test_unknown_names_are_named():
    with pytest.raises(FileNotFoundError, match="no bundled object of that name"):
        Scene("robotiq_2f85", objects=[PlacedObject("teapot", (0, 0, 0))]).stage()
    with pytest.raises(FileNotFoundError, match="no bundled manipulator"):
        Scene("no_such_hand").stage()
    with pytest.raises(FileNotFoundError, match="no bundled scene"):
        open_scene("no_such_scene")


def test_validation_names_each_broken_prim():
    stage = Scene("robotiq_2f85", objects=[PlacedObject("mug", (0, 0, 0))]).stage()
    UsdPhysics.MassAPI(stage.GetPrimAtPath("/World/Objects/mug")).GetMassAttr().Set(0.0)
    loose = UsdGeom.Xform.Define(stage, "/World/Loose").GetPrim()
    UsdPhysics.RigidBodyAPI.Apply(loose)
    UsdPhysics.MassAPI.Apply(loose).CreateMassAttr(1.0)
    open_mesh = UsdGeom.Mesh.Define(stage, "/World/Sheet")
    open_mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)])
    open_mesh.CreateFaceVertexCountsAttr([3, 3])
    open_mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 1, 3, 2])
    UsdPhysics.CollisionAPI.Apply(open_mesh.GetPrim())
    problems = validate_stage(stage)
    assert any(p.startswith("/World/Objects/mug: rigid body without a positive mass") for p in problems)
    assert any(p.startswith("/World/Loose: free rigid body without a collision shape") for p in problems)
    assert any(p.startswith("/World/Sheet: non-watertight mesh used as a solid collider") for p in problems)
    assert len(problems) == 3


@pytest.mark.parametrize("name", ["lift_robotiq_2f85_tomato_soup_can", "relocate_allegro_hand_right_mustard_bottle",
                                  "wipe_shadow_hand_right_table"])
def test_bundled_example_scenes_are_the_task_scenes(name):
    from pchands_warp.tasks import example_scene

    assert name in bundled_scenes()
    bundled = open_scene(name)
    assert validate_stage(bundled.stage) == []
    fresh = example_scene(name.split("_")[0]).stage()
    assert_stages_match(bundled.stage, fresh)


def test_stage_writer_leaves_no_partial_file(tmp_path, monkeypatch):
    stage = Scene("franka_gripper").stage()
    monkeypatch.setattr(Sdf.Layer, "Export", lambda self, path: False)
    with pytest.raises(OSError, match="could not write"):
        save_stage_atomically(stage, tmp_path / "x.usda")
    assert list(tmp_path.iterdir()) == []


def test_drive_units_are_per_degree_in_usd():
    stage = Scene("allegro_hand_right").stage()
    joint = stage.GetPrimAtPath("/World/allegro_hand_right/joints/r_00thumb1")
    drive = UsdPhysics.DriveAPI(joint, "angular")
    assert drive.GetStiffnessAttr().Get() == pytest.approx(5.0 * RAD)
