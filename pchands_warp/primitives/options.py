"""The primitive fit's and the wipe replay's settings, each owned here once (``PrimitiveModel.fit``,
``pchands primitives fit``; ``primitives.execute.replay`` / ``finger_cycle``, ``pchands primitives wipe``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.options import check_fields

WIPE_HANDS = ("shadow_hand_right", "human_hand_right")
JOINT_SETS = ("all", "flexion")


@dataclass(frozen=True)
class PrimitiveFitOptions:
    """How ``PrimitiveModel.fit`` fits: on the ``joints`` ("flexion": the 15-DOF subset), the PCs reaching
    ``variance`` of it, ``n_basis`` Gaussian bases per PC, each segment time-normalised to ``samples`` phases."""

    joints: str = field(default="all", metadata={"help": "flexion: the 15-DOF subset", "choices": JOINT_SETS})
    variance: float = field(default=0.9, metadata={"help": "keep the PCs reaching this share of the variance"})
    n_basis: int = field(default=20, metadata={"help": "Gaussian bases per PC", "min": 1})
    samples: int = field(default=100, metadata={"help": "samples per time-normalised segment", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class WipeReplayOptions:
    """How a task's primitive drives the wipe task: on ``hand``, via points held to ``via_std``, the cycle
    ``time_scale``d, ``samples`` ProMP draws (from ``seed``) besides the mean, the strokes scaled by ``gain``."""

    hand: str = field(default=WIPE_HANDS[0], metadata={"help": "the hand that wipes", "choices": WIPE_HANDS})
    via_std: float = field(default=0.01, metadata={"help": "via-point standard deviation (rad)"})
    time_scale: float = field(default=1.0, metadata={"help": "> 1 wipes slower"})
    samples: int = field(default=0, metadata={"help": "also replay this many ProMP draws, one world each", "min": 0})
    seed: int = field(default=0, metadata={"help": "seed of the ProMP draws"})
    gain: float = field(default=0.35, metadata={"help": "calibration gain of the finger strokes"})

    def __post_init__(self):
        check_fields(self)
