"""Choosing a carry task's synthesised grasp from simulated trials (``GraspChoice``): batches of grasps are
optimised, the best ranked of each are screened in rounds, the finalists confirmed in the jitter box's 8 corners
and, with more than one batch, the kept grasp verified in more worlds; the best of the batches' kept grasps is run.

The policy is here; the trials are the task's: ``select_grasp`` takes ``trials``, which for one batch of grasps
gives the function that simulates some of them (indices in rank order) in the worlds of a ``Jitter`` and judges
each world by the task's own test, returning ``(success, score)`` ``[grasps, worlds]`` (the score in m: the
lift's rise, minus the relocate's distance to the target). ``tasks.carry`` makes them from its plans.

What the selection reports (``GraspSelection.to_json``) is listed key by key in the README (Scenes and
simulation, "Task results, key by key").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from pchands_warp.core.device import resolve_device
from pchands_warp.core.limits import check_worlds
from pchands_warp.grasp.options import GraspChoice
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.sim.runner import Jitter

if TYPE_CHECKING:
    from pchands_warp.grasp.synthesis import GraspSet

SCREEN_SEED_OFFSET = 1000  # the screen's worlds are jittered with the task's seed plus this: not the scored worlds
VERIFY_SEED_OFFSET = 2000  # and the kept grasp's verification worlds with this

TrialRun = Callable[[np.ndarray, Jitter], tuple[np.ndarray, np.ndarray]]  # (indices, jitter) -> (success, score)
Trials = Callable[["GraspSet"], TrialRun]  # one batch's grasps -> how some of them are tried


def screened_order(success: np.ndarray, score: np.ndarray) -> np.ndarray:
    """Screened grasps ``[grasps, worlds]`` (best-ranked grasp first), best first: the most successful worlds,
    then the highest mean score (m, to the mm: the lift's rise, minus the relocate's distance), then the better
    ranked."""
    return np.lexsort((np.arange(len(score)), -np.round(score.mean(axis=1), 3), -success.sum(axis=1)))


def screened_best(success: np.ndarray, score: np.ndarray) -> int:
    """The grasp to keep from screening results ``[grasps, worlds]``: the first of ``screened_order``."""
    return int(screened_order(success, score)[0])


def screen_in_rounds(run_round, grasps: int, per_round: int, rounds: int) -> tuple[np.ndarray, np.ndarray]:
    """Screening results ``(success, score)`` ``[screened, worlds]`` over rounds of ``per_round`` grasps in rank
    order: ``run_round(indices)`` simulates one round; the rounds stop after one in which a grasp passes in every
    world, after ``rounds`` rounds, or when the ``grasps`` are all screened."""
    success, score = [], []
    for start in range(0, min(per_round * rounds, grasps), per_round):
        s, v = run_round(np.arange(start, min(start + per_round, grasps)))
        success.append(s)
        score.append(v)
        if s.all(axis=1).any():
            break
    return np.concatenate(success), np.concatenate(score)


@dataclass(frozen=True, eq=False)
class Confirmation:
    """What ``confirmed_best`` kept: the grasp's ``index``, the grasps confirmed (``ranks``, empty without a
    confirmation) with their confirmation results ``success``, ``score`` ``[confirmed, worlds]`` (empty without
    one), and the kept grasp's results over all its worlds (screening, then confirmation)."""

    index: int
    kept_success: np.ndarray
    kept_score: np.ndarray
    ranks: tuple[int, ...] = ()
    success: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    score: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


def confirmed_best(success: np.ndarray, score: np.ndarray, run_confirm, confirm: int) -> Confirmation:
    """The grasp kept after screening results ``(success, score)`` ``[screened, worlds]``: the ``confirm`` first of
    ``screened_order`` are simulated again by ``run_confirm(indices)`` (more worlds each) and the best over all
    their worlds kept (``screened_best``); ``confirm`` < 2 keeps the screen's pick."""
    finalists = screened_order(success, score)[:confirm] if confirm > 1 else np.zeros(0, np.int64)
    if len(finalists) < 2:
        index = screened_best(success, score)
        return Confirmation(index, success[index], score[index])
    more_success, more_score = run_confirm(finalists)
    every_success = np.hstack([success[finalists], more_success])
    every_score = np.hstack([score[finalists], more_score])
    best = screened_best(every_success, every_score)
    return Confirmation(int(finalists[best]), every_success[best], every_score[best], tuple(finalists.tolist()),
                        more_success, more_score)


def check_selection_memory(m: Manipulator, choice: GraspChoice, device) -> None:
    """Refuse a screen, confirmation or verification whose worlds ``device`` cannot hold, before any grasp is
    optimised (nothing is simulated unless ``choice`` is synthesised and screened)."""
    if choice.method != "synthesised" or choice.screen <= 1:
        return
    device, bodies = resolve_device(device), m.n_bodies + 1
    check_worlds(min(choice.screen, choice.candidates) * choice.screen_worlds, bodies, device,
                 "grasp screen (screen x screen_worlds)", "screen_worlds")
    check_worlds(min(choice.confirm, choice.screen * choice.screen_rounds, choice.candidates)
                 * len(Jitter().corners().offsets), bodies, device,
                 "grasp confirmation (confirm x 8 corner worlds)", "confirm")
    check_worlds(choice.verify, bodies, device, "grasp verification worlds", "verify")


def synthesise_batch(m: Manipulator, obj, choice: GraspChoice, device, batch: int = 0) -> GraspSet:
    """Batch ``batch`` of ``choice``'s grasps: ``choice.grasps`` if given, else synthesised with seed
    ``choice.seed + batch`` (in the synergy model's space if ``choice.synergy``)."""
    # grasp.synthesis and grasp.synergy_space import torch (about 2.5 s): imported here, so that the tasks
    # (tasks.carry imports this module) import without it for scripted grasps and the wipe
    from pchands_warp.grasp.synergy_space import SynergySpace
    from pchands_warp.grasp.synthesis import synthesize

    device = resolve_device(device)
    if choice.grasps is not None:
        return choice.grasps
    space = None if choice.synergy is None else SynergySpace(choice.synergy, m, k=choice.synergies, device=device)
    return synthesize(m, obj, candidates=choice.candidates, seed=choice.seed + batch, space=space, device=device)


def _rounded(scores: np.ndarray) -> tuple:
    """Scores (m) to 0.1 mm as nested tuples of floats, as they are reported."""
    values = np.round(scores, 4).tolist()
    return tuple(tuple(v) if isinstance(v, list) else v for v in values)


@dataclass(frozen=True, eq=False)
class BatchScreen:
    """One batch's screening (``screen``): the grasp kept (``index``, its rank), the scores (m, rank order):
    ``screen_score`` ``[screened, worlds]``, the grasps confirmed and their ``confirm_score`` ``[confirmed, 8]``,
    ``verify_score`` ``[verify]`` (empty when not verified), and the kept grasp's results over all its worlds."""

    index: int
    screen_score: np.ndarray
    confirmation: Confirmation
    verify_score: np.ndarray
    kept_success: np.ndarray
    kept_score: np.ndarray


def screen(grasps: GraspSet, trial: TrialRun, choice: GraspChoice, seed: int) -> BatchScreen:
    """Simulate the best-ranked grasps in rounds of ``choice.screen`` (``screen_in_rounds``), each in
    ``choice.screen_worlds`` worlds jittered as the task's are (seed ``seed + SCREEN_SEED_OFFSET``, every grasp
    meeting the same jitters), then confirm the best (``confirmed_best``: ``choice.confirm`` grasps in the jitter
    box's 8 corners, its extremes) and, with more than one batch, verify the kept grasp in ``choice.verify`` worlds
    (seed ``seed + VERIFY_SEED_OFFSET``). ``trial`` simulates some of the batch's grasps (see the module
    docstring)."""
    screen_worlds = Jitter().repeating(choice.screen_worlds, seed + SCREEN_SEED_OFFSET)
    success, score = screen_in_rounds(lambda i: trial(i, screen_worlds), len(grasps), choice.screen,
                                      choice.screen_rounds)
    confirmed = confirmed_best(success, score, lambda i: trial(i, Jitter().corners()), choice.confirm)
    kept_success, kept_score, verified = confirmed.kept_success, confirmed.kept_score, np.zeros(0)
    if choice.batches > 1 and choice.verify > 0:
        verify_success, verified = (x[0] for x in trial(np.array([confirmed.index]),
                                                         Jitter().repeating(choice.verify, seed + VERIFY_SEED_OFFSET)))
        kept_success, kept_score = np.hstack([kept_success, verify_success]), np.hstack([kept_score, verified])
    return BatchScreen(confirmed.index, score, confirmed, verified, kept_success, kept_score)


@dataclass(frozen=True)
class BatchSummary:
    """One batch tried (``GraspSelection.batches``): its synthesis ``seed``, the rank of the grasp it kept, the
    worlds that grasp passed of its worlds (screening, corners, verification) and the synthesis time (s)."""

    seed: int
    grasp_rank: int
    worlds_passed: int
    worlds: int
    grasp_seconds: float

    def to_json(self) -> dict:
        return {"seed": self.seed, "grasp_rank": self.grasp_rank, "worlds_passed": self.worlds_passed,
                "worlds": self.worlds, "grasp_seconds": self.grasp_seconds}


@dataclass(frozen=True)
class GraspSelection:
    """The synthesised grasp a carry task runs and how it was chosen (``select_grasp``): the ``space`` it was
    optimised in ("joint", or a synergy model's), its ``rank`` in its batch, weighted ``energy`` and the batch's
    synthesis ``seconds``; the scores (m, rank order: the lift's rise, minus the relocate's distance) of the screen
    ``[screened, worlds]``, the grasps confirmed (``confirm_ranks``) and their scores in the 8 corners, the
    verification's, the worlds the kept grasp passed of all its worlds and its mean score there, the ``batch`` kept
    and a ``BatchSummary`` per batch tried. Unscreened (``GraspChoice.screen`` 0 or 1: the best ranked of one batch
    taken as it is) the scores and ``batches`` are empty and the verification, kept-grasp and ``batch`` fields None.

    ``to_json`` gives the task result's grasp keys (absent ones where None); the README lists them with their units
    (Scenes and simulation, "Task results, key by key")."""

    space: str
    rank: int
    energy: float
    seconds: float
    screen_score_m: tuple[tuple[float, ...], ...] = ()
    confirm_ranks: tuple[int, ...] = ()
    confirm_score_m: tuple[tuple[float, ...], ...] = ()
    verify_score_m: tuple[float, ...] | None = None
    kept_worlds_passed: int | None = None
    kept_worlds: int | None = None
    kept_mean_score_m: float | None = None
    batch: int | None = None
    batches: tuple[BatchSummary, ...] = ()

    @property
    def description(self) -> str:
        """What a task result calls the grasp (its ``grasp`` key)."""
        return f"synthesised ({self.space} space)"

    @property
    def screened(self) -> bool:
        return self.batch is not None

    def to_json(self) -> dict:
        out = {"grasp_rank": self.rank, "grasp_energy": self.energy, "grasp_seconds": self.seconds,
               "screen_score_m": [list(s) for s in self.screen_score_m], "confirm_ranks": list(self.confirm_ranks),
               "confirm_score_m": [list(s) for s in self.confirm_score_m]}
        if self.screened:
            out.update({"verify_score_m": list(self.verify_score_m), "kept_worlds_passed": self.kept_worlds_passed,
                        "kept_worlds": self.kept_worlds, "kept_mean_score_m": self.kept_mean_score_m,
                        "grasp_batch": self.batch})
        out["batches"] = [b.to_json() for b in self.batches]
        return out


def select_grasp(m: Manipulator, obj, trials: Trials, choice: GraspChoice, seed: int,
                 device) -> tuple[GraspSet, GraspSelection]:
    """The grasps of the batch kept and what was chosen of them: grasps optimised (``synthesise_batch``) and, with
    ``choice.screen`` > 1, screened (``screen``, each batch's grasps tried by ``trials(grasps)``; ``seed``: the
    task's) in batches while the kept grasp fails any of its worlds, up to ``choice.batches``; the best of the
    batches' kept grasps (``screened_best``: every batch's kept grasp meets the same worlds)."""
    if choice.screen <= 1:
        grasps = synthesise_batch(m, obj, choice, device)
        return grasps, GraspSelection(grasps.space, 0, float(grasps.total[0]), float(grasps.seconds))
    if choice.grasps is not None:  # the grasps given are the one batch
        choice = replace(choice, batches=1)
    tried: list[tuple[GraspSet, BatchScreen]] = []
    for batch in range(choice.batches):
        grasps = synthesise_batch(m, obj, choice, device, batch)
        screened = screen(grasps, trials(grasps), choice, seed)
        tried.append((grasps, screened))
        if screened.kept_success.all():
            break
    best = screened_best(np.stack([s.kept_success for _, s in tried]), np.stack([s.kept_score for _, s in tried]))
    grasps, kept = tried[best]
    return grasps, GraspSelection(
        space=grasps.space, rank=kept.index, energy=float(grasps.total[kept.index]), seconds=float(grasps.seconds),
        screen_score_m=_rounded(kept.screen_score), confirm_ranks=kept.confirmation.ranks,
        confirm_score_m=_rounded(kept.confirmation.score), verify_score_m=_rounded(kept.verify_score),
        kept_worlds_passed=int(kept.kept_success.sum()), kept_worlds=len(kept.kept_success),
        kept_mean_score_m=round(float(kept.kept_score.mean()), 4), batch=best,
        batches=tuple(BatchSummary(choice.seed + b, s.index, int(s.kept_success.sum()), len(s.kept_success),
                                   float(g.seconds)) for b, (g, s) in enumerate(tried)))
