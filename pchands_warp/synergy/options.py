"""The synergy fit's, report's and sweep's settings the command line exposes, each owned here once
(``SynergyModel.fit``, ``pchands synergy fit``; ``synergy.report.write_report`` and ``tasks.lift_along_pc1``,
``pchands synergy report``; ``sweep_figure`` / ``sweep_stage``, ``pchands synergy sweep``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.options import check_fields


@dataclass(frozen=True)
class SynergyFitOptions:
    """How ``SynergyModel.fit`` fits: configurations sampled per manipulator, CVAE epochs, end-effector alignment
    rounds, the seed of the samples and of the training."""

    samples_per_manipulator: int = field(default=10_000, metadata={"help": "configurations per manipulator",
                                                                   "min": 1})
    seed: int = field(default=0, metadata={"help": "seed of the sampled configurations and of the training"})
    epochs: int = field(default=30, metadata={"help": "CVAE training epochs", "min": 1})
    align_rounds: int = field(default=2, metadata={"help": "end-effector alignment rounds"})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class SynergyReportOptions:
    """What the report measures on: ``samples`` configurations per manipulator; with its lift task, ``object``
    lifted in ``lift_worlds`` worlds."""

    samples: int = field(default=1000, metadata={"help": "configurations per manipulator", "min": 1})
    object: str = field(default="tomato_soup_can", metadata={"help": "--lift: the object"})
    lift_worlds: int = field(default=1, metadata={"help": "--lift: worlds (seeded jitter of the object)", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class SynergySweepOptions:
    pc: int = field(default=1, metadata={"help": "the principal component swept (1: the first)", "min": 1})

    def __post_init__(self):
        check_fields(self)
