"""Bad input, data safety and resource limits: nothing lost, nothing read from outside, every error named.

Each case is one row of a table: what a hostile or careless user passes, the error (type and the words that name
the file, field or value) and, for commands, exit code 2 with the files the run must leave untouched.
"""

import errno
import json
import os
import stat
import warnings

import numpy as np
import pytest
import torch
import trimesh
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import pchands_warp as pw
from pchands_warp.cli.main import main
from pchands_warp.physics.collision import CollisionMesh
from pchands_warp.physics.elastic import neo_hookean
from pchands_warp.render.volume import composite, volume_weights


def run(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    return code, err


def snapshot(*paths) -> dict:
    return {p: (p.read_bytes() if p.is_file() else None) for p in paths}


# ---- commands: outputs never destroy inputs, one overwrite rule ---------------------------------------------

def _fk_no_suffix(tmp):
    return ["fk", "robotiq_2f85", "--samples", 3, "--out", tmp / "name"], [tmp / "name"], "expected a .npz file"


def _fk_onto_source(tmp, data_dir):
    src = tmp / "v.urdf"
    src.write_text((data_dir / "urdf" / "human_hand_right.urdf").read_text())
    return ["fk", src, "--samples", 3, "--out", src], [src], "expected a .npz file"


def _fk_onto_q(tmp):
    q = tmp / "q.npy"
    np.save(q, np.zeros((2, 7)))
    return ["fk", "robotiq_2f85", "--q", q, "--out", q], [q], "expected a .npz file"


def _fk_existing(tmp):
    out = tmp / "old.npz"
    np.savez(out, keep=np.ones(3))
    return ["fk", "robotiq_2f85", "--samples", 3, "--out", out], [out], "exists; pass --overwrite"


def _trajectory(tmp, name="t.npz", time=(0.0, 0.2)):
    m = pw.load_manipulator("robotiq_2f85")
    n = len(time)
    path = tmp / name
    np.savez(path, time=np.array(time), joint_targets=np.zeros((n, m.dof)),
             base_poses=np.tile([0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 1.0], (n, 1)))
    return path


def _scene(tmp):
    from pchands_warp.sim.scene import Scene

    return Scene("robotiq_2f85").write(tmp / "scene.usda")


def _sim_onto_trajectory(tmp):
    t = _trajectory(tmp)
    return ["sim", _scene(tmp), "--trajectory", t, "--out", tmp / "t"], [t], "is an input of this run"


def _sim_onto_scene(tmp):
    scene = _scene(tmp)
    return (["sim", scene, "--trajectory", _trajectory(tmp), "--out", tmp / "scene"], [scene],
            "is an input of this run")


def _sim_result_pair_blocked(tmp):
    (tmp / "o.usda").mkdir()
    old = tmp / "o.npz"
    np.savez(old, keep=np.ones(2))
    return (["sim", _scene(tmp), "--trajectory", _trajectory(tmp), "--out", tmp / "o", "--overwrite"], [old],
            "is a folder")


def _sim_long_trajectory(tmp):
    t = _trajectory(tmp, time=(0.0, 1e6))
    return ["sim", _scene(tmp), "--trajectory", t, "--out", tmp / "r"], [t], "PCHANDS_MAX_SIM_SECONDS"


def _sim_truncated_trajectory(tmp):
    t = _trajectory(tmp)
    t.write_bytes(t.read_bytes()[:40])
    return ["sim", _scene(tmp), "--trajectory", t, "--out", tmp / "r"], [t], "not a readable .npz"


def _sim_too_many_worlds(tmp):
    t = _trajectory(tmp)
    return (["sim", _scene(tmp), "--trajectory", t, "--out", tmp / "r", "--worlds", 1_000_000_000], [t],
            "PCHANDS_MEMORY_LIMIT_GB")


def _fk_too_many_samples(tmp):
    return ["fk", "allegro_hand_right", "--samples", 10 ** 11, "--out", tmp / "fk.npz"], [], "PCHANDS_MEMORY_LIMIT_GB"


def _grasp_too_many_candidates(tmp):
    return (["grasp", "robotiq_2f85", "tomato_soup_can", "--candidates", 10 ** 9, "--out", tmp / "g"], [],
            "PCHANDS_MEMORY_LIMIT_GB")


def _capture_too_many_views(tmp):
    return (["capture", "synth", "--manipulator", "robotiq_2f85", "--views", 10 ** 9, "--out", tmp / "rig"], [],
            "PCHANDS_MEMORY_LIMIT_GB")


def _register_huge_steps_scale(tmp):
    scan = tmp / "scan.npy"
    np.save(scan, np.random.default_rng(0).normal(scale=0.02, size=(50, 3)))
    return ["register", scan, "--template", "allegro_hand_right", "--out", tmp / "reg", "--steps-scale", 1e9,
            "--device", "cpu"], [scan], "--steps-scale: expected a number in (0, 100], got 1000000000.0"


def _register_frames_huge_steps_scale(tmp):
    frames = tmp / "frames"
    frames.mkdir()
    np.save(frames / "f0.npy", np.random.default_rng(0).normal(scale=0.02, size=(50, 3)))
    return ["register", frames, "--template", "allegro_hand_right", "--out", tmp / "reg", "--steps-scale", 1e9,
            "--device", "cpu"], [frames / "f0.npy"], "--steps-scale: expected a number in (0, 100]"


def _capture_clean_plate_missing(tmp):
    from pchands_warp.capture.synth import manipulator_source, relaxed_pose, synthesize
    from pchands_warp.io.library import load_manipulator

    m = load_manipulator("robotiq_2f85")
    rig = synthesize(manipulator_source(m), relaxed_pose(m), tmp / "rig", views=3, held_out=1, size=16,
                     supersample=1)
    (rig / "clean_plates" / "cam_01.png").unlink()
    argv = ["capture", "reconstruct", rig, "--out", tmp / "recon", "--voxels", 8, "--iterations", 2]
    return argv, [rig / "cameras.json"], "camera 'cam_01' clean_plate is missing"


def _fk_q_not_npy(tmp):
    q = tmp / "x.npz"
    np.savez(q, q=np.zeros((2, 7)))
    return ["fk", "robotiq_2f85", "--q", q, "--out", tmp / "fk.npz"], [q], "expected a .npy file"


def _scene_new_nan_base(tmp):
    return (["scene", "new", tmp / "s.usda", "--manipulator", "robotiq_2f85", "--base-pos", "nan,0,0"], [],
            "--base-pos: expected 3 comma-separated finite numbers")


def _scene_new_zero_quat(tmp):
    return (["scene", "new", tmp / "s.usda", "--manipulator", "robotiq_2f85", "--base-quat", "0,0,0,0"], [],
            "unit")


def _scene_new_existing(tmp):
    out = _scene(tmp)
    return ["scene", "new", out, "--manipulator", "robotiq_2f85"], [out], "exists; pass --overwrite"


def _import_onto_source(tmp, data_dir):
    src = tmp / "hand.urdf"
    src.write_text((data_dir / "urdf" / "human_hand_right.urdf").read_text())
    return ["import", src, "--out", src], [src], "expected a .usd"


def _import_object_existing(tmp):
    mesh = tmp / "box.stl"
    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(mesh)
    out = tmp / "objects" / "box.usda"
    out.parent.mkdir()
    out.write_text("#usda 1.0\n")
    return (["scene", "import-object", mesh, "--mass", 0.1, "--out", out.parent], [mesh, out],
            "exists; pass --overwrite")


def _import_object_nan_mass(tmp):
    mesh = tmp / "box.stl"
    trimesh.creation.box(extents=(0.05, 0.05, 0.05)).export(mesh)
    return ["scene", "import-object", mesh, "--mass", "nan", "--out", tmp / "o"], [mesh], "mass must be a positive"


def _import_mesh_outside(tmp):
    secret = tmp / "secret"
    secret.mkdir()
    trimesh.creation.box(extents=(0.01, 0.01, 0.01)).export(secret / "part.stl")
    model = tmp / "model"
    model.mkdir()
    src = model / "hand.urdf"
    src.write_text(_urdf(visual='<collision><geometry><mesh filename="../secret/part.stl"/></geometry></collision>'))
    return ["import", src, "--out", tmp / "out.usda"], [src], "--allow-outside"


CLI_CASES = {
    "fk --out without .npz": _fk_no_suffix,
    "fk --out onto the source model": _fk_onto_source,
    "fk --out onto --q": _fk_onto_q,
    "fk --out onto an existing file": _fk_existing,
    "fk --q of another format": _fk_q_not_npy,
    "fk --samples beyond memory": _fk_too_many_samples,
    "sim --out onto the trajectory": _sim_onto_trajectory,
    "sim --out onto the scene": _sim_onto_scene,
    "sim result pair blocked by a folder": _sim_result_pair_blocked,
    "sim trajectory of 1e6 s": _sim_long_trajectory,
    "sim truncated trajectory": _sim_truncated_trajectory,
    "sim --worlds 1e9": _sim_too_many_worlds,
    "grasp --candidates 1e9": _grasp_too_many_candidates,
    "capture synth --views 1e9": _capture_too_many_views,
    "capture reconstruct with a clean plate missing": _capture_clean_plate_missing,
    "register --steps-scale 1e9": _register_huge_steps_scale,
    "register FRAMES --steps-scale 1e9": _register_frames_huge_steps_scale,
    "scene new --base-pos nan": _scene_new_nan_base,
    "scene new --base-quat 0,0,0,0": _scene_new_zero_quat,
    "scene new onto an existing scene": _scene_new_existing,
    "import onto its source": _import_onto_source,
    "import-object onto an existing object": _import_object_existing,
    "import-object with a NaN mass": _import_object_nan_mass,
    "import of a mesh outside the model's folder": _import_mesh_outside,
}


@pytest.mark.parametrize("case", list(CLI_CASES))
def test_command_refuses_with_one_line_and_exit_2(case, tmp_path, capsys, data_dir):
    make = CLI_CASES[case]
    argv, protected, message = make(tmp_path, data_dir) if make.__code__.co_argcount == 2 else make(tmp_path)
    before = snapshot(*protected)
    listing = sorted(p.name for p in tmp_path.rglob("*"))
    code, err = run(capsys, *argv)
    assert code == 2, err
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert snapshot(*protected) == before
    assert sorted(p.name for p in tmp_path.rglob("*")) == listing  # no temporary or partial file left behind


def test_replaced_output_keeps_its_permissions(tmp_path, capsys):
    out = tmp_path / "fk.npz"
    np.savez(out, old=np.ones(1))
    os.chmod(out, 0o640)
    assert run(capsys, "fk", "robotiq_2f85", "--samples", 2, "--out", out, "--overwrite")[0] == 0
    assert stat.S_IMODE(out.stat().st_mode) == 0o640 and "anchors" in np.load(out)


def _disk_full(file, arrays):
    with open(file, "wb") as handle:
        handle.write(b"PK")  # a partial write, then the disk is full
    raise OSError(errno.ENOSPC, "No space left on device", file)


def _read_only(*args, **kwargs):
    raise PermissionError(errno.EACCES, "Permission denied", kwargs.get("dir"))


@pytest.mark.parametrize("where, failure", [("write_npz", _disk_full), ("tempfile.mkstemp", _read_only)],
                         ids=["full disk", "read-only folder"])
def test_failed_writes_are_user_errors_and_keep_the_old_file(where, failure, tmp_path, capsys, monkeypatch):
    out = tmp_path / "fk.npz"
    np.savez(out, old=np.ones(1))
    before = snapshot(out)
    monkeypatch.setattr(f"pchands_warp.io.files.{where}", failure)
    code, err = run(capsys, "fk", "robotiq_2f85", "--samples", 2, "--out", out, "--overwrite")
    assert code == 2 and len(err.splitlines()) == 1 and ("No space" in err or "Permission denied" in err), err
    assert snapshot(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["fk.npz"]


def test_verbose_adds_the_traceback(tmp_path, capsys):
    code, err = run(capsys, "--verbose", "fk", "robotiq_2f85", "--out", tmp_path / "name")
    assert code == 2 and "Traceback" in err and "expected a .npz file" in err


def test_missing_convert_extra_gives_the_install_hint(monkeypatch, tmp_path):
    import builtins

    from pchands_warp.io.convex import convex_parts

    real_import = builtins.__import__

    def no_coacd(name, *args, **kwargs):
        if name == "coacd":
            raise ImportError("No module named 'coacd'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_coacd)
    ring = trimesh.creation.annulus(r_min=0.04, r_max=0.05, height=0.02)  # its hull overfills it: CoACD is needed
    with pytest.raises(ValueError, match=r"CoACD is not installed: pip install .*convert"):
        convex_parts(ring.vertices, ring.faces, tmp_path / ".coacd")


# ---- model files: every number finite and meaningful, every reference inside the model's folder -----------

def _urdf(joint_extra="", origin='xyz="0 0 0.1" rpy="0 0 0"', axis="0 0 1", limit='lower="-1" upper="1"',
          inertial="", visual="", jtype="revolute", extra="") -> str:
    return (f'<robot name="r"><link name="a">{inertial}{visual}</link><link name="b"/>'
            f'<joint name="j" type="{jtype}"><parent link="a"/><child link="b"/><origin {origin}/>'
            f'<axis xyz="{axis}"/><limit {limit}/>{joint_extra}</joint>{extra}</robot>')


INERTIAL = '<inertial><mass value="{m}"/><inertia ixx="{i}" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial>'

URDF_CASES = {
    "NaN origin": (_urdf(origin='xyz="nan 0 0"'), "origin xyz"),
    "inf rotation": (_urdf(origin='rpy="0 inf 0"'), "origin rpy"),
    "overflowing origin": (_urdf(origin='xyz="1e400 0 0"'), "origin xyz"),
    "NaN axis": (_urdf(axis="0 nan 1"), "axis"),
    "zero axis": (_urdf(axis="0 0 0"), "axis"),
    "lower nan": (_urdf(limit='lower="nan" upper="1"'), "lower"),
    "infinite revolute limit": (_urdf(limit='lower="-inf" upper="1"'), "lower"),
    "lower above upper": (_urdf(limit='lower="2" upper="1"'), "lower"),
    "NaN mass": (_urdf(inertial=INERTIAL.format(m="nan", i="1e-4")), "mass"),
    "negative mass": (_urdf(inertial=INERTIAL.format(m="-1", i="1e-4")), "mass"),
    "negative inertia": (_urdf(inertial=INERTIAL.format(m="1", i="-1")), "inertia"),
    "negative box size": (_urdf(visual='<collision><geometry><box size="0.1 -0.1 0.1"/></geometry></collision>'),
                          "size"),
    "NaN sphere radius": (_urdf(visual='<collision><geometry><sphere radius="nan"/></geometry></collision>'),
                          "radius"),
    "NaN mimic factor": (_urdf(extra='<link name="c"/><joint name="k" type="revolute"><parent link="a"/>'
                               '<child link="c"/><limit lower="-1" upper="1"/><mimic joint="j" multiplier="nan"/>'
                               '</joint>'), "multiplier"),
    "duplicate joint names": (_urdf(extra='<link name="c"/><joint name="j" type="fixed"><parent link="a"/>'
                                    '<child link="c"/></joint>'), "joint 'j'"),
    "second root": (_urdf(extra='<link name="x"/><link name="y"/><joint name="xy" type="fixed">'
                          '<parent link="x"/><child link="y"/></joint>'), "exactly one root link"),
    "cycle beside the root": (_urdf(extra='<link name="x"/><link name="y"/><joint name="xy" type="fixed">'
                                    '<parent link="x"/><child link="y"/></joint><joint name="yx" type="fixed">'
                                    '<parent link="y"/><child link="x"/></joint>'), "not connected"),
    "absolute mesh path": (_urdf(visual='<collision><geometry><mesh filename="/etc/part.stl"/></geometry>'
                                 '</collision>'), "allow_outside"),
    "package path leaving the folder": (_urdf(visual='<collision><geometry><mesh filename="package://x/../../../p.stl"'
                                              '/></geometry></collision>'), "allow_outside"),
}


@pytest.mark.parametrize("case", list(URDF_CASES))
def test_urdf_values_are_refused_naming_file_and_element(case, tmp_path):
    text, message = URDF_CASES[case]
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(pw.ManipulatorFileError, match=message) as info:
        pw.load_manipulator(path)
    assert str(path) in str(info.value)


def test_joint_names_that_collide_as_usd_identifiers(tmp_path):
    text = _urdf(extra='<link name="c"/><joint name="j_1" type="revolute"><parent link="a"/><child link="c"/>'
                 '<limit lower="-1" upper="1"/></joint>').replace('name="j"', 'name="j-1"')
    (tmp_path / "r.urdf").write_text(text)
    m = pw.load_manipulator(tmp_path / "r.urdf")
    with pytest.raises(ValueError, match="'j-1' and 'j_1' both become the USD name 'j_1'"):
        pw.write_manipulator(m, tmp_path / "r.usda")
    assert not (tmp_path / "r.usda").exists()


def test_mesh_outside_the_folder_is_read_only_when_allowed(tmp_path):
    trimesh.creation.box(extents=(0.02, 0.02, 0.02)).export(tmp_path / "part.stl")
    (tmp_path / "model").mkdir()
    path = tmp_path / "model" / "r.urdf"
    path.write_text(_urdf(visual='<collision><geometry><mesh filename="../part.stl"/></geometry></collision>'))
    with pytest.raises(pw.ManipulatorFileError, match="outside"):
        pw.load_manipulator(path)
    m = pw.load_manipulator(path, allow_outside=True)
    assert m.collision_shapes[0].mesh_path.endswith("part.stl")


def test_mjcf_include_outside_the_folder(tmp_path):
    (tmp_path / "other.xml").write_text("<mujoco/>")
    (tmp_path / "model").mkdir()
    path = tmp_path / "model" / "m.xml"
    path.write_text('<mujoco><include file="../other.xml"/><worldbody><body name="b"><joint name="h" type="hinge" '
                    'range="-1 1"/><geom size="0.01"/></body></worldbody></mujoco>')
    with pytest.raises(pw.ManipulatorFileError, match="allow_outside"):
        pw.load_manipulator(path)


@pytest.mark.parametrize("attribute, value", [("pos", "nan 0 0"), ("mass", "-1"), ("range", "-inf 1")])
def test_mjcf_values_are_refused(tmp_path, attribute, value):
    body = {"pos": f'<body name="b" pos="{value}">', "mass": '<body name="b">', "range": '<body name="b">'}[attribute]
    joint = f'range="{value}"' if attribute == "range" else 'range="-1 1"'
    geom = f'mass="{value}"' if attribute == "mass" else ""
    path = tmp_path / "m.xml"
    path.write_text(f'<mujoco><compiler angle="radian"/><worldbody>{body}<joint name="h" type="hinge" limited="true" '
                    f'{joint}/><geom size="0.01" {geom}/></body></worldbody></mujoco>')
    with pytest.raises(pw.ManipulatorFileError) as info:
        pw.load_manipulator(path)
    assert str(path) in str(info.value)


# ---- arrays: checked before casting, named, never silently reshaped ------------------------------------------

def _tet():
    rest = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    return rest, np.array([[0, 1, 2, 3]])


ARRAY_CASES = {
    "tet index 2**32 + 3": (lambda: neo_hookean(_tet()[0], np.array([[0, 1, 2, 2 ** 32 + 3]]), _tet()[0], 1.0, 1.0),
                            "tets"),
    "non-integer tet index": (lambda: neo_hookean(_tet()[0], np.array([[0, 1, 2, 2.5]]), _tet()[0], 1.0, 1.0),
                              "tets"),
    "per-tet mu of the wrong length": (lambda: neo_hookean(_tet()[0], _tet()[1], _tet()[0], np.ones(3), 1.0), "mu"),
    "face index 2**32": (lambda: CollisionMesh(_tet()[0], np.array([[0, 1, 2 ** 32]])), "faces"),
    "negative delta": (lambda: volume_weights(np.ones(4), -np.ones(4), np.array([0, 4])), "delta"),
    "float offsets": (lambda: volume_weights(np.ones(4), np.ones(4), np.array([0.0, 4.0])), "offsets"),
    "2-D offsets": (lambda: volume_weights(np.ones(4), np.ones(4), np.array([[0, 4]])), "offsets"),
    "offsets beyond the samples": (lambda: volume_weights(np.ones(4), np.ones(4), np.array([0, 9])), "offsets"),
    "NaN density": (lambda: volume_weights(np.array([1.0, np.nan]), np.ones(2), np.array([0, 2])), "sigma"),
    "composite of mismatched values": (lambda: composite(np.ones(4), np.ones((3, 3)), np.array([0, 4])), "values"),
    "fk of one configuration without a batch": (lambda: pw.fk(pw.load_manipulator("allegro_hand_right"),
                                                          np.zeros(16)), r"q: expected shape \[B, 16\]"),
    "fk of NaN": (lambda: pw.fk(pw.load_manipulator("allegro_hand_right"), np.full((1, 16), np.nan)), "q"),
    "fk of text": (lambda: pw.fk(pw.load_manipulator("allegro_hand_right"), [["a"] * 16]), "q: expected an array"),
    "sample of a negative count": (lambda: pw.load_manipulator("robotiq_2f85").sample(-1), "n"),
}


@pytest.mark.parametrize("case", list(ARRAY_CASES))
def test_array_inputs_are_refused_naming_the_array(case):
    make, name = ARRAY_CASES[case]
    with pytest.raises(ValueError, match=name):
        make()


def test_empty_inputs_give_empty_results():
    m = pw.load_manipulator("allegro_hand_right")
    assert pw.fk(m, [[0.0] * 16]).body_pos.shape == (1, m.n_bodies, 3)  # a Python list is an array
    assert pw.fk(m, np.zeros((0, 16))).body_pos.shape == (0, m.n_bodies, 3)
    assert pw.fk_many([]) == []
    assert m.sample(0, method="fps").shape == (0, 16)
    w, t = volume_weights(np.zeros(0), np.zeros(0), np.array([0, 0]))
    assert w.shape == (0,) and t.shape == (0,)  # one ray without samples: per-sample results are empty


def test_open_and_reversed_meshes_are_detected():
    box = trimesh.creation.box()
    with pytest.warns(UserWarning, match="not closed"):
        CollisionMesh(box.vertices, box.faces[:-2])
    with pytest.raises(ValueError, match="faces point inwards"):
        CollisionMesh(box.vertices, box.faces[:, ::-1])


# ---- scenes and synergy files ----------------------------------------------------------------------------------

def test_scene_show_reports_objects_without_or_with_bad_mass(tmp_path, capsys):
    from pxr import Usd, UsdPhysics

    from pchands_warp.sim.scene import PlacedObject, Scene

    path = Scene("robotiq_2f85", objects=[PlacedObject("mug", (0.0, 0.0, 0.0))]).write(tmp_path / "s.usda")
    stage = Usd.Stage.Open(str(path))
    mug = next(p for p in stage.Traverse() if p.HasAPI(UsdPhysics.MassAPI) and "mug" in str(p.GetPath()))
    UsdPhysics.MassAPI(mug).GetMassAttr().Set(float("nan"))
    stage.GetRootLayer().Save()
    code = main(["scene", "show", str(path)])
    out = capsys.readouterr().out
    assert code == 1 and "mass" in out and "problem" in out
    mug.RemoveAPI(UsdPhysics.MassAPI)
    mug.RemoveProperty("physics:mass")
    stage.GetRootLayer().Save()
    assert main(["scene", "show", str(path)]) in (0, 1)  # no TypeError: an object without a mass is described
    assert "base at" in capsys.readouterr().out


def _synergy_payload(n=2, latent=3):
    from pchands_warp.synergy.model import FORMAT
    from pchands_warp.synergy.net import CVAE

    arrays = {"norm_mean": torch.zeros(3), "norm_std": torch.ones(3), "pca_mean": torch.zeros(n, latent),
              "pca_components": torch.eye(latent), "pca_variance": torch.ones(latent),
              "frame_quat": torch.tensor([[0.0, 0, 0, 1]] * n), "frame_trans": torch.zeros(n, 3)}
    meta = {"format": FORMAT, "names": ["robotiq_2f85", "allegro_hand_right"][:n], "k": 2, "latent": latent,
            "sources": ["/etc/passwd"] * n}
    return {"meta": json.dumps(meta), "arrays": arrays, "state_dict": CVAE(n, latent).state_dict()}


def _mutate(change):
    payload = _synergy_payload()
    change(payload)
    return payload


SYNERGY_CASES = {
    "empty file": (None, "not a synergy model file"),
    "missing arrays": (_mutate(lambda p: p.pop("arrays")), "missing or malformed"),
    "missing field": (_mutate(lambda p: p["arrays"].pop("pca_variance")), "'pca_variance' is missing"),
    "mis-shaped field": (_mutate(lambda p: p["arrays"].update(pca_mean=torch.zeros(5))), "'pca_mean' must have"),
    "NaN field": (_mutate(lambda p: p["arrays"].update(norm_std=torch.full((3,), float("nan")))), "NaN"),
    "weights of another size": (_mutate(lambda p: p.update(state_dict=_synergy_payload(2, 4)["state_dict"])),
                                "network weights do not fit"),
}


@pytest.mark.parametrize("case", list(SYNERGY_CASES))
def test_synergy_files_are_refused_naming_the_field(case, tmp_path):
    from pchands_warp.synergy.model import SynergyModel

    payload, message = SYNERGY_CASES[case]
    path = tmp_path / "m.pt"
    path.write_bytes(b"") if payload is None else torch.save(payload, path)
    with pytest.raises(ValueError, match=message) as info:
        SynergyModel.load(path)
    assert str(path) in str(info.value)


def test_synergy_file_loads_bundled_manipulators_never_its_sources(tmp_path, monkeypatch):
    from pchands_warp.synergy.model import SynergyModel

    torch.save(_synergy_payload(), tmp_path / "m.pt")
    opened = []
    real_open = open
    monkeypatch.setattr("builtins.open", lambda f, *a, **k: opened.append(str(f)) or real_open(f, *a, **k))
    model = SynergyModel.load(tmp_path / "m.pt")
    assert [m.name for m in model.manipulators] == ["robotiq_2f85", "allegro_hand_right"]
    assert "/etc/passwd" not in opened


# ---- fuzz: a clear error or a finite result, never a traceback from inside, never NaN out of finite in -------

NUMBER_TEXT = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                        st.sampled_from(["nan", "inf", "-inf", "1e400", "-1e400", "", "x", "0x10", "1 2"]),
                        st.integers(-10, 10).map(str))
TRIPLE_TEXT = st.lists(NUMBER_TEXT, min_size=0, max_size=4).map(" ".join)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(xyz=TRIPLE_TEXT, rpy=TRIPLE_TEXT, axis=TRIPLE_TEXT, lower=NUMBER_TEXT, upper=NUMBER_TEXT, mass=NUMBER_TEXT,
       radius=NUMBER_TEXT)
def test_fuzzed_urdf_attributes(tmp_path, xyz, rpy, axis, lower, upper, mass, radius):
    text = _urdf(origin=f'xyz="{xyz}" rpy="{rpy}"', axis=axis, limit=f'lower="{lower}" upper="{upper}"',
                 inertial=INERTIAL.format(m=mass, i="1e-4"),
                 visual=f'<collision><geometry><sphere radius="{radius}"/></geometry></collision>')
    path = tmp_path / "fuzz.urdf"
    path.write_text(text)
    try:
        m = pw.load_manipulator(path)
    except pw.ManipulatorFileError as err:
        assert str(path) in str(err)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = pw.fk(m, m.sample(4, seed=0))
    assert np.isfinite(result.body_pos).all() and np.isfinite(result.body_quat).all()


@settings(max_examples=60, deadline=None)
@given(shape=st.lists(st.integers(0, 4), min_size=0, max_size=3),
       fill=st.sampled_from([0.0, 1.0, -1e30, 1e30, np.nan, np.inf]), dtype=st.sampled_from(["float32", "float64",
                                                                                            "int64", "bool"]))
def test_fuzzed_fk_arrays(shape, fill, dtype):
    m = pw.load_manipulator("allegro_hand_right")
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        q = np.full(shape, fill).astype(dtype)
    try:
        result = pw.fk(m, q)
    except ValueError as err:
        assert "q" in str(err)
        return
    assert np.isfinite(result.body_pos).all()


@settings(max_examples=60, deadline=None)
@given(n=st.integers(0, 6), sigma=st.sampled_from([0.0, 1.0, 1e30, -1.0, np.nan, np.inf]),
       delta=st.sampled_from([0.0, 0.01, 1e30, -0.01, np.nan]))
def test_fuzzed_volume_weights(n, sigma, delta):
    try:
        w, t = volume_weights(np.full(n, sigma), np.full(n, delta), np.array([0, n]))
    except ValueError as err:
        assert "sigma" in str(err) or "delta" in str(err)
        return
    assert np.isfinite(w).all() and (w >= 0).all() and (t >= 0).all() and (t <= 1).all()
