"""pchands_warp: batched kinematics, rendering, elasticity and collision kernels for hands and manipulators."""

from . import render
from .device import resolve_device
from .kinematics import FKResult, fk, fk_many, jacobian
from .library import bundled_manipulators, load_manipulator
from .manipulator import Manipulator

__all__ = ["render", "FKResult", "Manipulator", "bundled_manipulators", "fk", "fk_many", "jacobian", "load_manipulator", "resolve_device"]
