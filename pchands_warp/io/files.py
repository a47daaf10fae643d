"""Outputs: one rule for every command, and writes that are whole or not at all.

- ``check_output``: an output has the suffix its format gives, never names an input of the same run, and
  replaces an existing file only with ``overwrite``; a folder in its place is an error.
- ``atomic_path`` / ``atomic_paths``: write to temporaries beside the targets and rename them into place only
  when every one is written (a replaced file keeps its permissions); on failure the temporaries go and the old
  files stay.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import OutputError, OutputExistsError

__all__ = ["OutputError", "atomic_path", "atomic_paths", "check_output", "check_output_dir", "save_all",
           "save_npz_atomically", "write_npz", "write_png"]


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output(path, suffixes: str | tuple[str, ...], inputs: Iterable = (), overwrite: bool = False) -> Path:
    """``path`` as a Path after checking the output rules (module docstring); raises OutputError naming it."""
    path = Path(path)
    suffixes = (suffixes,) if isinstance(suffixes, str) else tuple(suffixes)
    if path.suffix.lower() not in suffixes:
        raise OutputError(f"{path}: expected a {' or '.join(suffixes)} file name")
    for source in inputs:
        if source is not None and (Path(source).resolve() == path.resolve() or _same_file(Path(source), path)):
            raise OutputError(f"{path}: is an input of this run; choose another output name")
    if path.is_dir():
        raise OutputError(f"{path}: is a folder, not a file")
    if path.exists() and not overwrite:
        raise OutputExistsError(path)
    return path


def check_output_dir(path, inputs: Iterable = (), overwrite: bool = False) -> Path:
    """An output folder: it must not hold any input of the run; an existing non-empty folder needs ``overwrite``
    (its files are then replaced one by one, nothing else in it is removed)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{path}: is a file, not a folder")
    for source in inputs:
        if source is not None and Path(source).resolve().is_relative_to(path.resolve()) and path.exists():
            raise OutputError(f"{path}: holds an input of this run ({source}); choose another output folder")
    if path.is_dir() and any(path.iterdir()) and not overwrite:
        raise OutputExistsError(path, "exists and is not empty", "replace its results")
    return path


@contextmanager
def atomic_paths(paths: Iterable) -> Iterator[list[str]]:
    """Temporary paths beside each of ``paths``; when the block succeeds they replace the targets together."""
    paths = [Path(p) for p in paths]
    temps = []
    try:
        for path in paths:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(suffix=path.suffix, prefix=f".{path.stem}.", dir=path.parent)
            os.close(fd)
            temps.append(tmp)
        yield temps
        umask = os.umask(0)
        os.umask(umask)
        for path, tmp in zip(paths, temps):
            mode = stat.S_IMODE(path.stat().st_mode) if path.exists() else 0o666 & ~umask
            os.chmod(tmp, mode)
        for path, tmp in zip(paths, temps):
            os.replace(tmp, path)
    finally:
        for tmp in temps:
            if os.path.exists(tmp):
                os.unlink(tmp)


@contextmanager
def atomic_path(path) -> Iterator[str]:
    """One temporary path beside ``path``, replacing it when the block succeeds (see ``atomic_paths``)."""
    with atomic_paths([path]) as (tmp,):
        yield tmp


def write_npz(file: str, arrays: dict) -> None:
    """Write an .npz to exactly ``file`` (numpy would append '.npz' to a name without it)."""
    with open(file, "wb") as handle:
        np.savez(handle, **arrays)


def save_npz_atomically(path, **arrays) -> Path:
    """Write an .npz whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        write_npz(tmp, arrays)
    return path


def write_stage(stage, file: str) -> None:
    if not stage.GetRootLayer().Export(file):
        raise OSError(f"{file}: USD could not write the stage")


def save_stage_atomically(stage, path) -> Path:
    """Export the root layer of ``stage`` to ``path`` whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        write_stage(stage, tmp)
    return path


def save_text_atomically(path, text: str) -> Path:
    """Write a text file whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    return path


def write_png(fig, file: str, dpi: int = 110) -> None:
    """Save a matplotlib figure as PNG to exactly ``file`` (whatever its suffix)."""
    fig.savefig(file, dpi=dpi, format="png")


def save_png_atomically(fig, path, dpi: int = 110) -> Path:
    """Save a matplotlib figure as PNG whole or not at all."""
    path = Path(path)
    with atomic_path(path) as tmp:
        write_png(fig, tmp, dpi)
    return path


def save_all(writers: dict) -> list[Path]:
    """Several files written together: ``{path: write(tmp_path)}``; all are renamed into place once every one
    is written, or none is."""
    paths = list(writers)
    with ExitStack() as stack:
        temps = stack.enter_context(atomic_paths(paths))
        for path, tmp in zip(paths, temps):
            writers[path](tmp)
    return [Path(p) for p in paths]
