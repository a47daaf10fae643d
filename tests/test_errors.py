"""Errors by kind: an ``InputError`` is the user's (one line, exit status 2, its parameter worded as the command's
flag); any other exception is a bug (its traceback, exit status 1); what the OS refuses about a file is the
user's too."""

import pickle
import re

import numpy as np
import pytest

from pchands_warp.cli import scenes
from pchands_warp.cli.main import build_parser, command_flags, main
from pchands_warp.core.errors import FileFormatError, InputError, OutputError, OutputExistsError


def run(capsys, *argv) -> tuple[int, list[str]]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err.strip().splitlines()


def failing_task(monkeypatch, err: BaseException) -> None:
    def cmd_task(args):
        raise err

    monkeypatch.setattr(scenes, "cmd_task", cmd_task)


def test_input_error_is_worded_with_the_names_given():
    err = InputError("expected >= 1 world per screened grasp, got 0", parameter="screen_worlds")
    assert isinstance(err, ValueError)
    assert str(err) == "screen_worlds: expected >= 1 world per screened grasp, got 0"
    assert err.worded({"screen_worlds": "--screen-worlds"}) == "--screen-worlds: expected >= 1 world per screened " \
                                                              "grasp, got 0"
    assert err.worded({"worlds": "--worlds"}) == str(err)  # a parameter the command has no flag for
    plain = FileFormatError("a.npz: field 'q' is missing")
    assert plain.parameter is None and plain.worded({"q": "--q"}) == "a.npz: field 'q' is missing"


def test_an_existing_output_names_overwrite_as_the_caller_spells_it(tmp_path):
    err = OutputExistsError(tmp_path / "out.usda")
    assert isinstance(err, OutputError) and isinstance(err, FileExistsError)
    assert str(err) == f"{tmp_path / 'out.usda'}: exists; pass overwrite=True to replace it"
    assert err.worded({"overwrite": "--overwrite"}) == f"{tmp_path / 'out.usda'}: exists; pass --overwrite to " \
                                                       "replace it"
    assert str(pickle.loads(pickle.dumps(err))) == str(err)


def test_command_flags_cover_the_subcommand_and_the_options_above_it():
    parser = build_parser()
    flags = command_flags(parser, parser.parse_args(["task", "lift"]))
    assert flags["screen_worlds"] == "--screen-worlds" and flags["verbose"] == "--verbose"
    nested = command_flags(parser, parser.parse_args(["capture", "synth", "--manipulator", "m", "--out", "rig"]))
    assert nested["views"] == "--views" and nested["out"] == "--out"
    assert "screen_worlds" not in nested


def test_an_input_error_prints_one_line_with_the_flag_and_exits_2(capsys, monkeypatch):
    failing_task(monkeypatch, InputError("expected >= 1 world per screened grasp, got 0", parameter="screen_worlds"))
    assert run(capsys, "task", "lift") == (2, ["pchands task: --screen-worlds: expected >= 1 world per screened "
                                               "grasp, got 0"])


def test_verbose_adds_the_traceback_to_a_user_error(capsys, monkeypatch):
    failing_task(monkeypatch, InputError("bad", parameter="screen_worlds"))
    code, err = run(capsys, "--verbose", "task", "lift")
    assert code == 2 and err[0].startswith("Traceback") and err[-1] == "pchands task: --screen-worlds: bad"


def test_a_real_command_words_its_parameter_as_the_flag(capsys, tmp_path):
    code, err = run(capsys, "fk", "robotiq_2f85", "--samples", 2, "--device", "tpu", "--out", tmp_path / "q.npz")
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith("pchands fk: --device: device 'tpu' does not exist here"), err
    assert not (tmp_path / "q.npz").exists()


def test_a_plain_value_error_is_a_bug_with_its_traceback(capsys, monkeypatch):
    failing_task(monkeypatch, ValueError("cannot reshape array of size 3 into shape (2,)"))
    code, err = run(capsys, "task", "lift")
    assert code == 1
    assert err[0].startswith("Traceback") and any("raise err" in line for line in err)
    assert err[-1] == "pchands task: internal error (a bug): ValueError: cannot reshape array of size 3 into shape (2,)"


def test_a_missing_input_file_is_the_users_error_naming_it(capsys, tmp_path):
    missing = tmp_path / "no_such_hand.urdf"
    code, err = run(capsys, "fk", missing, "--samples", 1, "--out", tmp_path / "q.npz")
    assert code == 2 and len(err) == 1 and err[0].startswith(f"pchands fk: {missing}: no such file"), err


def test_an_os_error_names_its_file(capsys, monkeypatch, tmp_path):
    missing = tmp_path / "gone.json"
    failing_task(monkeypatch, FileNotFoundError(2, "No such file or directory", str(missing)))
    assert run(capsys, "task", "lift") == (2, [f"pchands task: {missing}: No such file or directory"])


def test_a_file_numpy_cannot_read_is_a_file_format_error_naming_it(capsys, tmp_path):
    from pchands_warp.registration.targets import load_landmarks

    pickled, garbage = tmp_path / "pickled.npy", tmp_path / "garbage.npy"
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    garbage.write_bytes(b"not an array")
    for bad in (pickled, garbage):
        with pytest.raises(FileFormatError, match=re.escape(f"{bad}: not a readable .npy array")):
            load_landmarks(bad)
    code, err = run(capsys, "fk", "robotiq_2f85", "--q", garbage, "--out", tmp_path / "fk.npz")
    assert code == 2 and len(err) == 1 and f"{garbage}: not a readable .npy array" in err[0], err


@pytest.mark.parametrize("err", [KeyError("body"), RuntimeError("kernel failed"), AssertionError()])
def test_any_other_exception_is_a_bug(capsys, monkeypatch, err):
    failing_task(monkeypatch, err)
    code, lines = run(capsys, "task", "lift")
    assert code == 1 and lines[0].startswith("Traceback")
    assert lines[-1].startswith(f"pchands task: internal error (a bug): {type(err).__name__}")
