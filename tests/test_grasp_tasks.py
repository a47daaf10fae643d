"""Synthesised grasps executed in simulation (MuJoCo C, one world): a gripper lifts a box, and an object the
bundled set does not hold (a capsule made here and imported through the CLI) is lifted by a gripper and a hand;
the grasp command writes its three files; the fit check refuses objects wider than the stroke; the grasp selection
(``grasp.selection``) with faked simulations; every task result's JSON key is in the README's table."""

import json
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

import pchands_warp as pw
from pchands_warp.cli.main import main
from pchands_warp.grasp import selection
from pchands_warp.grasp.options import GraspChoice
from pchands_warp.grasp.reach import fit
from pchands_warp.grasp.selection import BatchSummary, GraspSelection, confirmed_best, screen_in_rounds, screened_best
from pchands_warp.grasp.target import GraspObject
from pchands_warp.io.objects import write_object_stage
from pchands_warp.sim.options import TaskOptions
from pchands_warp.sim.runner import Jitter
from pchands_warp.tasks import carry
from pchands_warp.tasks import matrix as matrix_module
from pchands_warp.tasks.carry import _with_moves, lift, lift_outcome, relocate, relocate_outcome
from pchands_warp.tasks.keyframes import Keyframes
from pchands_warp.tasks.result import LiftMetrics, RelocateMetrics, TaskResult, WipeMetrics


@pytest.fixture(scope="module")
def capsule_stage(tmp_path_factory):
    """A capsule (r 2.5 cm, 11 cm long) lying on the table (standing on a round end it would topple), written as
    an STL and imported with `pchands scene import-object`."""
    folder = tmp_path_factory.mktemp("capsule")
    mesh = trimesh.creation.capsule(height=0.06, radius=0.025, count=[24, 24])
    mesh.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1.0, 0.0, 0.0]))
    mesh.export(folder / "capsule.stl")
    assert main(["scene", "import-object", str(folder / "capsule.stl"), "--mass", "0.15", "--out",
                 str(folder)]) == 0
    return folder / "capsule.usda"


def test_a_gripper_lifts_a_box(tmp_path):
    box = trimesh.creation.box(extents=[0.05, 0.06, 0.09])
    stage = write_object_stage(tmp_path / "box.usda", "box", box, [box], mass=0.25)
    result = lift("franka_gripper", str(stage), worlds=1, grasp=GraspChoice(candidates=16, screen=3, screen_worlds=2,
                                                                            screen_rounds=1, confirm=2, batches=1))
    assert result.grasp == "synthesised (joint space)" and result.selection.space == "joint"
    assert np.shape(result.selection.screen_score_m) == (3, 2)  # 3 grasps screened in 2 jittered worlds each
    assert np.shape(result.selection.confirm_score_m) == (2, 8)  # the 2 best of them in the 8 corner worlds
    assert result.selection.rank in result.selection.confirm_ranks and len(set(result.selection.confirm_ranks)) == 2
    assert result.success_rate == 1.0, result
    data = result.to_json()  # flat, as `pchands task --json` prints it; one batch: no verification worlds
    assert list(data) == ["task", "worlds", "success_rate", "successes", "manipulator", "object", "lift_height_m",
                          "mean_final_rise_m", "min_final_rise_m", "grasp", "grasp_rank", "grasp_energy",
                          "grasp_seconds", "screen_score_m", "confirm_ranks", "confirm_score_m", "verify_score_m",
                          "kept_worlds_passed", "kept_worlds", "kept_mean_score_m", "grasp_batch", "batches"]
    assert data["verify_score_m"] == [] and data["kept_worlds"] == 2 + 8 and data["grasp_batch"] == 0  # screen, corners
    assert list(data["batches"][0]) == ["seed", "grasp_rank", "worlds_passed", "worlds", "grasp_seconds"]
    assert json.loads(json.dumps(data)) == data


def test_relocate_carries_with_a_synthesised_grasp_by_default():
    result = relocate("robotiq_2f85", "tomato_soup_can", worlds=1, grasp=GraspChoice(candidates=16, screen=3,
                                                                                     screen_worlds=2, screen_rounds=1,
                                                                                     confirm=0, batches=1))
    assert result.grasp == "synthesised (joint space)"
    assert result.success_rate == 1.0 and result.metrics.max_distance_m <= 0.08, result
    assert result.to_json()["target_offset_m"] == [0.15, 0.0, 0.1]


@pytest.mark.parametrize("manipulator", ["robotiq_2f85", "allegro_hand_right"])
def test_an_unseen_object_is_lifted_by_a_gripper_and_a_hand(manipulator, capsule_stage, capsys):
    capsys.readouterr()
    assert main(["task", "lift", "--manipulator", manipulator, "--object", str(capsule_stage), "--worlds", "1",
                 "--candidates", "24", "--screen", "3", "--screen-worlds", "2", "--screen-rounds", "1",
                 "--confirm", "0", "--batches", "1", "--json"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["success_rate"] == 1.0, result


def test_grasp_command_writes_grasps_stage_and_picture(capsule_stage, tmp_path, capsys):
    out = tmp_path / "grasps"
    assert main(["grasp", "robotiq_2f85", str(capsule_stage), "--out", str(out), "--candidates", "8",
                 "--steps", "30"]) == 0
    assert "rank" in capsys.readouterr().out
    with np.load(out / "grasps.npz") as data:
        assert data["poses"].shape == (8, 7) and data["q"].shape == (8, 1)
        assert list(data["rank"]) == list(range(8)) and np.all(np.diff(data["total"][data["approach_clear"]]) >= 0)
        assert {f"energy_{t}" for t in data["terms"]} <= set(data.files)
        np.testing.assert_allclose(data["q_squeeze"], pw.load_manipulator("robotiq_2f85").upper[None].repeat(8, 0),
                                   atol=1e-6)  # a gripper's jaws are driven fully closed (the 2F-85 closes upwards)
    assert (out / "grasps.usda").stat().st_size > 0 and (out / "grasps.png").stat().st_size > 0
    assert main(["grasp", "robotiq_2f85", str(capsule_stage), "--out", str(out), "--steps", "1"]) == 2  # exists


def test_the_fit_check_refuses_objects_wider_than_the_stroke(tmp_path):
    wide = trimesh.creation.box(extents=[0.09, 0.09, 0.07])
    stage = write_object_stage(tmp_path / "wide.usda", "wide", wide, [wide], mass=0.2)
    rethink = fit(pw.load_manipulator("rethink_egripper"), GraspObject(stage))
    assert not rethink.fits and "stroke" in rethink.reason and rethink.width == pytest.approx(0.07)
    assert fit(pw.load_manipulator("allegro_hand_right"), GraspObject(stage)).fits


def test_success_matrix_marks_pairs_that_do_not_fit_and_runs_that_fail(tmp_path, capsys, monkeypatch):
    """`pchands task lift --matrix`: a pair wider than the stroke is marked with both widths and not run; a
    pair whose run raises is recorded with the error and the batch goes on (no simulation here)."""
    def failing_lift(*args, **kwargs):
        raise ValueError("no grasp found")

    monkeypatch.setattr(matrix_module, "lift", failing_lift)
    out = tmp_path / "matrix"
    assert main(["task", "lift", "--matrix", "--manipulators", "rethink_egripper", "robotiq_2f85", "--objects", "mug",
                 "--worlds", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "narrowest width 79 mm > stroke 54 mm" in printed and "ValueError: no grasp found" in printed
    data = json.loads((out / "matrix.json").read_text())
    assert data["complete"] and data["manipulators"] == ["rethink_egripper", "robotiq_2f85"]
    # the defaults: the parts must agree
    assert data["screen"] == {"grasps": 6, "worlds": 3, "rounds": 3, "confirm": 3, "batches": 5,
                              "verify": 8}
    no_fit, failed = data["cells"]
    assert not no_fit["fits"] and "success_rate" not in no_fit
    assert no_fit["narrowest_width_m"] > no_fit["opening_m"] - 0.004
    assert failed["fits"] and failed["error"] == "ValueError: no grasp found"
    assert (out / "matrix.png").stat().st_size > 0


def test_carry_moves_extend_a_copy_of_the_grasp_keyframes():
    grasp = Keyframes([], [], [])
    grasp.add(0.0, [0.0], [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 1.0])
    grasp.add(1.0, [0.5], [0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0])
    moved = _with_moves(grasp, [(1.0, [0.0, 0.0, 0.1]), (2.0, [0.0, 0.0, 0.1])])
    assert len(grasp.times) == 2  # the caller's keyframes are unchanged (screening reuses them per grasp)
    np.testing.assert_allclose(moved.times, [0.0, 1.0, 2.0, 4.0])
    np.testing.assert_allclose(np.stack(moved.poses)[2:, 2], [0.15, 0.15])
    np.testing.assert_allclose(np.stack(moved.q)[:, 0], [0.0, 0.5, 0.5, 0.5])


def test_screening_keeps_the_grasp_that_succeeds_in_the_most_worlds():
    """Lift rises [grasps, worlds] in metres (8 cm or more succeeds); relocate's scores are minus the distance."""
    rise = np.array([[0.125, 0.0, 0.124],   # the highest single world, succeeds in 2
                     [0.081, 0.082, 0.080],  # succeeds in all 3, the lowest mean of those
                     [0.099, 0.098, 0.097],  # succeeds in all 3, the highest mean: kept
                     [0.0, 0.0, 0.0]])
    assert screened_best(rise >= 0.08, rise) == 2
    assert screened_best(rise[[0, 3]] >= 0.08, rise[[0, 3]]) == 0
    close = np.array([[0.0901, 0.1], [0.0904, 0.1]])
    assert screened_best(close >= 0.08, close) == 0  # equal to the mm: the better ranked
    assert screened_best(np.zeros((3, 2), bool), np.zeros((3, 2))) == 0  # none succeeds: the best ranked

    com = np.zeros((2, 3, 3))  # [frames, worlds, xyz]: world 0 is carried to the target, 1 lifted 7 cm, 2 left
    com[1, 0] = [0.15, 0.0, 0.10]
    com[1, 1] = [0.0, 0.0, 0.07]
    success, rise = lift_outcome(com)
    assert success.tolist() == [True, False, False] and rise == pytest.approx([0.10, 0.07, 0.0])
    success, minus_distance = relocate_outcome(com)
    assert success.tolist() == [True, False, False]
    assert minus_distance == pytest.approx([0.0, -np.hypot(0.15, 0.03), -np.hypot(0.15, 0.10)])


def test_confirmation_keeps_the_best_of_the_finalists_over_all_their_worlds():
    """The 3 best screened grasps are simulated again in more worlds; the pick is the best over all of them."""
    screen = np.array([[0.09, 0.0], [0.1, 0.1], [0.09, 0.09], [0.085, 0.085], [0.0, 0.0]])  # [grasps, worlds]
    more = {1: [0.0, 0.0, 0.1], 2: [0.1, 0.1, 0.1], 3: [0.1, 0.1, 0.1]}  # grasp 1 fails twice in the new worlds
    asked = []

    def run_confirm(indices):
        asked.append(indices.tolist())
        rise = np.array([more[int(i)] for i in indices])
        return rise >= 0.08, rise

    confirmed = confirmed_best(screen >= 0.08, screen, run_confirm, confirm=3)
    assert asked == [[1, 2, 3]] and confirmed.ranks == (1, 2, 3)  # screened_order's first three
    assert confirmed.index == 2  # 5 of 5 worlds, a higher mean than grasp 3's
    np.testing.assert_array_equal(confirmed.score, [more[1], more[2], more[3]])
    np.testing.assert_array_equal(confirmed.kept_score, [0.09, 0.09, 0.1, 0.1, 0.1])  # its 2 + 3 worlds
    asked.clear()
    confirmed = confirmed_best(screen >= 0.08, screen, run_confirm, confirm=1)
    assert (confirmed.index, confirmed.ranks, asked) == (1, (), []) and confirmed.kept_score.tolist() == [0.1, 0.1]
    assert confirmed.score.shape == (0, 0)  # no confirmation: no scores
    confirmed = confirmed_best(screen[:1] >= 0.08, screen[:1], run_confirm, confirm=3)
    assert (confirmed.index, confirmed.ranks, asked) == (0, (), []) and confirmed.kept_success.tolist() == [True, False]


def test_another_batch_is_optimised_while_the_kept_grasp_fails_a_world(monkeypatch):
    """Batches (seeds 0, 1, ...) go on while the kept grasp fails any of its worlds; the best kept grasp is run."""
    kept = {0: (10, 19, 0.09), 1: (18, 19, 0.1), 2: (19, 19, 0.1), 3: (19, 19, 0.1),  # seed: passed, worlds, score
            4: (15, 19, 0.1001), 5: (15, 19, 0.1004)}
    seeds = []

    def synthesised(m, obj, choice, device, batch=0):
        seeds.append(choice.seed + batch)
        return SimpleNamespace(poses=np.zeros((2, 7)), total=np.arange(6.0), space="joint", seed=choice.seed + batch,
                               seconds=1.5)  # arrays, as a GraspSet

    def screen(grasps, trial, choice, seed):
        passed, worlds, score = kept[grasps.seed]
        success = np.arange(worlds) < passed
        return selection.BatchScreen(5, np.zeros((0, 3)), selection.Confirmation(5, success, success),
                                     np.zeros(0), success, np.where(success, score, 0.0))

    monkeypatch.setattr(selection, "synthesise_batch", synthesised)
    monkeypatch.setattr(selection, "screen", screen)

    def run(choice):
        return selection.select_grasp(None, "box", lambda grasps: None, choice, 0, "cpu")

    grasps, chosen = run(GraspChoice(batches=4))
    assert seeds == [0, 1, 2] and grasps.seed == 2 and chosen.rank == 5  # seed 2 passed all its worlds: no seed 3
    assert chosen.batch == 2 and [b.worlds_passed for b in chosen.batches] == [10, 18, 19]
    assert (chosen.kept_worlds_passed, chosen.kept_worlds, chosen.kept_mean_score_m) == (19, 19, 0.1)
    assert chosen.energy == 5.0 and chosen.to_json()["batches"][1] == {"seed": 1, "grasp_rank": 5, "worlds_passed": 18,
                                                                      "worlds": 19, "grasp_seconds": 1.5}
    seeds.clear()
    grasps, chosen = run(GraspChoice(batches=2))
    assert seeds == [0, 1] and grasps.seed == 1 and chosen.batch == 1  # the better of the two
    seeds.clear()
    grasps, _ = run(GraspChoice(batches=3, seed=2))
    assert seeds == [2] and grasps.seed == 2  # the first batch passed all its worlds
    grasps, chosen = run(GraspChoice(batches=2, seed=4))
    assert grasps.seed == 4 and chosen.batch == 0  # as many worlds, the same mean to the mm: the earlier
    seeds.clear()
    grasps, chosen = run(GraspChoice(screen=1))  # unscreened: the best ranked of one batch, fewer keys
    assert seeds == [0] and (chosen.rank, chosen.energy, chosen.screened) == (0, 0.0, False)
    assert chosen.to_json() == {"grasp_rank": 0, "grasp_energy": 0.0, "grasp_seconds": 1.5, "screen_score_m": [],
                                "confirm_ranks": [], "confirm_score_m": [], "batches": []}


def test_the_kept_grasp_is_verified_in_more_worlds_while_another_batch_may_follow(monkeypatch):
    """With more than one batch, ``screen`` simulates the kept grasp again in ``verify`` worlds of their own seed and
    judges it over all its worlds; with one batch (the task tests above) it does not. The simulations (run by the
    lift's trials, ``carry._trials``) are faked: grasp 0 lifts the object 10 cm in both screening worlds, grasp 1 9
    and 5 cm; verification: 10, 5, 10 cm."""
    m = pw.load_manipulator("robotiq_2f85")
    q = np.repeat(np.clip(np.zeros(m.dof), m.lower, m.upper)[None], 2, axis=0)

    class Grasps(SimpleNamespace):  # what the screen and the trials read of a GraspSet
        def __len__(self):
            return len(self.poses)

    grasps = Grasps(poses=np.tile([0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0], (2, 1)),
                    approach=np.tile([0.0, 0.0, -1.0], (2, 1)), q_pregrasp=q, q_squeeze=q)
    rises = {4: [0.1, 0.1, 0.09, 0.05], 3: [0.1, 0.05, 0.1]}  # per world count: screening, verification
    asked = []

    def simulate(stage, trajectories, solver, worlds, jitter, device, start_at_trajectory):
        assert len(trajectories) == worlds and start_at_trajectory
        asked.append((worlds, jitter.offsets))
        com = np.zeros((2, worlds, 1, 3))  # [frames, worlds, objects, xyz]
        com[1, :, 0, 2] = rises[worlds]
        return SimpleNamespace(arrays=lambda: {"object_com": com})

    monkeypatch.setattr(carry, "simulate", simulate)
    up = [(1.0, [0.0, 0.0, 0.1]), (2.0, [0.0, 0.0, 0.1])]
    trial = carry._trials(m, "tomato_soup_can", up, lift_outcome,
                          carry.CarryRun(TaskOptions(), device="cpu"))(grasps)
    choice = GraspChoice(screen=2, screen_worlds=2, screen_rounds=1, confirm=0, batches=2, verify=3)
    screened = selection.screen(grasps, trial, choice, 0)
    assert [worlds for worlds, _ in asked] == [4, 3] and screened.index == 0
    np.testing.assert_array_equal(asked[0][1], Jitter().repeating(2, selection.SCREEN_SEED_OFFSET).offsets)
    np.testing.assert_array_equal(asked[1][1], Jitter().repeating(3, selection.VERIFY_SEED_OFFSET).offsets)
    np.testing.assert_allclose(screened.screen_score, [[0.1, 0.1], [0.09, 0.05]])
    assert screened.verify_score == pytest.approx([0.1, 0.05, 0.1])
    assert screened.kept_success.tolist() == [True, True, True, False, True]
    assert screened.kept_score == pytest.approx([0.1, 0.1, 0.1, 0.05, 0.1])
    asked.clear()
    screened = selection.screen(grasps, trial, GraspChoice(screen=2, screen_worlds=2, screen_rounds=1, confirm=0,
                                                           batches=1, verify=3), 0)
    assert [worlds for worlds, _ in asked] == [4] and len(screened.verify_score) == 0
    assert len(screened.kept_success) == 2


def test_screening_goes_on_in_rounds_until_a_grasp_passes_in_every_world():
    passes = np.array([[1, 0], [0, 0], [0, 1], [1, 1], [1, 1], [0, 0], [1, 1]], bool)  # [grasps in rank order, worlds]
    rounds = []

    def run_round(indices):
        rounds.append(indices.tolist())
        return passes[indices], passes[indices].astype(float)

    success, score = screen_in_rounds(run_round, len(passes), per_round=2, rounds=3)
    assert rounds == [[0, 1], [2, 3]]  # grasp 3 passes both worlds: no third round
    np.testing.assert_array_equal(success, passes[:4])
    np.testing.assert_array_equal(score, passes[:4].astype(float))
    rounds.clear()
    screen_in_rounds(run_round, len(passes), per_round=2, rounds=1)
    assert rounds == [[0, 1]]  # one round at most
    rounds.clear()
    success, _ = screen_in_rounds(run_round, 3, per_round=2, rounds=3)
    assert rounds == [[0, 1], [2]] and len(success) == 3  # no more grasps than there are


def test_a_screen_without_worlds_is_refused_before_any_work():
    with pytest.raises(ValueError, match="screen_worlds: expected >= 1"):
        lift(worlds=1, grasp=GraspChoice(screen_worlds=0))
    with pytest.raises(ValueError, match="screen_rounds: expected >= 1"):
        lift(worlds=1, grasp=GraspChoice(screen_rounds=0))
    with pytest.raises(ValueError, match="batches: expected >= 1"):
        lift(worlds=1, grasp=GraspChoice(batches=0))
    with pytest.raises(ValueError, match="verify: expected >= 0"):
        lift(worlds=1, grasp=GraspChoice(verify=-1))
    with pytest.raises(ValueError, match=r"confirm: grasp confirmation \(confirm x 8 corner worlds\) 8000000000:"):
        lift(worlds=1, grasp=GraspChoice(confirm=10 ** 9, screen=2, screen_rounds=10 ** 9, candidates=10 ** 9))
    with pytest.raises(ValueError, match=r"screen_worlds: grasp screen \(screen x screen_worlds\) 6000000000: "):
        lift(worlds=1, grasp=GraspChoice(screen_worlds=10 ** 9))


def test_every_task_result_key_is_in_the_readme_table_in_order():
    """README, "Task results, key by key", lists each key of ``TaskResult.to_json()`` once, in the order the keys
    come: every branch's keys (scripted, unscreened, screened; lift, relocate, wipe) appear there in that order."""
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("**Task results, key by key.**", 1)[1].split("\n\n|", 1)[1].split("\n\n", 1)[0]
    table = [re.findall(r"`(\w+)`", row.split("|")[1]) for row in ("|" + section).splitlines()[2:]]
    keys = [k for row in table for k in row]
    screened = GraspSelection("joint", 2, -1.5, 30.0, ((0.1, 0.09),), (2, 0), ((0.1,) * 8, (0.0,) * 8), (0.1,), 11,
                              11, 0.1, 0, (BatchSummary(0, 2, 11, 11, 30.0),))
    results = [TaskResult("lift", "robotiq_2f85", 2, 1.0, 2, LiftMetrics(0.1, 0.09, 0.085), "mug", "scripted"),
               TaskResult("lift", "robotiq_2f85", 2, 1.0, 2, LiftMetrics(0.1, 0.09, 0.085), "mug",
                          "synthesised (joint space)", GraspSelection("joint", 0, -1.0, 3.0)),
               TaskResult("relocate", "allegro_hand_right", 1, 1.0, 1,
                          RelocateMetrics((0.15, 0.0, 0.1), 0.08, 0.03, 0.03), "mug", screened.description, screened),
               TaskResult("wipe", "shadow_hand_right", 1, 1.0, 1,
                          WipeMetrics(("a", "b"), 1.0, (4.0, 5.0), (1.0,), (4.5,), (0.01,)))]
    seen = set()
    for result in results:
        data = result.to_json()
        assert [k for k in keys if k in data] == list(data), result.task  # each key in the table, in its order
        assert json.loads(json.dumps(data)) == data
        seen |= set(data)
    assert seen == set(keys) and len(keys) == len(set(keys))  # and the table lists no other key, each once
    assert results[3].to_json()["mean_normal_force_n"] == {"a": 4.0, "b": 5.0}
    assert results[2].to_json()["batches"] == [{"seed": 0, "grasp_rank": 2, "worlds_passed": 11, "worlds": 11,
                                                "grasp_seconds": 30.0}]
