"""The README's examples (test_readme.py): its ```python blocks, run in order in one fresh folder (as a reader
pasting them would), and every `pchands` command of its ```bash blocks, run in order in another (one folder for
all commands: a later command may read what an earlier one wrote).

``Runs`` runs them one after another in a background thread; conftest.py's ``readme_runs`` fixture starts it
before the session's first test when any of test_readme.py's tests is selected, and each of those tests waits for
its own run. The suite is mostly one core's work, and the examples are processes of their own: they take the
machine's other core (a 2-core machine ran the suite in about 920 s with them in line, 240 s of it theirs).
"""

import os
import re
import shlex
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
SHIPPED = ("examples", "tests")  # README paths to shipped files are relative to the repository's root
TIMEOUT = 900  # s, each run
PYTHON = "python blocks"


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


class Runs:
    """The python blocks (``python``: whether to run them) in ``python_folder``, then ``selected`` commands
    (``[(index in commands(), command)]``) in ``shell_folder``, in order, each as ``subprocess.run`` would with
    ``capture_output=True, text=True, timeout=TIMEOUT``; ``result(PYTHON)`` or ``result(index)`` waits for one
    and returns its ``CompletedProcess`` or raises what the run raised."""

    def __init__(self, python_folder: Path, shell_folder: Path, python: bool, selected: list[tuple[int, str]]):
        script = "\n\n".join(blocks("python"))
        self.env = environment()  # now, before any test: tests running beside the runs change os.environ for a while
        self.jobs = [(PYTHON, [sys.executable, "-c", script], python_folder)] if python else []
        self.jobs += [(index, shlex.split(command), shell_folder) for index, command in selected]
        self.results = {}
        self.done = {key: threading.Event() for key, _, _ in self.jobs}
        self.process, self.stopped = None, False
        self.thread = threading.Thread(target=self._run, name="readme runs", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        for key, argv, cwd in self.jobs:
            try:
                if self.stopped:
                    raise RuntimeError("the session ended before this run")
                self.process = subprocess.Popen(argv, cwd=cwd, env=self.env, stdout=subprocess.PIPE,
                                                stderr=subprocess.PIPE, text=True)
                try:
                    stdout, stderr = self.process.communicate(timeout=TIMEOUT)
                except subprocess.TimeoutExpired:
                    self.process.kill()
                    stdout, stderr = self.process.communicate()
                    raise subprocess.TimeoutExpired(argv, TIMEOUT, stdout, stderr) from None
                self.results[key] = subprocess.CompletedProcess(argv, self.process.returncode, stdout, stderr)
            except Exception as error:  # raised by the run's test
                self.results[key] = error
            finally:
                self.done[key].set()

    def result(self, key) -> subprocess.CompletedProcess:
        self.done[key].wait()
        result = self.results[key]
        if isinstance(result, Exception):
            raise result
        return result

    def stop(self) -> None:
        """No more runs; the one in progress is killed."""
        self.stopped = True
        process = self.process
        if process is not None and process.poll() is None:
            process.kill()
        self.thread.join(timeout=60)
