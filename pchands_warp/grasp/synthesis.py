"""Grasp synthesis: optimise a batch of candidate grasps, rank them by energy, and plan how to reach each.

``synthesize(manipulator, obj)`` starts ``candidates`` grasps from varied approach directions
(``GraspProblem.initial``), runs Adam on the weighted energy (``optim.minimize``; every term logged), evaluates
the terms once more with exact (unbounded) penetration queries, and ranks the candidates: those whose approach is
clear first, then by total energy. For each it also plans the execution the tasks use:

- the approach direction in the world (the hand's approach axis rotated by the grasp),
- a pre-grasp configuration: the optimised one opened towards the open hand by the first fraction of
  ``PREGRASP_OPENINGS`` whose hull stays out of the object and the table at the grasp pose and along the last
  ``APPROACH_DISTANCE`` of the approach. A gripper opens as wide as it can (its jaws close together whatever the
  opening); a hand opens as little as it can, so that its fingers and thumb, which travel different distances,
  reach the object together rather than the first finger pushing it away from the thumb,
- a squeeze configuration: past the optimised one by ``SQUEEZE`` of the open-to-closed range, so the fingers
  press on the object when the position drives close towards it. A gripper's jaws are driven fully closed (its
  grip is then its drive's gain times the jaw travel left, about twice that of half the range: a heavy bottle no
  longer slides out of the Franka gripper); a hand's fingers go half the range past, which presses every phalanx
  without folding the fingertips round.

``GraspSet.save`` writes ``grasps.npz`` (fields in ``GraspSet``'s docstring).
"""

from __future__ import annotations

import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.core.limits import check_grasp_candidates
from pchands_warp.grasp.options import SynthesisOptions
from pchands_warp.grasp.problem import TERMS, GraspParameters, GraspProblem, JointSpace, Weights
from pchands_warp.grasp.scripted import grasps_as_hand
from pchands_warp.grasp.target import GraspObject
from pchands_warp.io.files import save_npz_atomically
from pchands_warp.io.library import as_manipulator
from pchands_warp.optim import minimize, rotation_from_6d

LEARNING_RATE = 0.02
# fractions of the way from the optimised towards the open hand, in order of preference (module docstring)
PREGRASP_OPENINGS = {"gripper": (1.0, 0.75, 0.5, 0.3), "hand": (0.3, 0.5, 0.75, 1.0)}
APPROACH_DISTANCE = 0.08  # m: the hand moves onto the grasp along its approach direction over this distance
SQUEEZE = {"gripper": 1.0, "hand": 0.5}  # fraction of the open-to-closed range past the optimised configuration
CLEAR_TOLERANCE = 1e-6  # m^2: summed squared penetration below which a pose counts as clear


@dataclass
class GraspSet:
    """Candidate grasps of one manipulator on one object, best first (``grasps.npz`` holds these fields).

    poses [N, 7]             root-body world pose (position m, quaternion x, y, z, w); the object stands with its
                             bottom centre at the origin, the table top at z = 0
    q [N, dof]               optimised joint configuration (``joint_names`` order)
    q_pregrasp [N, dof]      configuration the hand approaches with
    q_squeeze [N, dof]       configuration the fingers are driven to (past ``q``)
    approach [N, 3]          world direction the hand moves along onto the grasp
    approach_clear [N]       bool: the approach at ``q_pregrasp`` stays out of the object and the table
    total [N]                weighted energy; energy_<term> [N] each term unweighted (``TERMS``)
    rank [N]                 0 = best (the arrays are sorted by it); candidate [N]: index in the optimised batch
    weights [terms]          the term weights; history_<term> [logs] batch-mean per logged step
    """

    manipulator: str
    object: str
    space: str
    poses: np.ndarray
    q: np.ndarray
    q_pregrasp: np.ndarray
    q_squeeze: np.ndarray
    approach: np.ndarray
    approach_clear: np.ndarray
    total: np.ndarray
    energies: dict[str, np.ndarray]
    candidate: np.ndarray
    weights: dict[str, float]
    history: dict[str, list[float]] = field(default_factory=dict)
    seconds: float = 0.0
    joint_names: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.total)

    @property
    def rank(self) -> np.ndarray:
        return np.arange(len(self))

    def best(self, k: int = 1) -> GraspSet:
        """The first ``k`` grasps."""
        pick = slice(0, k)
        return GraspSet(self.manipulator, self.object, self.space, self.poses[pick], self.q[pick],
                        self.q_pregrasp[pick], self.q_squeeze[pick], self.approach[pick], self.approach_clear[pick],
                        self.total[pick], {n: e[pick] for n, e in self.energies.items()}, self.candidate[pick],
                        self.weights, self.history, self.seconds, self.joint_names)

    def save(self, path):
        """``grasps.npz`` (fields in the class docstring), written whole or not at all."""
        arrays = {"manipulator": np.array(self.manipulator), "object": np.array(self.object),
                  "space": np.array(self.space), "joint_names": np.array(self.joint_names), "poses": self.poses,
                  "q": self.q, "q_pregrasp": self.q_pregrasp, "q_squeeze": self.q_squeeze, "approach": self.approach,
                  "approach_clear": self.approach_clear, "total": self.total, "rank": self.rank,
                  "candidate": self.candidate, "terms": np.array(TERMS),
                  "weights": np.array([self.weights[t] for t in TERMS]), "seconds": np.array(self.seconds)}
        arrays.update({f"energy_{t}": self.energies[t] for t in TERMS})
        arrays.update({f"history_{k}": np.asarray(v) for k, v in self.history.items()})
        return save_npz_atomically(path, **arrays)

    @classmethod
    def load(cls, path) -> GraspSet:
        """Read a ``grasps.npz`` written by ``save``."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such grasps file")
        try:
            data = np.load(path, allow_pickle=False)
        except (ValueError, EOFError, zipfile.BadZipFile) as err:
            raise FileFormatError(f"{path}: not a readable .npz ({type(err).__name__}: {err})") from err
        if isinstance(data, np.ndarray):
            raise FileFormatError(f"{path}: expected an .npz archive of grasps, got a .npy array")
        with data:
            missing = [f for f in ("poses", "q", "q_pregrasp", "q_squeeze", "approach", "total", "terms")
                       if f not in data.files]
            if missing:
                raise FileFormatError(f"{path}: not a grasps file (missing {', '.join(missing)})")
            terms = [str(t) for t in data["terms"]]
            return cls(str(data["manipulator"]), str(data["object"]), str(data["space"]), data["poses"], data["q"],
                       data["q_pregrasp"], data["q_squeeze"], data["approach"], data["approach_clear"],
                       data["total"], {t: data[f"energy_{t}"] for t in terms}, data["candidate"],
                       dict(zip(terms, data["weights"].tolist())),
                       {k[len("history_"):]: data[k].tolist() for k in data.files if k.startswith("history_")},
                       float(data["seconds"]), tuple(str(n) for n in data["joint_names"]))


def _schedule(steps: int):
    """Cosine decay of the learning rate to a tenth."""
    return lambda step: 0.1 + 0.9 * 0.5 * (1.0 + np.cos(np.pi * step / max(steps, 1)))


def synthesize(manipulator, obj, candidates: int = SynthesisOptions.candidates, steps: int = SynthesisOptions.steps,
               lr: float = LEARNING_RATE, seed: int = SynthesisOptions.seed, device: str = "cpu", space=None,
               weights: Weights | None = None, penetration_mode: str = "hinge", progress: bool = False,
               cuda_graph: bool | None = None) -> GraspSet:
    """Optimise ``candidates`` grasps of ``manipulator`` (a ``Manipulator`` or a name) on ``obj`` (a bundled
    object name or an object-stage path) and rank them (module docstring). ``space`` is a ``JointSpace``
    (default) or a ``SynergySpace`` over the same manipulator. ``cuda_graph`` replays one captured Adam step
    (``optim.minimize``); by default it does on CUDA in joint space (the synergy space re-linearises between
    steps, which a replayed graph cannot)."""
    if candidates < 1 or steps < 0:
        raise InputError(f"candidates must be >= 1 and steps >= 0, got {candidates} and {steps}")
    m = as_manipulator(manipulator)
    start = time.perf_counter()
    problem = GraspProblem(m, GraspObject(obj, device), space or JointSpace(m, device), weights or Weights(),
                           penetration_mode)
    check_grasp_candidates(candidates, problem.n_hull, device, "candidates", "candidates")
    params = problem.initial(candidates, seed)
    joint = isinstance(problem.space, JointSpace)
    if cuda_graph is None:
        cuda_graph = joint and device.startswith("cuda")
    result = minimize(problem.objective(), params, steps=steps, lr=lr, log_every=max(steps // 20, 1),
                      lr_schedule=_schedule(steps), cuda_graph=cuda_graph,
                      callback=None if joint else lambda step, p: problem.space.refresh(p), progress=progress)
    return rank(problem, result.params, result.history, time.perf_counter() - start)


def rank(problem: GraspProblem, params: GraspParameters, history: dict, seconds: float) -> GraspSet:
    """Exact energies, execution plans and the ranking of optimised ``params`` (see the module docstring)."""
    m = problem.manipulator
    with torch.no_grad():
        q = problem.space.configuration(params).cpu().double().numpy()
    q = np.clip(q, m.lower, m.upper)
    poses = problem.poses(params)
    exact_problem = problem.exact()
    exact = _energies_at(exact_problem, poses, q)
    total = sum(problem.weights.as_dict()[t] * exact[t] for t in TERMS)
    approach_local, _, _, q_open, q_closed = problem.approach_frame()
    approach = _rotation_matrices(params) @ approach_local
    kind = "hand" if grasps_as_hand(m) else "gripper"
    q_pre, clear = _pregrasp(problem.in_joint_space(), poses, q, q_open, approach, PREGRASP_OPENINGS[kind])
    q_squeeze = np.clip(q + SQUEEZE[kind] * (q_closed - q_open), m.lower, m.upper)
    order = np.lexsort((total, ~clear))
    return GraspSet(m.name, problem.target.name, problem.space.name, poses[order], q[order], q_pre[order],
                    q_squeeze[order], approach[order], clear[order], total[order],
                    {t: exact[t][order] for t in TERMS}, order, problem.weights.as_dict(), history, seconds,
                    m.joint_names)


def _rotation_matrices(params: GraspParameters) -> np.ndarray:
    with torch.no_grad():
        return rotation_from_6d(params.rotation).cpu().double().numpy()


def _energies_at(exact: GraspProblem, poses: np.ndarray, q: np.ndarray) -> dict[str, np.ndarray]:
    with torch.no_grad():
        return {t: e.cpu().double().numpy() for t, e in exact.energies(exact.leaves_at(poses, q)).items()}


def _pregrasp(joint: GraspProblem, poses: np.ndarray, q: np.ndarray, q_open: np.ndarray, approach: np.ndarray,
              openings) -> tuple[np.ndarray, np.ndarray]:
    """Per grasp the first pre-grasp configuration of ``openings`` (fractions towards ``q_open``) whose hull is
    clear of the object and the table at the grasp and along the approach; (q_pregrasp [N, dof], clear [N])."""
    chosen, clear = q.copy(), np.zeros(len(q), dtype=bool)
    for fraction in reversed(openings):  # the least preferred first, so the first clear one wins
        q_try = q + fraction * (q_open - q)
        ok = np.ones(len(q), dtype=bool)
        for offset in (0.0, 0.5 * APPROACH_DISTANCE, APPROACH_DISTANCE):
            shifted = poses.copy()
            shifted[:, :3] -= offset * approach
            e = _energies_at(joint, shifted, q_try)
            ok &= e["penetration"] + e["table"] < CLEAR_TOLERANCE
        chosen[ok] = q_try[ok]
        clear |= ok
    return chosen, clear
