"""Manipulation tasks on Newton, each a scripted trajectory on a composed scene and a metric over many worlds.

Every task returns a JSON-ready dict with at least ``success_rate`` and ``worlds``.
"""

from __future__ import annotations

from pchands_warp.core.errors import InputError
from pchands_warp.sim.scene import Scene
from pchands_warp.tasks.carry import DEFAULTS as CARRY_DEFAULTS
from pchands_warp.tasks.carry import grasp_scene, lift, relocate
from pchands_warp.tasks.wipe import DEFAULT_HAND, wipe, wipe_plan

TASKS = ("lift", "relocate", "wipe")
DEFAULTS = {**CARRY_DEFAULTS, "wipe": (DEFAULT_HAND, None)}
RUNNERS = {"lift": lift, "relocate": relocate, "wipe": wipe}


def example_scene(task: str) -> Scene:
    """The scene a task composes for its default manipulator and object (bundled in ``stages_usd/scenes``)."""
    manipulator, obj = DEFAULTS[task]
    return wipe_plan(manipulator)[0] if task == "wipe" else grasp_scene(manipulator, obj)[0]


def example_scene_name(task: str) -> str:
    manipulator, obj = DEFAULTS[task]
    return f"{task}_{manipulator}_{obj or 'table'}"


def run_task(name: str, **kwargs) -> dict:
    if name not in RUNNERS:
        raise InputError(f"unknown task '{name}' (expected one of {', '.join(TASKS)})")
    return RUNNERS[name](**kwargs)
