"""The grasp settings, each owned here once: grasp synthesis (``synthesize``, ``pchands grasp``) and how a carry
task picks its grasp (``GraspChoice``: ``lift``, ``relocate``, ``pchands task``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing torch or Warp.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pchands_warp.core.options import check_fields

if TYPE_CHECKING:
    from pchands_warp.grasp.synthesis import GraspSet
    from pchands_warp.synergy.model import SynergyModel

GRASP_METHODS = ("synthesised", "scripted")


@dataclass(frozen=True)
class SynthesisOptions:
    """One batch of grasp synthesis (``synthesize``): ``candidates`` optimised together for ``steps`` Adam steps
    from starts drawn with ``seed``; in a synergy model's latent space, its first ``synergies`` coordinates."""

    candidates: int = field(default=64, metadata={"help": "grasps optimised in one batch", "min": 1})
    steps: int = field(default=200, metadata={"help": "Adam steps", "min": 0})
    seed: int = field(default=0, metadata={"help": "seed of the starting poses"})
    synergies: int = field(default=3, metadata={"help": "--synergy: how many synergies", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class GraspOutputOptions:
    """What ``pchands grasp`` writes beside the grasps: the ``show`` best in the USD stage (``grasp_stage``)."""

    show: int = field(default=4, metadata={"help": "best grasps in the USD stage", "min": 1})

    def __post_init__(self):
        check_fields(self)


@dataclass(frozen=True)
class GraspChoice:
    """How a carry task grasps: ``method`` "synthesised" (optimised by ``grasp.synthesis``, the default) or
    "scripted" (``grasp_scene``'s per-style plan); ``candidates`` optimised, of which the ``screen`` best ranked are
    tried in simulation first, each in ``screen_worlds`` jittered worlds, and the one that passes the task's own
    test in the most of them kept (``screened_best``; 0 or 1: the best ranked is taken as it is); while no
    screened grasp passes in all its worlds, the next ``screen`` are tried, up to ``screen_rounds`` rounds
    (``screen_in_rounds``); then the ``confirm`` best screened are tried again in the 8 corner worlds of the
    jitter box and the best over all their worlds kept (0 or 1: the screen's pick); with ``batches`` > 1 the kept
    grasp is also simulated in ``verify`` more jittered worlds (a third seed), and while it fails any of its
    screening, confirmation and verification worlds, another batch of ``candidates`` (the next seed) is optimised
    and screened, up to ``batches`` batches, and the kept grasp that passes in the most of its worlds is taken
    (``screened_best`` over the batches' kept grasps); ``synergy`` (a ``SynergyModel``) optimises its first
    ``synergies`` latent coordinates instead of the joints; or ``grasps``, a ``GraspSet`` already synthesised (one
    batch)."""

    method: str = field(default=GRASP_METHODS[0], metadata={
        "help": "synthesised (optimised for the pair) or scripted (per-style plan)", "choices": GRASP_METHODS})
    candidates: int = field(default=SynthesisOptions.candidates, metadata={"help": "grasps optimised", "min": 1})
    screen: int = field(default=6, metadata={
        "help": "simulate the N best-ranked grasps first and keep the one that passes the task in the most worlds "
                "(0 or 1: take the best-ranked)", "min": 0})
    screen_worlds: int = field(default=3, metadata={"help": "--screen: jittered worlds per grasp", "min": 1})
    screen_rounds: int = field(default=3, metadata={
        "help": "--screen: while no screened grasp passes in all its worlds, screen the next N, up to this many "
                "rounds", "min": 1})
    confirm: int = field(default=3, metadata={
        "help": "--screen: simulate the N best screened grasps again in the 8 corners of the jitter box and keep the "
                "best over all their worlds (0 or 1: keep the screen's pick)", "min": 0})
    batches: int = field(default=5, metadata={
        "help": "--screen: while the kept grasp fails any of its screening, confirmation and verification worlds, "
                "optimise and screen another batch of candidates (the next seed), up to N batches, and keep the "
                "grasp that passes in the most of its worlds", "min": 1})
    verify: int = field(default=8, metadata={
        "help": "--batches > 1: simulate the kept grasp in N more jittered worlds before taking it", "min": 0})
    synergy: SynergyModel | None = field(default=None, metadata={
        "help": "a synergy model: optimise grasps in its latent space"})
    grasps: GraspSet | None = field(default=None, metadata={"help": "grasps already synthesised (one batch)"})
    seed: int = field(default=SynthesisOptions.seed, metadata={"help": "seed of the first batch of candidates"})
    synergies: int = field(default=SynthesisOptions.synergies, metadata={"help": "--synergy: how many synergies",
                                                                         "min": 1})

    def __post_init__(self):
        check_fields(self)
