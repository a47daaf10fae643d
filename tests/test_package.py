"""Packaging: the kernels ship inside the package, in editable and in normal installs; the CLI runs."""

import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

import pchands_warp
import pchands_warp.kernels.fk

ROOT = Path(__file__).resolve().parents[1]


def test_kernels_import_as_part_of_the_package():
    assert Path(pchands_warp.kernels.fk.__file__).parent.name == "kernels"
    assert hasattr(pchands_warp.kernels.fk, "forward_kinematics")


def test_wheel_ships_kernels_and_stages(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(tmp_path), str(ROOT)],
                   check=True, capture_output=True)
    wheel = next(tmp_path.glob("pchands_warp-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    assert "pchands_warp/kernels/fk.py" in names
    assert "pchands_warp/stages_usd/manipulators/shadow_hand_right.usda" in names
    assert "pchands_warp/stages_usd/manipulators/LICENSE" in names
    for data in ("synergy/pchands17.pt", "templates/human_hand_right.usda", "primitives/cleaning_synthetic.npz",
                 "demonstrations/human_grasp_lift_tomato_soup_can.npz", "captures/human_hand_right/cameras.json",
                 "scenes/lift_robotiq_2f85_tomato_soup_can.usda"):
        assert f"pchands_warp/stages_usd/{data}" in names, data


def test_bundled_data_holds_no_path_of_this_checkout():
    here = str(ROOT).encode()
    for path in [*(ROOT / "stages_usd").rglob("*"), *(ROOT / "examples").rglob("*")]:
        if path.is_file() and "__pycache__" not in path.parts:
            assert here not in path.read_bytes(), path


def test_subpackages_export_their_systems_and_load_heavy_modules_on_use():
    import importlib

    for name in ("sim", "grasp", "registration", "retarget", "synergy", "capture"):
        package = importlib.import_module(f"pchands_warp.{name}")
        assert package.__all__ and all(callable(getattr(package, n)) for n in package.__all__), name
    probe = "import sys, pchands_warp.sim.scene; print('newton' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.split()[-1] == "False"  # scenes are composed without importing Newton


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "pchands_warp.cli.main", *args], capture_output=True, text=True,
                          cwd=cwd,
                          env={"PCHANDS_DEVICE": "cpu", "PATH": "/usr/bin:/bin", "HOME": str(Path.home())})


def test_cli_help_lists_subcommands():
    out = run_cli("--help")
    assert out.returncode == 0
    for sub in ("manipulators", "fk", "profile", "import", "demo", "scene", "sim", "task", "synergy"):
        assert sub in out.stdout


def test_cli_manipulators_table():
    out = run_cli("manipulators")
    assert out.returncode == 0
    line = next(l for l in out.stdout.splitlines() if l.startswith("shadow_hand_right"))
    assert line.split()[1:] == ["5", "18", "48", "yes"]


def test_cli_fk_writes_npz_and_refuses_to_overwrite_input(tmp_path):
    out = run_cli("fk", "robotiq_2f85", "--samples", "7", "--out", str(tmp_path / "fk.npz"))
    assert out.returncode == 0, out.stderr
    data = np.load(tmp_path / "fk.npz")
    assert data["anchors"].shape == (7, 22, 3) and data["keypoints"].shape == (7, 9, 3)
    np.save(tmp_path / "q.npy", data["q"])
    before = (tmp_path / "q.npy").read_bytes()
    again = run_cli("fk", "robotiq_2f85", "--q", str(tmp_path / "q.npy"), "--out", str(tmp_path / "q.npy"))
    assert again.returncode == 2 and "expected a .npz file name" in again.stderr
    assert (tmp_path / "q.npy").read_bytes() == before
    exists = run_cli("fk", "robotiq_2f85", "--q", str(tmp_path / "q.npy"), "--out", str(tmp_path / "fk.npz"))
    assert exists.returncode == 2 and "pass --overwrite" in exists.stderr


def test_cli_bad_device_is_a_clear_error(tmp_path):
    out = run_cli("fk", "robotiq_2f85", "--device", "cuda:7", "--out", str(tmp_path / "x.npz"))
    assert out.returncode == 2 and "device 'cuda:7' does not exist" in out.stderr
    assert not (tmp_path / "x.npz").exists()


def test_cli_import_converts_a_urdf_with_hulls(tmp_path):
    import trimesh

    trimesh.creation.annulus(0.02, 0.03, 0.01).export(tmp_path / "ring.stl")
    (tmp_path / "arm.urdf").write_text(
        '<robot name="arm"><link name="base"><collision><geometry><box size="0.1 0.2 0.3"/></geometry></collision>'
        '</link><link name="tip"><collision><origin xyz="0 0 0.1"/><geometry>'
        '<mesh filename="ring.stl" scale="2 2 2"/></geometry>'
        '</collision></link><joint name="hinge" type="revolute"><parent link="base"/><child link="tip"/>'
        '<axis xyz="0 1 1"/><limit lower="-1" upper="1"/></joint></robot>')
    out = run_cli("import", str(tmp_path / "arm.urdf"), "--out", str(tmp_path / "arm.usda"))
    assert out.returncode == 0, out.stderr
    m = pchands_warp.load_manipulator(tmp_path / "arm.usda")
    assert m.joint_names == ("hinge",) and m.body_names == ("base", "tip")
    box = next(s for s in m.collision_shapes if s.kind == "box")
    np.testing.assert_allclose(box.size, [0.1, 0.2, 0.3], rtol=1e-6)
    parts = [s for s in m.collision_shapes if s.kind == "mesh"]
    assert len(parts) > 1  # a ring's hull overfills it: coacd splits it into convex parts
    assert all(np.abs(p.vertices).max() <= 0.0601 for p in parts)
    again = run_cli("import", str(tmp_path / "arm.urdf"), "--out", str(tmp_path / "arm.usda"))
    assert again.returncode == 2 and "exists" in again.stderr


DEMO_GRASP = {"candidates": 16, "screen": 0}  # the demo's lift: the best ranked of 16 synthesised grasps


def test_cli_demo_writes_report(tmp_path, monkeypatch, capsys):
    """`pchands demo` in this process (the CLI's own process is run by the tests above); its lift task takes the
    best ranked of a smaller batch of synthesised grasps (``DEMO_GRASP``) instead of the default 64 screened in
    simulation: screening and confirmation run in simulation in test_grasp_tasks.py, and a screen is most of the
    demo's time on the CPU (several MuJoCo Warp runs)."""
    import functools

    import pchands_warp.tasks as tasks
    from pchands_warp.cli.main import main
    from pchands_warp.grasp.options import GraspChoice

    monkeypatch.setattr(tasks, "lift", functools.partial(tasks.lift, grasp=GraspChoice(**DEMO_GRASP)))
    assert main(["demo", "--out", str(tmp_path / "demo"), "--samples", "20"]) == 0
    assert "success 100%" in capsys.readouterr().out
    table = (tmp_path / "demo" / "fk_table.md").read_text()
    assert table.count("| yes |") == 17
    for picture in ("anchors.png", "pc1_sweep.png"):
        assert (tmp_path / "demo" / picture).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lift = json.loads((tmp_path / "demo" / "lift.json").read_text())  # the lift task: physics sanity end to end
    assert lift["success_rate"] == 1.0 and lift["worlds"] == 1 and lift["min_final_rise_m"] >= 0.08
    assert (tmp_path / "demo" / "lift.usda").exists() and (tmp_path / "demo" / "lift_height.png").exists()
