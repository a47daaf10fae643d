"""What a task returns: a ``TaskResult`` (the worlds, the successes, the task's metrics, the grasp), and its JSON
(``to_json``: what ``pchands task --json`` prints and a success-matrix cell holds). The README lists every key
with its unit (Scenes and simulation, "Task results, key by key"); the fields here are named as the keys."""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from pchands_warp.grasp.selection import GraspSelection


def _plain(x):
    """Tuples as lists, recursively (the JSON of a field)."""
    return [_plain(v) for v in x] if isinstance(x, tuple) else x


class _Metrics:
    def to_json(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}


@dataclass(frozen=True)
class LiftMetrics(_Metrics):
    """The lift's: the height lifted to and the object's final rise over the worlds (m)."""

    lift_height_m: float
    mean_final_rise_m: float
    min_final_rise_m: float


@dataclass(frozen=True)
class RelocateMetrics(_Metrics):
    """The relocate's: the target (offset from the object's start, m), the success radius and the object's final
    distance to the target over the worlds (m)."""

    target_offset_m: tuple[float, float, float]
    success_radius_m: float
    mean_distance_m: float
    max_distance_m: float


@dataclass(frozen=True)
class WipeMetrics(_Metrics):
    """The wipe's: the fingertip links judged, the fraction of wiping frames with all of them on the table (mean
    over the worlds), the mean normal force per fingertip (N, in ``fingertips``' order; the JSON maps each name to
    its force), and per world the contact fraction, the mean normal force (N) and the RMS finger-joint tracking
    error while wiping (rad)."""

    fingertips: tuple[str, ...]
    contact_fraction: float
    mean_normal_force_n: tuple[float, ...]
    contact_fraction_per_world: tuple[float, ...]
    mean_normal_force_per_world_n: tuple[float, ...]
    tracking_rms_rad_per_world: tuple[float, ...]

    def to_json(self) -> dict:
        return {**super().to_json(), "mean_normal_force_n": dict(zip(self.fingertips, self.mean_normal_force_n))}


@dataclass(frozen=True)
class TaskResult:
    """One task run over ``worlds`` jittered worlds: the ``successes`` and their rate, the manipulator, the object
    (None for the wipe: the table), the task's ``metrics``, and for the carry tasks the ``grasp`` ("scripted", or
    ``GraspSelection.description``) with the ``selection`` of a synthesised one (None for a scripted one).

    ``to_json`` flattens it: the keys of the fields set, then the metrics', then the selection's (README, Scenes and
    simulation, "Task results, key by key")."""

    task: str
    manipulator: str
    worlds: int
    success_rate: float
    successes: int
    metrics: LiftMetrics | RelocateMetrics | WipeMetrics
    object: str | None = None
    grasp: str | None = None
    selection: GraspSelection | None = None

    @classmethod
    def judged(cls, task: str, worlds: int, success: np.ndarray, **rest) -> TaskResult:
        """The result of ``task`` whose worlds succeeded where ``success`` [worlds]; ``rest``: the other fields."""
        return cls(task=task, worlds=int(worlds), success_rate=float(np.mean(success)),
                   successes=int(np.sum(success)), **rest)

    def to_json(self) -> dict:
        out = {"task": self.task, "worlds": self.worlds, "success_rate": self.success_rate,
               "successes": self.successes, "manipulator": self.manipulator}
        if self.object is not None:
            out["object"] = self.object
        out.update(self.metrics.to_json())
        if self.grasp is not None:
            out["grasp"] = self.grasp
        if self.selection is not None:
            out.update(self.selection.to_json())
        return out
