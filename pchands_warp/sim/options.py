"""The simulation's settings, each owned here once: the solvers, the default solver, the physics step, worlds and
seeds of ``simulate`` (``pchands sim``) and of the tasks (``pchands task``, ``success_matrix``, ``wipe``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing Warp or Newton.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.errors import InputError
from pchands_warp.core.options import check_choice, check_fields

SOLVERS = ("mujoco", "mujoco-c", "mujoco-warp", "featherstone", "xpbd", "semi-implicit")
DEFAULT_SOLVER = SOLVERS[0]  # MuJoCo C for one world on the CPU, MuJoCo Warp otherwise (runner.make_solver)


def check_solver(solver: str, parameter: str = "solver") -> None:
    check_choice(solver, SOLVERS, parameter)


@dataclass(frozen=True)
class SimOptions:
    """How ``simulate`` runs a scene along a trajectory (``pchands sim``)."""

    solver: str = field(default=DEFAULT_SOLVER, metadata={"help": "Newton solver", "choices": SOLVERS})
    worlds: int = field(default=1, metadata={"help": "worlds simulated at once, each with its own object jitter",
                                             "min": 1})
    seed: int = field(default=0, metadata={"help": "seed of the per-world object jitter"})
    dt: float = field(default=0.002, metadata={"help": "physics step in s (control runs at 50 Hz)"})

    def __post_init__(self):
        check_fields(self)
        if not self.dt > 0:
            raise InputError(f"expected a physics step > 0 s, got {self.dt}", parameter="dt")


@dataclass(frozen=True)
class TaskOptions:
    """How a manipulation task runs (``pchands task``; ``lift``, ``relocate``, ``wipe``, ``success_matrix``)."""

    worlds: int = field(default=16, metadata={"help": "jittered worlds the task runs in (with --matrix: per pair)",
                                              "min": 1})
    seed: int = field(default=0, metadata={"help": "seed of the per-world object jitter"})
    solver: str = field(default=DEFAULT_SOLVER, metadata={"help": "Newton solver", "choices": SOLVERS})

    def __post_init__(self):
        check_fields(self)
