"""pchands_warp: batched kinematics, rendering, elasticity and collision kernels for hands and manipulators."""

from pchands_warp import io, render
from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import ManipulatorFileError, OutputError, TrajectoryError
from pchands_warp.io.library import bundled_manipulators, load_manipulator
from pchands_warp.io.usd import read_manipulator, write_manipulator
from pchands_warp.kinematics.fk import FKResult, fk, fk_many, jacobian
from pchands_warp.model.manipulator import Manipulator

__all__ = ["io", "render", "FKResult", "Manipulator", "ManipulatorFileError", "OutputError", "TrajectoryError",
           "bundled_manipulators", "fk", "fk_many", "jacobian", "load_manipulator", "read_manipulator",
           "resolve_device", "write_manipulator"]
