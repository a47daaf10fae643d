"""The README cannot drift: its ```python blocks run in order in one fresh folder (as a reader pasting them would)
and every `pchands` command of its ```bash blocks runs there, in order, and exits 0."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import cuda_available

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
SHIPPED = ("examples", "tests")  # README paths to shipped files are relative to the repository's root


def blocks(language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", README, flags=re.S | re.M)


def commands() -> list[str]:
    lines = [line.split("  #")[0].strip() for block in blocks("bash") for line in block.splitlines()]
    return [line for line in lines if line.startswith("pchands ")]


def environment() -> dict:
    env = dict(os.environ, PCHANDS_DEVICE="cpu", MPLBACKEND="Agg")
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def fresh_folder(tmp_path_factory, name: str) -> Path:
    folder = tmp_path_factory.mktemp(name)
    for shipped in SHIPPED:
        (folder / shipped).symlink_to(ROOT / shipped)
    return folder


@pytest.fixture(scope="module")
def python_folder(tmp_path_factory):
    return fresh_folder(tmp_path_factory, "python")


@pytest.fixture(scope="module")
def shell_folder(tmp_path_factory):
    """One folder for all commands, in order: a later command may read what an earlier one wrote."""
    return fresh_folder(tmp_path_factory, "shell")


def test_readme_has_examples():
    assert len(blocks("python")) >= 5 and len(commands()) >= 20


def test_python_blocks_run_in_order(python_folder):
    script = "\n\n".join(blocks("python"))
    run = subprocess.run([sys.executable, "-c", script], cwd=python_folder, env=environment(), capture_output=True,
                         text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-4000:]


@pytest.mark.parametrize("command", commands())
def test_cli_example(command, shell_folder):
    if "cuda" in command and not cuda_available():
        pytest.skip("a CUDA example")
    run = subprocess.run(shlex.split(command), cwd=shell_folder, env=environment(), capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, f"{command}\n{run.stdout[-2000:]}\n{run.stderr[-2000:]}"
