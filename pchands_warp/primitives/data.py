"""Cleaning demonstrations: finger-joint trajectories per task, participant and segment (Pham et al. (cleaning tasks)
§3.3–3.4).

A data set is a list of segments (one cleaning stroke each) of any length, each with its task, participant and
segment number, sample times (s) and joint angles (rad) under named joints. Files:

- ``.npz`` (packed, no pickles): ``joint_names [d]`` (str), ``task [N]`` (str), ``participant [N]`` (str),
  ``segment [N]`` (int), ``offsets [N + 1]`` (int; segment i is samples ``offsets[i]:offsets[i + 1]``),
  ``time [S]`` (s, increasing within a segment), ``q [S, d]`` (rad).
- ``.csv``: a header ``task,participant,segment,time,<joint name>,…`` and one row per sample; a segment is a run
  of rows with the same task, participant and segment.
- a folder: every ``.npz`` and ``.csv`` in it (sorted by name), with the same joint names.

Every segment needs at least 4 samples, finite values and strictly increasing times; anything else is refused
with one line naming the file and the field. ``resampled(T)`` time-normalises every segment to T phases over
[0, 1] by cubic-spline interpolation (Pham et al. (cleaning tasks) §3.4).

The bundled default (``stages_usd/primitives/cleaning_synthetic.npz``) is synthetic: the paper's recordings are not
public. ``tools/make_cleaning_data.py`` writes it and says how it is made.
"""

from __future__ import annotations

import csv
import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import FileFormatError, InputError
from pchands_warp.io.files import atomic_path
from pchands_warp.io.library import stages_dir

# The thirteen cleaning tasks of Pham et al. (cleaning tasks), Table 2 and §3.2; the first five are its training
# library.
TASKS = {
    "corner_rotational_thumb": "scrubbing a table corner with a rotational motion of the thumb",
    "corner_edge_thumb": "wiping along a table corner's edge with the thumb",
    "obstacle_two_fingers": "cleaning along an obstacle's edge with the index and middle fingers, not above it",
    "obstacle_thumb": "cleaning the same obstacle with the thumb",
    "sunglasses": "cleaning sunglasses with the thumb, index and middle fingers",
    "bowl": "wiping a bowl's rim with the index, middle, ring and little fingers",
    "curved_bottle": "polishing a curved bottle from top to bottom with all fingers",
    "dusting": "sweeping dust from a tabletop with the full hand",
    "table_edge": "wiping a table edge (not a corner) with the index to little fingers",
    "obstacle_one_finger": "wiping along an obstacle's edge with the index finger, not above it",
    "obstacle_full_hand": "wiping along the same obstacle with the whole hand",
    "corner_four_fingers_rotational": "scrubbing a table corner with a rotational motion of four fingers",
    "corner_two_fingers_rotational": "scrubbing a table corner with a rotational motion of the index and middle",
}
LIBRARY = tuple(list(TASKS)[:5])
# Pham et al. (cleaning tasks) §3.4: the 15-DOF set is flexion/extension only (MCP, PIP, DIP of the fingers; CMC,
# MCP, IP of the thumb)
FLEXION_JOINTS = tuple(f"{f}_{j}" for f in ("index", "middle", "ring", "little") for j in ("mcp", "pip", "dip")) + \
    ("thumb_cmc", "thumb_mcp", "thumb_ip")
NPZ_FIELDS = ("joint_names", "task", "participant", "segment", "offsets", "time", "q")
CSV_COLUMNS = ("task", "participant", "segment", "time")
MIN_SAMPLES = 4


class DataError(FileFormatError):
    """A demonstration file is malformed; the message names the file and the field."""


def default_data_path() -> Path:
    return stages_dir() / "primitives" / "cleaning_synthetic.npz"


@dataclass
class CleaningData:
    joint_names: list[str]
    task: list[str]  # [N] per segment
    participant: list[str]  # [N]
    segment: np.ndarray  # [N] int
    time: list[np.ndarray] = field(repr=False)  # N arrays [n_i], seconds
    q: list[np.ndarray] = field(repr=False)  # N arrays [n_i, d], radians
    source: str = ""

    def __len__(self) -> int:
        return len(self.task)

    @property
    def tasks(self) -> list[str]:
        """The tasks in order of first appearance."""
        return list(dict.fromkeys(self.task))

    @property
    def durations(self) -> np.ndarray:
        """``[N]`` seconds per segment."""
        return np.array([t[-1] - t[0] for t in self.time])

    def indices(self, task: str) -> np.ndarray:
        if task not in self.task:
            raise InputError(f"{self.source}: no task '{task}' (it has: {', '.join(self.tasks)})")
        return np.flatnonzero(np.array(self.task) == task)

    def select(self, joints) -> CleaningData:
        """The same segments with only ``joints`` (names), in that order."""
        missing = [j for j in joints if j not in self.joint_names]
        if missing:
            raise InputError(f"{self.source}: no joint(s) {', '.join(missing)} (it has: {', '.join(self.joint_names)})")
        cols = [self.joint_names.index(j) for j in joints]
        return CleaningData(list(joints), self.task, self.participant, self.segment, self.time,
                            [q[:, cols] for q in self.q], self.source)

    def resampled(self, T: int = 100) -> np.ndarray:
        """``[N, T, d]``: every segment interpolated (cubic spline) at T phases evenly over [0, 1].

        Segments sharing one normalised time grid (uniform sampling, same length) are interpolated in one call.
        """
        from scipy.interpolate import CubicSpline

        grids: dict[bytes, list[int]] = {}
        for i, t in enumerate(self.time):
            grids.setdefault(((t - t[0]) / (t[-1] - t[0])).tobytes(), []).append(i)
        out = np.empty((len(self), T, len(self.joint_names)))
        for key, members in grids.items():
            u = np.frombuffer(key)
            out[members] = np.moveaxis(CubicSpline(u, np.stack([self.q[i] for i in members], axis=1), axis=0)(
                np.linspace(0.0, 1.0, T)), 1, 0)
        return out

    def digest(self) -> str:
        """SHA-256 of the contents (joint names, labels, times, angles): which data a model was fitted on."""
        h = hashlib.sha256()
        h.update("\n".join(self.joint_names + self.task + self.participant).encode())
        for a in (self.segment, *self.time, *self.q):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()

    def save(self, path, dtype=np.float32) -> Path:
        """Write the packed ``.npz`` of the module docstring (angles and times as ``dtype``), whole or not at all."""
        path = Path(path)
        offsets = np.concatenate([[0], np.cumsum([len(t) for t in self.time])])
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, joint_names=np.array(self.joint_names), task=np.array(self.task),
                                participant=np.array(self.participant), segment=np.asarray(self.segment, np.int32),
                                offsets=offsets.astype(np.int64), time=np.concatenate(self.time).astype(np.float32),
                                q=np.concatenate(self.q).astype(dtype))
        return path


def load_cleaning_data(path=None) -> CleaningData:
    """Read a ``.npz``, a ``.csv`` or a folder of them (see the module docstring); None reads the bundled set."""
    path = Path(path) if path is not None else default_data_path()
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix in (".npz", ".csv"))
        if not files:
            raise DataError(f"{path}: no .npz or .csv files in this folder")
        parts = [_load_file(p) for p in files]
        first = parts[0]
        for p, part in zip(files[1:], parts[1:]):
            if sorted(part.joint_names) != sorted(first.joint_names):
                raise DataError(f"{p}: joint names {part.joint_names} differ from those of {files[0].name}")
        parts = [part.select(first.joint_names) for part in parts]
        return CleaningData(first.joint_names, sum((p.task for p in parts), []), sum((p.participant for p in parts),
                                                                                     []),
                            np.concatenate([p.segment for p in parts]), sum((p.time for p in parts), []),
                            sum((p.q for p in parts), []), str(path))
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    return _load_file(path)


def _load_file(path: Path) -> CleaningData:
    if path.suffix == ".npz":
        return _load_npz(path)
    if path.suffix == ".csv":
        return _load_csv(path)
    raise DataError(f"{path}: expected a .npz or .csv file, or a folder of them")


def _load_npz(path: Path) -> CleaningData:
    try:
        with np.load(path, allow_pickle=False) as f:
            missing = [k for k in NPZ_FIELDS if k not in f.files]
            if missing:
                raise DataError(f"{path}: missing field(s) {', '.join(missing)} (expected {', '.join(NPZ_FIELDS)})")
            a = {k: f[k] for k in NPZ_FIELDS}
    except (OSError, ValueError) as err:
        if isinstance(err, DataError):
            raise
        raise DataError(f"{path}: not a readable .npz without pickles ({err})") from err
    names = a["joint_names"]
    if names.ndim != 1 or names.dtype.kind != "U" or len(names) == 0:
        raise DataError(f"{path}: field 'joint_names' must be a non-empty 1-D array of strings")
    offsets = a["offsets"]
    if offsets.ndim != 1 or offsets.dtype.kind not in "iu" or len(offsets) < 2:
        raise DataError(f"{path}: field 'offsets' must be a 1-D integer array [N + 1] with N >= 1")
    n = len(offsets) - 1
    for key in ("task", "participant", "segment"):
        if a[key].shape != (n,):
            raise DataError(f"{path}: field '{key}' must have shape [N] = [{n}] (from 'offsets'), "
                            f"got {list(a[key].shape)}")
    q, time = a["q"], a["time"]
    if q.ndim != 2 or q.shape[1] != len(names):
        raise DataError(f"{path}: field 'q' must have shape [S, d] = [S, {len(names)}], got {list(q.shape)}")
    if time.shape != (len(q),):
        raise DataError(f"{path}: field 'time' must have shape [S] = [{len(q)}], got {list(time.shape)}")
    if offsets[0] != 0 or offsets[-1] != len(q) or np.any(np.diff(offsets) < 0):
        raise DataError(f"{path}: field 'offsets' must rise from 0 to S = {len(q)}")
    bounds = list(zip(offsets[:-1], offsets[1:]))
    return _checked(path, [str(x) for x in names], [str(x) for x in a["task"]], [str(x) for x in a["participant"]],
                    a["segment"].astype(np.int64), [time[i:j] for i, j in bounds], [q[i:j] for i, j in bounds])


def _load_csv(path: Path) -> CleaningData:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows or tuple(c.strip() for c in rows[0][:4]) != CSV_COLUMNS or len(rows[0]) < 5:
        raise DataError(f"{path}: header must be {','.join(CSV_COLUMNS)},<joint name>,… (got "
                        f"'{','.join(rows[0]) if rows else ''}')")
    names = [c.strip() for c in rows[0][4:]]
    keys, times, qs = [], [], []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(rows[0]):
            raise DataError(f"{path}: line {line} has {len(row)} fields, the header {len(rows[0])}")
        key = (row[0].strip(), row[1].strip(), row[2].strip())
        try:
            values = [float(v) for v in row[3:]]
        except ValueError:
            raise DataError(f"{path}: line {line}: fields 'time' and the joint angles must be numbers") from None
        if not keys or keys[-1] != key:
            keys.append(key)
            times.append([])
            qs.append([])
        times[-1].append(values[0])
        qs[-1].append(values[1:])
    if not keys:
        raise DataError(f"{path}: no samples after the header")
    try:
        segment = np.array([int(k[2]) for k in keys])
    except ValueError:
        raise DataError(f"{path}: field 'segment' must be an integer") from None
    return _checked(path, names, [k[0] for k in keys], [k[1] for k in keys], segment,
                    [np.array(t) for t in times], [np.array(q) for q in qs])


def _checked(path: Path, names, task, participant, segment, time, q) -> CleaningData:
    if len(set(names)) != len(names):
        raise DataError(f"{path}: field 'joint_names' repeats a name")
    for i, (t, x) in enumerate(zip(time, q)):
        where = f"segment {i} ({task[i]}, {participant[i]}, {segment[i]})"
        if len(t) < MIN_SAMPLES:
            raise DataError(f"{path}: {where} has {len(t)} samples, at least {MIN_SAMPLES} are needed")
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise DataError(f"{path}: field 'time' of {where} must be finite and increase strictly")
        bad = ~np.isfinite(x)
        if bad.any():
            s, j = np.argwhere(bad)[0]
            raise DataError(f"{path}: field 'q' of {where} holds NaN or infinite values (sample {s}, joint {names[j]})")
    return CleaningData(list(names), list(task), list(participant), np.asarray(segment),
                        [np.asarray(t, np.float64) for t in time], [np.asarray(x, np.float64) for x in q], str(path))
