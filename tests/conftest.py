import os
from pathlib import Path

import pytest

os.environ.setdefault("PCHANDS_DEVICE", "cpu")
# One OpenMP thread for torch (read when torch is imported, after this file), and for the processes the tests
# start with this environment: the tensors here are small, and torch's second thread spins on the core that
# Warp's CPU launches (split over the cores) or another process needs. On this 2-core machine a 16-candidate
# grasp synthesis took 3.7 s with two threads and 2.9 s with one, and 34 s against 4 s while another process
# kept one core busy.
os.environ.setdefault("OMP_NUM_THREADS", "1")

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def data_dir():
    return DATA


def cuda_available():
    import warp as wp

    from pchands_warp.core.device import init_warp

    init_warp()
    return wp.is_cuda_available()


@pytest.fixture(scope="session", autouse=True)
def readme_runs(request, tmp_path_factory):
    """test_readme.py's examples (``readme_runs.Runs``), started before the session's first test when any of that
    file's tests is selected, so that they run beside the rest of the suite; None when none is."""
    selected = [item for item in request.session.items if item.path.name == "test_readme.py"]
    if not selected:
        yield None
        return
    from readme_runs import Runs, commands, fresh_folder

    listed = commands()
    indices = sorted(item.callspec.indices["command"] for item in selected if item.originalname == "test_cli_example")
    cuda = any("cuda" in listed[i] for i in indices) and cuda_available()
    runs = Runs(fresh_folder(tmp_path_factory, "python"), fresh_folder(tmp_path_factory, "shell"),
                any(item.originalname == "test_python_blocks_run_in_order" for item in selected),
                [(i, listed[i]) for i in indices if cuda or "cuda" not in listed[i]])  # as the test skips them
    yield runs
    runs.stop()
