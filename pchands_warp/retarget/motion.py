"""Hand motion files and the nine-point representation of a hand (Zero-shot dexterity report §0.2).

A motion is an ``.npz`` (no pickles) of one hand over ``T`` frames, world frame, metres::

    keypoints    [T, 21, 3]  MANO / MediaPipe joint order: wrist 0; thumb CMC, MCP, IP, tip 1-4; index MCP, PIP,
                             DIP, tip 5-8; middle 9-12; ring 13-16; little 17-20
      or
    anchors      [T, 22, 3]  the PCHands anchor schema (``model/anchors.py``); needs ``wrist_pose`` (the schema has
                             no wrist point)
    fps          []          frames per second (> 0)
    wrist_pose   [T, 7]      optional with keypoints: the pose (position, quaternion x, y, z, w) of the hand's
                             end-effector frame, in the convention of the bundled hands' ``eef_link``
    object       []          optional: an object stage (bundled name or path)
    object_pose  [T, 7]      with ``object``: the pose of its origin (bottom centre) per frame
    hand         []          the hand that made the motion, one string: the bundled manipulator name or the
                             manipulator file (a relative path from the motion file's folder) whose anchors or
                             keypoints the file holds; for a human demonstration the human hand model standing for
                             the demonstrator (``human_hand_right``)

``hand`` is the source hand of retargeting (``human=`` / ``--human`` when the caller gives none): a motion made
from a robot's own anchors retargets onto that robot with its own fingertip clouds and phalanx anchors
(self-retargeting), not through the human hand's maps. Every writer here writes it (``HandMotion.save``, when
the motion's ``hand`` is set; ``tools/make_demonstration.py``). A file without it is read as made by
``human_hand_right``, with a notice naming the file and the field when it is retargeted; an explicit ``human``
that disagrees with it wins, with a notice (``source_hand``).

Without ``wrist_pose`` a keypoint motion's wrist frame is the rigid fit (Kabsch) of the human hand model's wrist
and MCP joints (``human_hand_right`` at rest, in its ``eef_link`` frame) to keypoints 0, 5, 9, 13, 17, which are
rigid in the MANO skeleton. The nine points are the five fingertips and the wrist origin with one point 5 cm along
each wrist axis: the same construction as a manipulator's ``keypoints``, so a robot's FK gives the same nine.
A bad file is refused with one line naming the file and the field (``MotionError``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import FileFormatError
from pchands_warp.core.transforms import quat_from_matrix, quat_to_matrix
from pchands_warp.io.files import save_npz_atomically
from pchands_warp.io.library import stages_dir
from pchands_warp.model.anchors import FINGERTIPS, N_ANCHORS, WRIST_AXIS_LENGTH

N_MANO = 21
MANO_FINGERTIPS = (4, 8, 12, 16, 20)
MANO_PALM = (0, 5, 9, 13, 17)  # wrist and the four finger MCP joints: fixed to the wrist in MANO
PALM_BODIES = ("palm_base_link", "index_base", "middle_base", "ring_base", "little_base")  # their human-hand bodies
DEMONSTRATION = "human_grasp_lift_tomato_soup_can"
HUMAN = "human_hand_right"  # the hand a motion without a 'hand' field is taken to be made by


class MotionError(FileFormatError):
    """A motion file is malformed; the message names the file and the field."""


@dataclass
class HandMotion:
    """One hand over ``T`` frames (world frame): fingertips, wrist pose, and what the file held."""

    fps: float
    fingertips: np.ndarray  # [T, 5, 3] thumb, index, middle, ring, little
    wrist_pose: np.ndarray  # [T, 7] end-effector frame of the hand
    anchors: np.ndarray | None = None  # [T, 22, 3]
    keypoints: np.ndarray | None = None  # [T, 21, 3]
    object: str | None = None
    object_pose: np.ndarray | None = None  # [T, 7]
    source: str = ""
    hand: str | None = None  # the hand that made it (module docstring); None: the file does not say

    def __len__(self) -> int:
        return len(self.fingertips)

    @property
    def time(self) -> np.ndarray:
        """``[T]`` seconds."""
        return np.arange(len(self)) / self.fps

    @property
    def wrist_rotation(self) -> np.ndarray:
        """``[T, 3, 3]``."""
        return quat_to_matrix(self.wrist_pose[:, 3:])

    def to_wrist(self, points: np.ndarray) -> np.ndarray:
        """World points ``[T, P, 3]`` in the wrist frame of each frame."""
        return np.einsum("tji,tpj->tpi", self.wrist_rotation, points - self.wrist_pose[:, None, :3])

    def from_wrist(self, points: np.ndarray) -> np.ndarray:
        """Wrist-frame points ``[T, P, 3]`` in the world."""
        return np.einsum("tij,tpj->tpi", self.wrist_rotation, points) + self.wrist_pose[:, None, :3]

    @property
    def nine_points(self) -> np.ndarray:
        """``[T, 9, 3]`` the report's representation: five fingertips, the wrist origin and its three axis points."""
        axes = np.vstack([np.zeros(3), WRIST_AXIS_LENGTH * np.eye(3)])
        return np.concatenate([self.fingertips, self.from_wrist(np.broadcast_to(axes, (len(self), 4, 3)))], axis=1)

    def save(self, path, overwrite: bool = False) -> Path:
        from pchands_warp.io.files import check_output

        path = check_output(path, ".npz", overwrite=overwrite)
        fields = {"fps": np.array(self.fps), "wrist_pose": self.wrist_pose}
        fields.update({"anchors": self.anchors} if self.anchors is not None else {"keypoints": self.keypoints})
        if self.object is not None:
            fields.update(object=np.array(self.object), object_pose=self.object_pose)
        if self.hand is not None:
            fields.update(hand=np.array(str(self.hand)))
        return save_npz_atomically(path, **fields)


def default_motion_path() -> Path:
    """The bundled demonstration (``tools/make_demonstration.py``)."""
    return stages_dir() / "demonstrations" / f"{DEMONSTRATION}.npz"


def motion_path(name_or_path) -> Path:
    """A motion file, or a bundled demonstration by name."""
    path = Path(name_or_path)
    if path.exists() or path.suffix:
        return path
    bundled = stages_dir() / "demonstrations" / f"{name_or_path}.npz"
    if not bundled.exists():
        names = ", ".join(sorted(p.stem for p in (stages_dir() / "demonstrations").glob("*.npz")))
        raise FileNotFoundError(f"{name_or_path}: no such file, and no bundled demonstration of that name "
                                f"(bundled: {names})")
    return bundled


def _array(where: str, data, name: str, shape: tuple) -> np.ndarray:
    value = np.asarray(data[name])
    if not np.issubdtype(value.dtype, np.number):
        raise MotionError(f"{where}: '{name}' must hold numbers, got {value.dtype}")
    if value.ndim != len(shape) or any(isinstance(s, int) and s != v for s, v in zip(shape, value.shape)):
        want = ", ".join(str(s) for s in shape)
        raise MotionError(f"{where}: '{name}' must have shape [{want}], got {list(value.shape)}")
    value = value.astype(np.float64)
    if not np.all(np.isfinite(value)):
        first = tuple(int(i) for i in np.argwhere(~np.isfinite(value))[0])
        raise MotionError(f"{where}: '{name}' holds NaN or infinite values (first at index {first})")
    return value


def _pose(where: str, data, name: str, frames: int) -> np.ndarray:
    pose = _array(where, data, name, (frames, 7))
    norms = np.linalg.norm(pose[:, 3:], axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        row = int(np.argmax(np.abs(norms - 1.0)))
        raise MotionError(f"{where}: '{name}' quaternions (columns 3:7, x y z w) must have unit norm (row {row} has "
                          f"norm {norms[row]:.4f})")
    pose[:, 3:] /= norms[:, None]
    return pose


def kabsch(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations ``[T, 3, 3]`` and translations ``[T, 3]`` with target ≈ R source + t, least squares per frame;
    ``source [P, 3]`` or ``[T, P, 3]``, ``target [T, P, 3]``."""
    source = np.broadcast_to(source, target.shape)
    cs, ct = source.mean(axis=1, keepdims=True), target.mean(axis=1, keepdims=True)
    u, _, vt = np.linalg.svd(np.einsum("tpi,tpj->tij", target - ct, source - cs))
    d = np.sign(np.linalg.det(u @ vt))
    u[:, :, -1] *= d[:, None]
    r = u @ vt
    return r, ct[:, 0] - np.einsum("tij,tj->ti", r, cs[:, 0])


def _palm_template() -> np.ndarray:
    """The human hand's wrist and MCP joints ``[5, 3]`` at rest, in its end-effector frame."""
    from pchands_warp.io.library import load_manipulator
    from pchands_warp.kinematics.fk import fk

    hand = load_manipulator("human_hand_right")
    body = fk(hand, hand.clipped_zero[None], device="cpu").body_pos[0].astype(np.float64)
    return body[[hand.body_index(b) for b in PALM_BODIES]]


def wrist_from_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """Wrist poses ``[T, 7]`` of MANO keypoints ``[T, 21, 3]`` (module docstring)."""
    r, t = kabsch(_palm_template(), keypoints[:, list(MANO_PALM)])
    return np.concatenate([t, np.stack([quat_from_matrix(x) for x in r])], axis=1)


def load_motion(name_or_path) -> HandMotion:
    """Read and check a motion file (module docstring), or a bundled demonstration by name."""
    path = motion_path(name_or_path)
    where = str(path)
    if not path.is_file():
        raise MotionError(f"{where}: no such motion file")
    try:
        with np.load(path, allow_pickle=False) as data:
            fields = {k: data[k] for k in data.files}
    except Exception as err:  # numpy raises OSError, ValueError, BadZipFile, EOFError on damaged files
        raise MotionError(f"{where}: not a readable .npz ({type(err).__name__}: {err})") from err
    has = [k for k in ("keypoints", "anchors") if k in fields]
    if len(has) != 1:
        raise MotionError(f"{where}: needs exactly one of 'keypoints' [T, 21, 3] and 'anchors' [T, 22, 3], found "
                          f"{has or 'neither'}")
    if "fps" not in fields:
        raise MotionError(f"{where}: missing field 'fps' (frames per second)")
    fps = np.asarray(fields["fps"])
    if fps.shape != () or not np.issubdtype(fps.dtype, np.number) or not (np.isfinite(fps) and fps > 0):
        raise MotionError(f"{where}: 'fps' must be one positive number, got {fps.tolist()}")
    points = _array(where, fields, has[0], ("T", N_MANO if has[0] == "keypoints" else N_ANCHORS, 3))
    frames = len(points)
    if frames < 2:
        raise MotionError(f"{where}: '{has[0]}' needs at least 2 frames, got {frames}")
    if "wrist_pose" in fields:
        wrist = _pose(where, fields, "wrist_pose", frames)
    elif has[0] == "anchors":
        raise MotionError(f"{where}: 'anchors' need 'wrist_pose' [T, 7] (the anchor schema has no wrist point)")
    else:
        wrist = wrist_from_keypoints(points)
    obj = pose = None
    if ("object" in fields) != ("object_pose" in fields):
        raise MotionError(f"{where}: 'object' and 'object_pose' come together (found only "
                          f"'{'object' if 'object' in fields else 'object_pose'}')")
    if "object" in fields:
        name = fields["object"]
        if name.shape != () or name.dtype.kind != "U" or not str(name):
            raise MotionError(f"{where}: 'object' must be one string (an object stage name or path)")
        obj, pose = str(name), _pose(where, fields, "object_pose", frames)
    hand = None
    if "hand" in fields:
        value = fields["hand"]
        if value.shape != () or value.dtype.kind != "U" or not str(value).strip():
            raise MotionError(f"{where}: 'hand' must be one string (the manipulator name or file that made the "
                              "motion)")
        hand = str(value)
        beside = path.parent / hand
        if not Path(hand).is_absolute() and beside.is_file():  # a manipulator file next to the motion
            hand = str(beside)
    tips = points[:, list(MANO_FINGERTIPS if has[0] == "keypoints" else FINGERTIPS)]
    return HandMotion(float(fps), tips, wrist, anchors=points if has[0] == "anchors" else None,
                      keypoints=points if has[0] == "keypoints" else None, object=obj, object_pose=pose, source=where,
                      hand=hand)


def _hand_name(hand) -> str:
    """The manipulator name of a hand given as a model, a bundled name or a file (the text itself where it does not
    load: the retargeting that uses it reports why)."""
    from pchands_warp.io.library import as_manipulator

    try:
        return as_manipulator(hand).name
    except (OSError, ValueError):
        return str(hand)


def source_hand(motion: HandMotion, human=None, option: str = "human=") -> tuple[object, str | None]:
    """The hand ``motion`` is retargeted from, and a one-line notice or ``None``: ``human`` when given (a model, a
    bundled name or a file; with a notice where the motion's ``hand`` names another hand), else the motion's
    ``hand``, else ``HUMAN`` with a notice that the file does not say. ``option`` is how the notices name the
    argument (``--human`` on the command line)."""
    where = motion.source or "motion"
    if human is None:
        if motion.hand is not None:
            return motion.hand, None
        return HUMAN, f"{where}: no 'hand' field; taken as made by {HUMAN} (pass {option} to say)"
    if motion.hand is None or getattr(human, "name", human) == motion.hand:  # a model by its name, text as text
        return human, None
    name, made_by = _hand_name(human), _hand_name(motion.hand)
    if name == made_by:
        return human, None
    return human, f"{where}: 'hand' says the motion was made by {made_by}; retargeting from {name} as {option} says"

