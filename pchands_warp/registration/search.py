"""Where a registration starts (the coarse-to-fine fit of Shen et al. 2026 needs a start in the right basin): rigid
pre-alignments of the template posed at several closures, and finger-by-finger restarts of the best one."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from pchands_warp.registration.align import rigid_alignment
from pchands_warp.registration.parameters import PoseParameters
from pchands_warp.registration.targets import Target
from pchands_warp.registration.template import Template

START_CLOSURES = (0.0, 0.15, 0.3, 0.45)  # fractions of each joint's range from rest towards its upper limit


def start_configurations(template: Template) -> np.ndarray:
    """Joint configurations ``[C, dof]`` the rigid pre-alignment tries: the rest configuration and every joint
    closed by each of ``START_CLOSURES`` of its range towards its upper limit (a scan of a closed hand does not
    fit the open template's shape, so its ICP ends far off)."""
    m = template.manipulator
    return np.stack([np.clip(template.rest_q + c * (m.upper - template.rest_q), m.lower, m.upper)
                     for c in START_CLOSURES])


def dof_chains(m) -> list[np.ndarray]:
    """The joints of each unbranched chain of moving frames (a finger), as arrays of dof indices."""
    moving = np.zeros(m.n_frames, bool)
    for f in m.dof_frame:  # a frame moves if a joint at or below it does
        f = int(f)
        while f >= 0 and not moving[f]:
            moving[f], f = True, int(m.frame_parent[f])
    parents = m.frame_parent[moving & (m.frame_parent >= 0)]
    branches = np.bincount(parents, minlength=m.n_frames)
    chains: dict[int, list[int]] = {}
    for j, f in enumerate(m.dof_frame):
        f = int(f)
        while m.frame_parent[f] >= 0 and branches[m.frame_parent[f]] == 1:
            f = int(m.frame_parent[f])
        chains.setdefault(f, []).append(j)
    return [np.array(dofs) for dofs in chains.values()]


def initial_poses(template: Template, target: Target) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Candidate starts ``(position, rotation, q)``, best first: the rigid alignments (``align``) of the
    template posed at each of ``start_configurations``, ranked by their residual."""
    found = []
    for q in start_configurations(template):
        surface, faces = template.surface(q)
        anchors = template.anchors(q)[0] if template.manipulator.has_anchors else None
        alignments = rigid_alignment(surface, faces, target.points, target.normals, anchors, target.landmarks)
        found += [(score, matrix[:3, 3].copy(), matrix[:3, :3].copy(), q) for matrix, score in alignments]
    return [start[1:] for start in sorted(found, key=lambda start: start[0])]


def restart_chains(template: Template, params: PoseParameters, fit: Callable[[PoseParameters], PoseParameters],
                   energy: Callable[[PoseParameters], np.ndarray]) -> PoseParameters:
    """Each finger (``dof_chains``) in turn restarted from all of ``start_configurations`` at once, with the
    other joints and the base pose unchanged: one batch of candidates, refitted together by ``fit(batch)`` (its
    leaves in place; it returns the parameters it fitted); the candidate of lowest ``energy`` (one value per
    candidate) is kept where it ends lower than the current fit. A finger can settle onto its neighbour's points, a
    basin the whole-hand starts do not leave. ``params`` holds leaf tensors ``[1, ...]``: ``q [1, dof]``, base
    position and rotation (``PoseParameters``)."""
    current, starts = float(energy(params)[0]), start_configurations(template)
    for chain in dof_chains(template.manipulator):
        batch = params.repeated(len(starts))
        with torch.no_grad():
            batch.q[:, chain] = torch.as_tensor(starts[:, chain], dtype=batch.q.dtype, device=batch.q.device)
        batch = fit(batch)
        values = energy(batch)
        best = int(np.argmin(values))
        if values[best] < current:
            params = batch.candidate(best)
            current = float(values[best])
    return params
