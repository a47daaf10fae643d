"""Choosing a grasp from simulated trials: rank screened grasps by their results, screen in rounds, confirm the
finalists in more worlds (``tasks.carry`` runs the simulations, and takes the best of its batches' kept grasps
with ``screened_best``)."""

from __future__ import annotations

import numpy as np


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


def confirmed_best(success: np.ndarray, score: np.ndarray, run_confirm, confirm: int) -> tuple[int, list, dict]:
    """The grasp kept after screening results ``(success, score)`` ``[screened, worlds]``: the ``confirm`` first of
    ``screened_order`` are simulated again by ``run_confirm(indices)`` (more worlds each) and the best over all
    their worlds kept (``screened_best``); ``confirm`` < 2 keeps the screen's pick. Returns the index, the indices
    confirmed and a dict: their confirmation results ``success``, ``score`` (absent without a confirmation) and the
    kept grasp's results over all its worlds, ``kept_success``, ``kept_score``."""
    finalists = screened_order(success, score)[:confirm] if confirm > 1 else np.zeros(0, np.int64)
    if len(finalists) < 2:
        index = screened_best(success, score)
        return index, [], {"kept_success": success[index], "kept_score": score[index]}
    more_success, more_score = run_confirm(finalists)
    every_success = np.hstack([success[finalists], more_success])
    every_score = np.hstack([score[finalists], more_score])
    best = screened_best(every_success, every_score)
    return int(finalists[best]), finalists.tolist(), {"success": more_success, "score": more_score,
                                                      "kept_success": every_success[best],
                                                      "kept_score": every_score[best]}
