"""Finding and loading manipulators: files by extension, bundled stages by name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from pchands_warp.core.errors import InputError
from pchands_warp.io.mjcf import load_mjcf
from pchands_warp.io.urdf import load_urdf
from pchands_warp.io.usd import read_manipulator
from pchands_warp.model.manipulator import Manipulator

LOADERS = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf", ".usd": "usd", ".usda": "usd", ".usdc": "usd"}


def stages_dir() -> Path:
    return Path(str(resources.files("pchands_warp.stages_usd")))


def recorded_path(path) -> str:
    """``path`` as a file that records its inputs should hold it: ``stages_usd/<rest>`` for a bundled file (the
    same on every machine and install), any other path as given."""
    try:
        return f"stages_usd/{Path(path).resolve().relative_to(stages_dir().resolve()).as_posix()}"
    except ValueError:
        return str(path)


def bundled_names(folder: str, suffix: str = ".usda") -> list[str]:
    """Names of the files bundled under ``stages_usd/<folder>`` (stages, or files of ``suffix``)."""
    return sorted(p.stem for p in (stages_dir() / folder).glob(f"*{suffix}"))


def bundled_or_path(name_or_path, folder: str, what: str, suffix: str = ".usda") -> Path:
    """``name_or_path`` if that file exists, else the bundled file ``stages_usd/<folder>/<name><suffix>``."""
    path = Path(name_or_path)
    if path.exists():
        return path
    bundled = stages_dir() / folder / f"{name_or_path}{suffix}"
    if path.suffix or not bundled.exists():
        raise FileNotFoundError(f"{name_or_path}: no such file, and no bundled {what} of that name "
                                f"(bundled: {', '.join(bundled_names(folder, suffix)) or 'none'})")
    return bundled


def bundled_manipulators() -> list[str]:
    """Names of the manipulators bundled under ``stages_usd/manipulators``."""
    return bundled_names("manipulators")


def load_manipulator(path_or_name, root: str | None = None, allow_outside: bool = False) -> Manipulator:
    """Load a URDF, MJCF (``.xml``) or pchands USD stage, or a bundled manipulator by name.

    ``root`` keeps only the subtree below that link or body (e.g. ``"eef_link"`` drops a floating base). Files a
    URDF or MJCF model refers to (meshes, includes) are read from the model's folder only, unless
    ``allow_outside``.
    """
    path = bundled_or_path(path_or_name, "manipulators", "manipulator")
    kind = LOADERS.get(path.suffix.lower())
    if kind is None:
        raise InputError(f"{path}: unknown manipulator format '{path.suffix}' (expected one of {sorted(LOADERS)})")
    if kind == "urdf":
        return load_urdf(path, root=root, allow_outside=allow_outside)
    if kind == "mjcf":
        return load_mjcf(path, root=root, allow_outside=allow_outside)
    return read_manipulator(path, root=root)


def as_manipulator(manipulator) -> Manipulator:
    """A ``Manipulator`` as it is, or one loaded from a bundled name or file (the one place a name is resolved)."""
    return manipulator if isinstance(manipulator, Manipulator) else load_manipulator(manipulator)
