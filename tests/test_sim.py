"""Newton simulation on the CPU: physics sanity, determinism, divergence handling, result files, tasks."""

import json

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from pchands_warp.cli.main import main
from pchands_warp.grasp.options import GraspChoice
from pchands_warp.sim.runner import Jitter, SimulationDiverged, build_model, simulate
from pchands_warp.sim.scene import PlacedObject, Scene
from pchands_warp.sim.stage import open_scene
from pchands_warp.sim.trajectory import hold, validate
from pchands_warp.tasks import relocate

STILL = Jitter(0.0, 0.0)


@pytest.fixture(scope="module")
def drop_scene():
    """A soup can 3 cm above the table, the gripper parked well away from it."""
    return open_scene(Scene("robotiq_2f85", base_pos=(0.3, 0.3, 0.4), objects=[PlacedObject("tomato_soup_can", (0.0,
                                                                                                                0.0,
                                                                                                                0.03))]))


def _hold(scene, seconds):
    m = scene.manipulator
    return hold(m, scene.base0, np.clip(np.zeros(m.dof), m.lower, m.upper), seconds)


def test_dropped_object_comes_to_rest_on_the_table_without_sinking(drop_scene):
    record = simulate(drop_scene, _hold(drop_scene, 1.5), jitter=STILL)
    a = record.arrays()
    t, pose = a["time"], a["object_pose"][:, 0, 0]
    assert pose[0, 2] == pytest.approx(0.03, abs=1e-6)
    settled = t >= 1.0
    assert np.all(pose[settled, 2] > -0.002), "the can sank more than 2 mm into the table"
    speed = np.linalg.norm(np.diff(pose[settled, :3], axis=0), axis=1) / np.diff(t[settled])
    assert speed.max() < 1e-3
    np.testing.assert_allclose(pose[-1, :2], [0.0, 0.0], atol=2e-3)  # it landed flat, it did not roll away


def test_identical_inputs_give_identical_results(drop_scene):
    first = simulate(drop_scene, _hold(drop_scene, 0.3), seed=3).arrays()
    second = simulate(drop_scene, _hold(drop_scene, 0.3), seed=3).arrays()
    for key in ("body_q", "joint_q", "contact_force", "object_pose"):
        np.testing.assert_array_equal(first[key], second[key])


def test_worlds_get_seeded_object_jitter(drop_scene):
    a = build_model(drop_scene, worlds=3, seed=1, jitter=Jitter(0.01, 0.2))
    b = build_model(drop_scene, worlds=3, seed=1, jitter=Jitter(0.01, 0.2))
    c = build_model(drop_scene, worlds=3, seed=2, jitter=Jitter(0.01, 0.2))
    np.testing.assert_array_equal(a.initial_object_poses, b.initial_object_poses)
    assert not np.allclose(a.initial_object_poses, c.initial_object_poses)
    xy = a.initial_object_poses[:, 0, :2]
    assert np.all(np.abs(xy) <= 0.01) and len(np.unique(xy[:, 0])) == 3
    body_q = a.model.body_q.numpy().reshape(3, a.bodies_per_world, 7)[:, a.object_bodies[0]]
    np.testing.assert_allclose(body_q, a.initial_object_poses[:, 0], atol=1e-6)


def test_fixed_jitter_offsets_repeat_in_each_group_of_worlds(drop_scene):
    """Screening gives every grasp the same worlds: ``repeating(n, seed)`` is the first n worlds' draws, repeated;
    ``corners`` the 8 extremes of the box."""
    jitter = Jitter(0.01, 0.2)
    free = build_model(drop_scene, worlds=2, seed=1, jitter=jitter).initial_object_poses
    grouped = build_model(drop_scene, worlds=5, jitter=jitter.repeating(2, seed=1)).initial_object_poses
    np.testing.assert_array_equal(grouped[[0, 2, 4]], np.repeat(free[:1], 3, axis=0))  # the first draws, repeated
    np.testing.assert_array_equal(grouped[[1, 3]], np.repeat(free[1:2], 2, axis=0))
    corners = jitter.corners().offsets
    assert corners.shape == (8, 3) and len({tuple(c) for c in corners}) == 8
    np.testing.assert_array_equal(np.abs(corners), np.tile([0.01, 0.01, 0.2], (8, 1)))
    start = build_model(drop_scene, worlds=1, jitter=Jitter(0.0, 0.0)).initial_object_poses[0, 0]
    moved = build_model(drop_scene, worlds=8, jitter=jitter.corners()).initial_object_poses[:, 0]
    np.testing.assert_allclose(moved[:, :2] - start[:2], corners[:, :2], atol=1e-9)
    with pytest.raises(ValueError, match=r"jitter.offsets: expected finite \[n >= 1, 3\]"):
        Jitter(offsets=np.zeros((2, 2)))



def test_fingers_start_at_the_scenes_initial_configuration():
    """Scene.q0 is where the fingers are at t = 0 (not only where their drives pull them): a gripper that starts
    closed and opens near an object sweeps it."""
    gripper = Scene("google_gripper").manipulator
    q0 = np.clip(0.7 * gripper.upper + 0.3 * gripper.lower, gripper.lower, gripper.upper)
    scene = open_scene(Scene(gripper, base_pos=(0.3, 0.3, 0.4), q0=q0))
    sim = build_model(scene, worlds=2)
    q = sim.model.joint_q.numpy().reshape(2, sim.coords_per_world)[:, sim.finger_coords]
    np.testing.assert_allclose(q, np.stack([q0, q0]), atol=1e-6)
    record = simulate(scene, hold(gripper, scene.base0, q0, 0.1), worlds=2, sim=sim).arrays()
    np.testing.assert_allclose(record["joint_q"][0], np.stack([q0, q0]), atol=1e-3)


def test_divergence_stops_with_the_step_and_body_and_keeps_the_record(drop_scene, tmp_path):
    m = drop_scene.manipulator
    q = np.clip(np.zeros(m.dof), m.lower, m.upper)
    far = drop_scene.base0.copy()
    far[2] += 9.0  # a base target 9 m away: the PD drive flings the gripper
    traj = validate(m, [0.0, 0.004, 0.5], np.stack([q, q, q]), np.stack([drop_scene.base0, far, far]))
    with pytest.raises(SimulationDiverged,
                       match=r"diverged at step \d+: body /World/robotiq_2f85/\w+ in world 0") as err:
        simulate(drop_scene, traj, jitter=STILL, control_every=1)
    record = err.value.record
    assert 1 <= len(record) <= err.value.step + 1
    written = record.write(tmp_path / "partial")
    assert [p.name for p in written] == ["partial.npz", "partial.usda"]
    assert len(np.load(written[0])["time"]) == len(record)


def test_result_files_hold_traces_and_a_playback_stage(drop_scene, tmp_path):
    record = simulate(drop_scene, _hold(drop_scene, 0.2), jitter=STILL)
    npz, usda = record.write(tmp_path / "result")
    a = np.load(npz)
    frames = len(a["time"])
    assert a["body_q"].shape == (frames, 1, len(a["body_labels"]), 7)
    assert a["contact_force"].shape == (frames, 1, len(a["link_labels"]), 3)
    assert a["joint_q"].shape == (frames, 1, drop_scene.manipulator.dof) and str(a["solver"]) == "mujoco-c"
    stage = Usd.Stage.Open(str(usda))
    assert stage.GetEndTimeCode() == frames - 1
    can = UsdGeom.Xformable(stage.GetPrimAtPath("/World/Objects/tomato_soup_can"))
    for frame in (0, frames - 1):
        world = can.ComputeLocalToWorldTransform(Usd.TimeCode(frame)).ExtractTranslation()
        np.testing.assert_allclose(world, a["object_pose"][frame, 0, 0, :3], atol=1e-5)
    anchor = UsdGeom.Xformable(stage.GetPrimAtPath("/World/robotiq_2f85/A_20"))  # welded into its parent in Newton
    assert anchor.GetOrderedXformOps()[0].GetAttr().GetNumTimeSamples() == frames


def test_many_worlds_run_on_mujoco_warp_and_agree_with_mujoco_c(drop_scene):
    single = simulate(drop_scene, _hold(drop_scene, 0.4), jitter=STILL).arrays()
    many = simulate(drop_scene, _hold(drop_scene, 0.4), worlds=2, jitter=STILL).arrays()
    assert str(many["solver"]) == "mujoco-warp" and many["object_pose"].shape[1] == 2
    np.testing.assert_allclose(many["object_pose"][:, 0], many["object_pose"][:, 1], atol=1e-6)
    np.testing.assert_allclose(many["object_pose"][-1, 0, 0, :3], single["object_pose"][-1, 0, 0, :3], atol=2e-3)


def test_sim_command_writes_the_result(drop_scene, tmp_path, capsys):
    scene = Scene("robotiq_2f85", base_pos=(0.3, 0.3, 0.4), objects=[PlacedObject("mug", (0.0, 0.0, 0.0))])
    path = scene.write(tmp_path / "scene.usda")
    _hold(open_scene(path), 0.1).save(tmp_path / "traj.npz")
    assert main(["sim", str(path), "--trajectory", str(tmp_path / "traj.npz"), "--out", str(tmp_path / "res")]) == 0
    assert (tmp_path / "res.npz").exists() and (tmp_path / "res.usda").exists()
    np.savez(tmp_path / "bad.npz", time=[0.0, 1.0], joint_targets=np.zeros((2, 3)), base_poses=np.zeros((2, 7)))
    assert main(["sim", str(path), "--trajectory", str(tmp_path / "bad.npz"), "--out", str(tmp_path / "x")]) == 2
    assert "bad.npz: 'joint_targets' must have shape" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()


def test_task_command_runs_wipe_and_prints_one_json_object(capsys):
    assert main(["task", "wipe", "--worlds", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result) == ["task", "worlds", "success_rate", "successes", "manipulator", "fingertips",
                            "contact_fraction", "mean_normal_force_n", "contact_fraction_per_world",
                            "mean_normal_force_per_world_n", "tracking_rms_rad_per_world"]  # TaskResult.to_json()
    assert result["task"] == "wipe" and result["worlds"] == 1 and result["success_rate"] == 1.0
    assert result["contact_fraction"] >= 0.9 and len(result["mean_normal_force_n"]) == 4
    assert all(f > 0.5 for f in result["mean_normal_force_n"].values())


def test_relocate_carries_the_bottle_to_its_target():
    """The scripted side grasp (relocate's synthesised default is tried in test_grasp_tasks.py)."""
    result = relocate(worlds=1, grasp=GraspChoice("scripted"))
    assert result.grasp == "scripted" and result.selection is None
    assert result.success_rate == 1.0 and result.metrics.max_distance_m <= 0.08
    assert list(result.to_json()) == ["task", "worlds", "success_rate", "successes", "manipulator", "object",
                                      "target_offset_m", "success_radius_m", "mean_distance_m", "max_distance_m",
                                      "grasp"]  # scripted: no selection keys


def test_a_non_mujoco_solver_records_poses_and_nan_forces():
    scene = open_scene(Scene("allegro_hand_right", base_pos=(0.3, 0.3, 0.4),
                             objects=[PlacedObject("tomato_soup_can", (0.0, 0.0, 0.03))]))
    with pytest.warns(UserWarning, match="contact forces are not exported"):
        record = simulate(scene, _hold(scene, 0.2), solver="xpbd", jitter=STILL)
    a = record.arrays()
    assert str(a["solver"]) == "xpbd" and np.isnan(a["contact_force"]).all()
    assert np.isfinite(a["body_q"]).all()
    assert a["object_pose"][-1, 0, 0, 2] < a["object_pose"][0, 0, 0, 2]  # the can falls towards the table


def test_scene_commands(tmp_path, capsys):
    out = tmp_path / "s.usda"
    assert main(["scene", "new", str(out), "--manipulator", "allegro_hand_right", "--object", "mug@0.1,0,0"]) == 0
    assert main(["scene", "new", str(out), "--manipulator", "allegro_hand_right"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["scene", "show", str(out)]) == 0
    text = capsys.readouterr().out
    assert "object /World/Objects/mug: 0.118 kg at (0.100, 0.000, 0.000) m" in text and text.strip().endswith("valid")


def test_limits_are_set_once_per_process_and_refusals_say_how_to_raise_them(monkeypatch):
    from pchands_warp.core import limits

    monkeypatch.setattr(limits, "_limits", limits.Limits())  # restored after the test
    monkeypatch.setenv(limits.ENV_SIM_SECONDS, "1")  # the library does not read the environment by itself
    limits.check_sim_time(500.0, "trajectory")
    with pytest.raises(ValueError, match=r"exceeds the 600 s limit; .*set_limits\(Limits\(max_sim_seconds"):
        limits.check_sim_time(1e6, "trajectory")
    previous = limits.set_limits(limits.Limits(memory_bytes=2 ** 30, max_sim_seconds=2e6))
    assert previous == limits.Limits() and limits.current_limits().max_sim_seconds == 2e6
    limits.check_sim_time(1e6, "trajectory")
    with pytest.raises(ValueError, match=r"has 1.0 GiB free; .*set_limits\(Limits\(memory_bytes"):
        limits.check_worlds(10 ** 6, 10, "cpu", "worlds")
    env = limits.Limits.from_environment({limits.ENV_MEMORY: "2", limits.ENV_SIM_SECONDS: "5"})
    assert (env.memory_bytes, env.max_sim_seconds) == (2 * 2 ** 30, 5.0)
    assert limits.Limits.from_environment({}) == limits.Limits(from_environment_variables=True)
    limits.set_limits(env)
    with pytest.raises(ValueError, match=f"set {limits.ENV_SIM_SECONDS}$"):
        limits.check_sim_time(6.0, "trajectory")
    with pytest.raises(ValueError, match=f"set {limits.ENV_MEMORY} to the GiB"):
        limits.check_worlds(10 ** 6, 10, "cpu", "worlds")
    for bad in ("soon", "-1", "inf"):
        with pytest.raises(ValueError, match=f"{limits.ENV_SIM_SECONDS}: expected a positive number"):
            limits.Limits.from_environment({limits.ENV_SIM_SECONDS: bad})
