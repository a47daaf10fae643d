"""pchands_warp: batched kinematics, rendering, elasticity and collision kernels for hands and manipulators,
and the systems built on them.

The layers, top to bottom; each imports only those below it (``make test`` checks it with import-linter)::

    cli                              the pchands command: flags, messages, exit codes
    profiling                        pchands profile: kernels and systems against baselines in the same run
    capture | retarget | primitives  multi-view capture; retargeting + refinement; PCA + ProMP primitives
    tasks                            lift, relocate, wipe, their typed results, the success matrix
    grasp | registration             grasp synthesis, choosing a grasp in simulation; template registration
    synergy                          PCHands synergies (CVAE + PCA)
    sim                              USD scenes, Newton simulation, trajectories, records
    optim                            objectives, minimisation, posed manipulators
    render | physics                 transmittance, ray casting | elasticity, collision, contact
    io                               URDF, MJCF, USD, objects, atomic writes, the bundled library
    kinematics                       FK, Jacobians, IK
    model                            Manipulator, the anchor schema, the human hand
    core                             devices, arrays, errors, transforms, limits, the Warp/torch bridge
    kernels                          every Warp kernel (the folder kernels/, installed as pchands_warp.kernels)
"""

from pchands_warp import io, render
from pchands_warp.core.device import resolve_device
from pchands_warp.core.errors import InputError, ManipulatorFileError, OutputError, TrajectoryError
from pchands_warp.io.library import bundled_manipulators, load_manipulator
from pchands_warp.io.usd import read_manipulator, write_manipulator
from pchands_warp.kinematics.fk import FKResult, fk, fk_many, jacobian
from pchands_warp.model.manipulator import Manipulator

__all__ = ["io", "render", "FKResult", "InputError", "Manipulator", "ManipulatorFileError", "OutputError",
           "TrajectoryError", "bundled_manipulators", "fk", "fk_many", "jacobian", "load_manipulator",
           "read_manipulator", "resolve_device", "write_manipulator"]
