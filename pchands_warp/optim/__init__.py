"""Composition of kernel-backed terms into optimisation problems over torch parameters."""

from pchands_warp.optim.objective import Objective, Result, minimize, tensors
from pchands_warp.optim.pose import PosedManipulator, rotation_from_6d, rotation_to_6d
from pchands_warp.optim.terms import below_plane, joint_limits, limit_hinge, mesh_penalty, weighted_squared_distance

__all__ = ["Objective", "PosedManipulator", "Result", "below_plane", "joint_limits", "limit_hinge", "mesh_penalty",
           "minimize", "rotation_from_6d", "rotation_to_6d", "tensors", "weighted_squared_distance"]
