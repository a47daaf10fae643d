"""Grasps in a synergy model's latent space (Puang et al. 2025, PCHands synergy space): parameters s instead of joint
angles.

s decodes to anchors differentiably (inverse PCA, the CVAE decoder, the manipulator's aligned frame undone), and
the anchors to joint angles through one damped-least-squares IK step linearised at the current IK solution q_c:

    q(s) = q_c + (J^T W J + lambda^2 I)^-1 J^T W (a(s) - x(q_c)),

with J the anchor Jacobian at q_c and W the anchor weights of Puang et al. 2025 (``ANCHOR_WEIGHTS``), the same system
``kinematics.ik`` iterates. Its value is the next IK iterate and its derivative dq/ds is that of the IK solution
to first order, so every term, the hull ones included, sees the configuration the hand can reach and passes its
gradient to s. After each optimiser step ``refresh`` moves q_c to the new iterate (within the limits), so the IK
converges along with the optimisation, one iteration per step.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING

import numpy as np
import torch

from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_to_matrix
from pchands_warp.grasp.options import SynthesisOptions
from pchands_warp.kinematics.fk import points_and_jacobian
from pchands_warp.kinematics.ik import solve_anchors
from pchands_warp.model.anchors import ANCHOR_WEIGHTS
from pchands_warp.model.manipulator import Manipulator

if TYPE_CHECKING:
    from pchands_warp.grasp.problem import GraspParameters

DAMPING = 0.01  # lambda of the damped least squares (as kinematics.ik)


class SynergySpace:
    """The first ``k`` synergies of ``model`` for manipulator ``m`` as parameters ``s [B, k]``
    (``GraspParameters.coordinates``)."""

    name = "synergy"

    def __init__(self, model, manipulator, k: int = SynthesisOptions.synergies, device: str | None = None):
        device = resolve_device(device)
        self.model, self.index = model, model.index(manipulator)
        self.manipulator: Manipulator = model.manipulators[self.index]
        if not 1 <= k <= model.pca_components.shape[0]:
            raise InputError(f"expected 1 … {model.pca_components.shape[0]} synergies, got {k}", parameter="k")
        self.k, self.device = k, device
        self._net = copy.deepcopy(model.net).to(device)  # the model's own stays where it is
        f32 = lambda x: torch.tensor(np.asarray(x), dtype=torch.float32, device=device)  # noqa: E731
        frame = model.frames[self.index]
        self._mean, self._basis = f32(model.pca_mean[self.index]), f32(model.pca_components[:k])
        self._norm_mean, self._norm_std = f32(model.norm_mean), f32(model.norm_std)
        self._rotation, self._translation = f32(quat_to_matrix(frame.quat)), f32(frame.trans)
        self._weights = np.repeat(ANCHOR_WEIGHTS, 3)
        self._q_c = None  # [B, dof] numpy: the current IK solution
        self._linear = None  # (x_c [B, 66], gain [B, dof, 66]) torch

    def anchors(self, s: torch.Tensor) -> torch.Tensor:
        """Root-frame anchors ``[B, 22, 3]`` decoded from ``s [B, k]`` (differentiable)."""
        model = self.model
        z = self._mean + s @ self._basis
        one_hot = torch.nn.functional.one_hot(torch.full((len(s),), self.index, dtype=torch.int64, device=s.device),
                                              len(model.names)).to(s.dtype)
        x = self._net.decode(z, one_hot).view(len(s), 22, 3) * self._norm_std + self._norm_mean
        return (x - self._translation) @ self._rotation  # R^T (p' - t), row vectors

    def leaf(self, q: np.ndarray) -> torch.Tensor:
        """Synergies of configurations ``q [B, dof]`` (encoded), the IK solution started at their decoding."""
        s = self.model.encode(self.manipulator, np.asarray(q, np.float64), self.k)
        leaf = torch.tensor(s, dtype=torch.float32, device=self.device).requires_grad_(True)
        with torch.no_grad():
            targets = self.anchors(leaf).cpu().double().numpy()
        self._set_linearisation(solve_anchors(self.manipulator, targets, ANCHOR_WEIGHTS, q0=q).q)
        return leaf

    def _set_linearisation(self, q_c: np.ndarray) -> None:
        m = self.manipulator
        self._q_c = np.clip(q_c, m.lower, m.upper)
        x, jac = points_and_jacobian(m, self._q_c.astype(np.float32), "anchors", device="cpu")
        b = len(q_c)
        jac = jac.astype(np.float64).reshape(b, 66, m.dof)
        jtw = np.transpose(jac, (0, 2, 1)) * self._weights
        gain = np.linalg.solve(jtw @ jac + DAMPING ** 2 * np.eye(m.dof), jtw)
        t = lambda a: torch.tensor(a, dtype=torch.float32, device=self.device)  # noqa: E731
        self._linear = (t(x.reshape(b, 66)), t(gain), t(self._q_c))

    def configuration(self, params: GraspParameters) -> torch.Tensor:
        """q(s) ``[B, dof]``: the IK step of the module docstring (differentiable w.r.t. s)."""
        s = params.coordinates
        if self._linear is None or self._linear[0].shape[0] != len(s):
            with torch.no_grad():
                targets = self.anchors(s).cpu().double().numpy()
            self._set_linearisation(solve_anchors(self.manipulator, targets, ANCHOR_WEIGHTS).q)
        x_c, gain, q_c = self._linear
        error = self.anchors(s).reshape(len(s), 66) - x_c
        return q_c + torch.einsum("bdk,bk->bd", gain, error)

    def refresh(self, params: GraspParameters) -> None:
        """Re-linearise at the new IK iterate (after an optimiser step)."""
        with torch.no_grad():
            q = self.configuration(params).cpu().double().numpy()
        self._set_linearisation(q)
