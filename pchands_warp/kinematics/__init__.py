"""Batched forward kinematics, point sets, Jacobians and inverse kinematics of manipulators."""

from pchands_warp.kinematics.fk import FKResult, fk, fk_many, jacobian, points_and_jacobian
from pchands_warp.kinematics.ik import IKResult, solve_anchors, solve_points
from pchands_warp.kinematics.model import PointSet

__all__ = ["FKResult", "IKResult", "PointSet", "fk", "fk_many", "jacobian", "points_and_jacobian", "solve_anchors",
           "solve_points"]
