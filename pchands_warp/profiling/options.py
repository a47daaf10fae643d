"""The profile families' sweeps and repeats, each owned here once (``profile_fk``, ``profile_render``,
``profile_elastic``, ``profile_collision``, ``profile_sim``, ``profile_primitives``, ``profile_grasp``,
``profile_retarget``, ``profile_synergy``, ``profile_capture``, ``profile_registration`` and
``pchands profile FAMILY``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing Warp or torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.options import check_fields
from pchands_warp.grasp.options import SynthesisOptions
from pchands_warp.sim.options import DEFAULT_SOLVER, SOLVERS
from pchands_warp.synergy.options import SynergyFitOptions

REPEATS_HELP = "timed calls per row, best kept"


@dataclass(frozen=True)
class FKProfile:
    batches: tuple[int, ...] = field(default=(1, 100, 10_000, 100_000, 1_000_000),
                                     metadata={"help": "batch sizes", "min": 1})
    repeats: int = field(default=20, metadata={"help": REPEATS_HELP, "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class RenderProfile:
    rays: tuple[tuple[int, int], ...] = field(default=((1024, 64), (4096, 128), (16384, 256), (1_000_000, 100)),
                                              metadata={"help": "RAYSxSAMPLES shapes, e.g. 4096x128 1000000x100"})
    repeats: int = field(default=10, metadata={"help": REPEATS_HELP, "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class SimProfile:
    worlds: tuple[int, ...] = field(default=(1, 16), metadata={"help": "world counts", "min": 1})
    solvers: tuple[str, ...] = field(default=(DEFAULT_SOLVER,), metadata={
        "help": "Newton solver", "choices": SOLVERS, "repeat": True})
    steps: int = field(default=200, metadata={"help": "timed steps per row", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class GraspProfile:
    manipulator: str = field(default="allegro_hand_right", metadata={"help": "bundled name or manipulator file"})
    object: str = field(default="tomato_soup_can", metadata={"help": "bundled object name or object stage"})
    candidates: tuple[int, ...] = field(default=(16, 64, 256), metadata={"help": "batch sizes", "min": 1})
    steps: int = field(default=SynthesisOptions.steps, metadata={"help": "Adam steps per run", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class RetargetProfile:
    manipulators: tuple[str, ...] = field(default=("allegro_hand_right", "leap_hand_right"),
                                          metadata={"help": "bundled names or manipulator files"})
    frames: int = field(default=300, metadata={"help": "frames of the (looped) demonstration", "min": 1})
    steps: int = field(default=100, metadata={"help": "refinement steps (0: no refinement row)", "min": 0})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class PhysicsProfile:
    """The elastic and collision families'."""

    repeats: int = field(default=10, metadata={"help": REPEATS_HELP, "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class PrimitivesProfile:
    repeats: int = field(default=5, metadata={"help": REPEATS_HELP, "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class CaptureProfile:
    repeats: int = field(default=5, metadata={"help": REPEATS_HELP, "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class SynergyProfile:
    samples: int = field(default=SynergyFitOptions.samples_per_manipulator,
                         metadata={"help": "configurations per manipulator", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class RegisterProfile:
    template: str = field(default="human_hand_right", metadata={"help": "bundled template name or file"})
    points: int = field(default=20_000, metadata={"help": "surface samples per scan before the view cut", "min": 1})
    frames: int = field(default=3, metadata={"help": "frames per row", "min": 1})
    steps_scale: float = field(default=1.0, metadata={"help": "scale every stage's Adam steps"})
    threads: int = field(default=1, metadata={"help": "torch threads", "min": 1})

    def __post_init__(self):
        check_fields(self)
