"""Import a manipulator file into a pchands USD stage with convex collision geometry."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from pchands_warp.io.convex import convex_collision
from pchands_warp.io.library import load_manipulator
from pchands_warp.io.usd import write_manipulator


def import_manipulator(source, out, root: str | None = None, name: str | None = None, overwrite: bool = False,
                       allow_outside: bool = False) -> Path:
    """Load ``source`` (URDF, MJCF or USD), convexify its collision meshes and write a USD stage at ``out``.
    Mesh and include references must stay inside the source's folder unless ``allow_outside``."""
    m = load_manipulator(source, root=root, allow_outside=allow_outside)
    m = replace(m, name=name or m.name, collision_shapes=convex_collision(m))
    return write_manipulator(m, out, overwrite=overwrite)
