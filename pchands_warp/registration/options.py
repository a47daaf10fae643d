"""The registration settings, each owned here once: one registration (``RegisterOptions``: ``pchands register``)
and a batch of frames (``BatchOptions``: ``register_frames``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing torch or Warp.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.options import check_fields

DEFAULT_TEMPLATE = "human_hand_right"


@dataclass(frozen=True)
class RegisterOptions:
    """One registration: the ``template`` (a bundled template or manipulator name, or a file), every stage's Adam
    steps scaled by ``steps_scale`` (``register.with_stages``), and the torch ``threads`` of the process."""

    template: str = field(default=DEFAULT_TEMPLATE, metadata={
        "help": "a bundled template or manipulator name, or a template stage / manipulator file"})
    steps_scale: float = field(default=1.0, metadata={"help": "scale every stage's Adam steps"})
    threads: int = field(default=1, metadata={"help": "torch threads of this process", "min": 1})

    def __post_init__(self):
        from pchands_warp.core.limits import check_steps_scale  # Warp: only once options are made, not for --help

        check_fields(self)
        check_steps_scale(self.steps_scale, "steps_scale")


@dataclass(frozen=True)
class BatchOptions:
    """A batch of frames (``register_frames``): a failing frame retried ``retries`` times; as Ray tasks, a local
    Ray of ``ray_cpus`` CPUs (0: all) and ``gpus_per_task`` of a GPU per task (0: on the CPU)."""

    retries: int = field(default=2, metadata={"help": "retries of a failing frame", "min": 0})
    ray_cpus: int = field(default=0, metadata={"help": "CPUs of a local Ray (0: all)", "min": 0})
    gpus_per_task: float = field(default=0.0, metadata={"help": "GPU share of each Ray task (0: CPU)"})

    def __post_init__(self):
        check_fields(self)
