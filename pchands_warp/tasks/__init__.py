"""Manipulation tasks on Newton, each a scripted trajectory on a composed scene and a metric over many worlds.

Every task returns a ``TaskResult`` (``tasks.result``: the worlds, the successes and their rate, the task's metrics,
the grasp and how it was chosen); its ``to_json()`` is what ``pchands task --json`` prints, listed key by key in the
README (Scenes and simulation, "Task results, key by key").
"""

from __future__ import annotations

from pchands_warp.core.errors import InputError
from pchands_warp.sim.scene import Scene
from pchands_warp.tasks.carry import DEFAULTS as CARRY_DEFAULTS
from pchands_warp.tasks.carry import grasp_scene, lift, relocate
from pchands_warp.tasks.result import TaskResult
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


def run_task(name: str, **kwargs) -> TaskResult:
    if name not in RUNNERS:
        raise InputError(f"unknown task '{name}' (expected one of {', '.join(TASKS)})")
    return RUNNERS[name](**kwargs)
