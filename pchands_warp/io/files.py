"""Writing files whole or not at all: USD stages and .npz archives go to a temporary file, then replace."""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

import newton_usd_schemas  # noqa: F401  registers NewtonMimicAPI & co. before any stage is opened
import numpy as np
from pxr import Gf, Tf


def valid_identifier(name: str) -> str:
    """``name`` as a USD prim name."""
    return Tf.MakeValidIdentifier(name)


def gf_quatf(q) -> Gf.Quatf:
    """An (x, y, z, w) quaternion as USD's float quaternion (real part first)."""
    return Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def gf_quatd(q) -> Gf.Quatd:
    """An (x, y, z, w) quaternion as USD's double quaternion (real part first)."""
    return Gf.Quatd(float(q[3]), float(q[0]), float(q[1]), float(q[2]))


def gf_pose_matrix(p, q) -> Gf.Matrix4d:
    """The 4x4 USD matrix of a pose: position ``p [3]``, quaternion ``q [4]`` (x, y, z, w)."""
    m = Gf.Matrix4d(1.0)
    m.SetRotateOnly(gf_quatd(q))
    m.SetTranslateOnly(Gf.Vec3d(*map(float, p)))
    return m


@contextmanager
def atomic_path(path: Path):
    """Yield a temporary path next to ``path``; on success it replaces ``path`` (with the usual file mode)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def save_stage_atomically(stage, path) -> Path:
    """Export the root layer of ``stage`` to ``path`` whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if not stage.GetRootLayer().Export(tmp):
            raise OSError(f"{path}: USD could not write the stage")
    return path


def save_npz_atomically(path, **arrays) -> Path:
    """Write an .npz whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)
    return path


def save_text_atomically(path, text: str) -> Path:
    """Write a text file whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    return path


def save_png_atomically(fig, path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG whole or not at all, and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path
