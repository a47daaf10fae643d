"""The retargeting settings the command line exposes, each owned here once (``retarget``, ``run``, ``refine``,
``pchands retarget``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing torch.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.options import check_fields

METHODS = ("points", "ik")


@dataclass(frozen=True)
class RetargetOptions:
    """How a motion is retargeted (``retarget.solve.retarget``, ``retarget.pipeline.run``) and refined against the
    object (``retarget.refine.refine``)."""

    method: str = field(default=METHODS[0], metadata={
        "help": "points: per-finger ICP maps then IK (Zero-shot dexterity report §0.2); ik: IK to the human "
                "fingertips", "choices": METHODS})
    steps: int = field(default=300, metadata={"help": "--refine: refinement steps (Adam)", "min": 1})

    def __post_init__(self):
        check_fields(self)
