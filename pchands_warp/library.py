"""Finding and loading manipulators: files by extension, bundled stages by name."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from .manipulator import Manipulator

LOADERS = {".urdf": "urdf", ".xml": "mjcf", ".mjcf": "mjcf", ".usd": "usd", ".usda": "usd", ".usdc": "usd"}


def stages_dir() -> Path:
    return Path(str(resources.files("pchands_warp.stages_usd")))


def bundled_manipulators() -> list[str]:
    """Names of the manipulators bundled under ``stages_usd/manipulators``."""
    return sorted(p.stem for p in (stages_dir() / "manipulators").glob("*.usda"))


def load_manipulator(path_or_name, root: str | None = None) -> Manipulator:
    """Load a URDF, MJCF (``.xml``) or pchands USD stage, or a bundled manipulator by name.

    ``root`` keeps only the subtree below that link or body (e.g. ``"eef_link"`` drops a floating base).
    """
    path = Path(path_or_name)
    if not path.exists():
        bundled = stages_dir() / "manipulators" / f"{path_or_name}.usda"
        if path.suffix or not bundled.exists():
            raise FileNotFoundError(f"{path_or_name}: no such file, and no bundled manipulator of that name "
                                    f"(bundled: {', '.join(bundled_manipulators())})")
        path = bundled
    kind = LOADERS.get(path.suffix.lower())
    if kind is None:
        raise ValueError(f"{path}: unknown manipulator format '{path.suffix}' (expected one of {sorted(LOADERS)})")
    if kind == "urdf":
        from .io_urdf import load_urdf

        return load_urdf(path, root=root)
    if kind == "mjcf":
        from .io_mjcf import load_mjcf

        return load_mjcf(path, root=root)
    from .io_usd import read_manipulator

    return read_manipulator(path, root=root)
