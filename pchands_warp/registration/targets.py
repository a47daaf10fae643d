"""Registration targets: a scan as points (with normals where known) and optional landmarks, from a
``trimesh`` mesh or point cloud, an array, or a file (``.ply``/``.obj``/``.stl`` mesh or cloud, ``.npy [N, 3]``
or ``[N, 6]`` with normals); several frames as a folder or a sequence file (one frame path a line)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.model.anchors import N_ANCHORS

MESH_SUFFIXES = (".ply", ".obj", ".stl")
TARGET_SUFFIXES = (*MESH_SUFFIXES, ".npy")
MAX_POINTS = 20_000  # a denser scan is subsampled (uniformly, seeded)


@dataclass(frozen=True)
class Target:
    """``points [P, 3]`` (m), ``normals [P, 3]`` or None, ``landmarks [22, 3]`` (NaN rows: not given) or
    None, and where it came from."""

    points: np.ndarray
    normals: np.ndarray | None = None
    landmarks: np.ndarray | None = None
    source: str = "<array>"


def check_landmarks(landmarks, what: str = "landmarks") -> np.ndarray | None:
    """Landmarks ``[22, 3]`` in the anchor order (NaN rows for landmarks not given), or None."""
    if landmarks is None:
        return None
    values = np.asarray(landmarks, dtype=np.float64)
    if values.shape != (N_ANCHORS, 3):
        raise InputError(f"{what}: expected [{N_ANCHORS}, 3] points in the anchor order (NaN rows for missing "
                         f"ones), got {list(values.shape)}")
    if np.isinf(values).any():
        raise InputError(f"{what}: contains infinite values")
    return values


def as_target(target, landmarks=None, max_points: int = MAX_POINTS, seed: int = 0) -> Target:
    """A ``Target`` from a ``Target``, ``trimesh.Trimesh`` (its vertices and vertex normals), ``trimesh.PointCloud``,
    an array ``[N, 3]`` / ``[N, 6]`` (points and normals) or a file path; at most ``max_points`` points."""
    import trimesh

    if isinstance(target, Target):
        base = target
    elif isinstance(target, (str, Path)):
        base = load_target(target)
    elif isinstance(target, trimesh.Trimesh):
        base = Target(np.asarray(target.vertices, float), np.asarray(target.vertex_normals, float))
    elif isinstance(target, trimesh.PointCloud):
        base = Target(np.asarray(target.vertices, float))
    else:
        values = np.asarray(target, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] not in (3, 6):
            raise InputError(f"expected points [N, 3] or points and normals [N, 6], got {list(values.shape)}",
                             parameter="target")
        base = Target(values[:, :3], values[:, 3:] if values.shape[1] == 6 else None)
    points = base.points
    if not len(points):
        raise InputError(f"{base.source}: the target has no points")
    if not np.all(np.isfinite(points)):
        raise InputError(f"{base.source}: target points contain NaN or infinite values")
    normals = base.normals
    if normals is not None:
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 0, normals / np.maximum(length, 1e-12), 0.0)
    if len(points) > max_points:
        keep = np.sort(np.random.default_rng(seed).choice(len(points), max_points, replace=False))
        points, normals = points[keep], None if normals is None else normals[keep]
    marks = check_landmarks(landmarks if landmarks is not None else base.landmarks)
    return Target(points, normals, marks, base.source)


def load_target(path) -> Target:
    """A scan file as a ``Target`` (module docstring); a mesh gives its vertices and vertex normals."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such target file")
    suffix = path.suffix.lower()
    if suffix not in TARGET_SUFFIXES:
        raise InputError(f"{path}: expected a {', '.join(TARGET_SUFFIXES)} target")
    if suffix == ".npy":
        values = _read_npy(path)
        if values.ndim != 2 or values.shape[1] not in (3, 6):
            raise FileFormatError(f"{path}: expected an array [N, 3] or [N, 6] (points, normals), got "
                                  f"{list(values.shape)}")
        values = values.astype(np.float64)
        return Target(values[:, :3], values[:, 3:] if values.shape[1] == 6 else None, source=str(path))
    try:
        loaded = trimesh.load(path, process=False)
    except Exception as err:  # trimesh raises many kinds on a broken file
        raise FileFormatError(f"{path}: not a readable mesh or point cloud ({err})") from err
    if isinstance(loaded, trimesh.Scene):
        loaded = loaded.to_geometry() if hasattr(loaded, "to_geometry") else loaded.dump(concatenate=True)
    if isinstance(loaded, trimesh.Trimesh) and len(loaded.faces):
        return Target(np.asarray(loaded.vertices, float), np.asarray(loaded.vertex_normals, float), source=str(path))
    normals = None
    attributes = getattr(loaded, "metadata", {}).get("_ply_raw", {}).get("vertex", {}).get("data")
    if attributes is not None and all(k in attributes.dtype.names for k in ("nx", "ny", "nz")):
        normals = np.stack([attributes["nx"], attributes["ny"], attributes["nz"]], 1).astype(np.float64)
    return Target(np.asarray(loaded.vertices, float), normals, source=str(path))


def load_landmarks(path) -> np.ndarray:
    """Landmarks ``[22, 3]`` from an ``.npy`` file (NaN rows for landmarks not given)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such landmarks file")
    if path.suffix.lower() != ".npy":
        raise InputError(f"{path}: expected a .npy array [22, 3] of landmarks")
    return check_landmarks(_read_npy(path), str(path))


def _read_npy(path: Path) -> np.ndarray:
    """The array of a ``.npy`` file; one numpy cannot read (pickled, truncated, not an array) is refused naming it."""
    try:
        values = np.load(path, allow_pickle=False)
    except (ValueError, EOFError) as err:
        raise FileFormatError(f"{path}: not a readable .npy array ({type(err).__name__}: {err})") from err
    if not isinstance(values, np.ndarray):
        values.close()
        raise FileFormatError(f"{path}: expected a .npy array, got an .npz archive")
    return values


def frame_paths(source) -> list[Path]:
    """The frames of a capture: the target files in a folder (sorted by name), or the paths listed in a
    sequence file (``.txt``, one a line, relative to the file)."""
    source = Path(source)
    if source.is_dir():
        frames = sorted(p for p in source.iterdir() if p.is_file() and p.suffix.lower() in TARGET_SUFFIXES
                        and not p.name.endswith(".landmarks.npy"))
    elif source.is_file() and source.suffix.lower() == ".txt":
        lines = [line.strip() for line in source.read_text().splitlines()]
        frames = [(source.parent / line) for line in lines if line and not line.startswith("#")]
        missing = [str(p) for p in frames if not p.is_file()]
        if missing:
            raise FileNotFoundError(f"{source}: lists frames that do not exist: {', '.join(missing[:3])}")
    else:
        raise FileNotFoundError(f"{source}: expected a folder of frames or a .txt sequence file")
    if not frames:
        raise InputError(f"{source}: holds no frames ({', '.join(TARGET_SUFFIXES)})")
    return frames


def frame_landmarks(frame: Path) -> np.ndarray | None:
    """The landmarks beside a frame (``<stem>.landmarks.npy``), if any."""
    path = frame.with_name(frame.stem + ".landmarks.npy")
    return load_landmarks(path) if path.is_file() else None
