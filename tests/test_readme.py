"""The README cannot drift: its ```python blocks run in order in one fresh folder (as a reader pasting them would)
and every `pchands` command of its ```bash blocks runs there, in order, and exits 0 (the runs: readme_runs.py,
started in the background when the session starts by conftest.py's ``readme_runs``)."""

import pytest
from conftest import cuda_available
from readme_runs import PYTHON, blocks, commands


def test_readme_has_examples():
    assert len(blocks("python")) >= 5 and len(commands()) >= 20


def test_python_blocks_run_in_order(readme_runs):
    run = readme_runs.result(PYTHON)
    assert run.returncode == 0, run.stderr[-4000:]


@pytest.mark.parametrize("command", commands())
def test_cli_example(command, request, readme_runs):
    if "cuda" in command and not cuda_available():
        pytest.skip("a CUDA example")
    run = readme_runs.result(request.node.callspec.indices["command"])
    assert run.returncode == 0, f"{command}\n{run.stdout[-2000:]}\n{run.stderr[-2000:]}"
