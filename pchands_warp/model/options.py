"""Configuration sampling's settings, each owned here once (``Manipulator.sample``, ``pchands fk``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.options import check_fields

SAMPLE_METHODS = ("uniform", "fps")


@dataclass(frozen=True)
class SampleOptions:
    """``samples`` configurations within the joint limits, drawn by ``method`` from ``seed``."""

    samples: int = field(default=1000, metadata={"help": "configurations to sample", "min": 0})
    method: str = field(default=SAMPLE_METHODS[0], metadata={
        "help": "uniform within the limits, or fps: farthest-point sampling of uniform candidates",
        "choices": SAMPLE_METHODS})
    seed: int = field(default=0, metadata={"help": "sampling seed"})

    def __post_init__(self):
        check_fields(self)
