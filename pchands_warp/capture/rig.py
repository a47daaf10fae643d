"""Capture rigs on disk: calibrated images and one camera JSON, for synthetic and real captures alike.

Layout of a rig folder::

    cameras.json        the calibration (below)
    images/<name>.png   one 8-bit RGB image per camera, read as linear RGB in [0, 1]
    masks/<name>.png    optional foreground masks, for evaluation only (reconstruction never reads them)
    clean_plates/<name>.png  optional clean plates: each camera's image of the empty rig (the backdrop alone)
    true_mesh.ply       optional ground-truth surface (synthetic rigs), for the Chamfer distance

``cameras.json``::

    {"format": "pchands_warp.capture_rig/1",
     "bounds": {"lower": [x, y, z], "upper": [x, y, z]},       # the capture volume, metres
     "background": {"center": [x, y, z], "radius": r},         # optional: a backdrop sphere (else at infinity)
     "true_mesh": "true_mesh.ply",                              # optional
     "cameras": [{"name": "cam_00", "image": "images/cam_00.png", "mask": "masks/cam_00.png",
                  "split": "train" | "test", "width": W, "height": H,
                  "K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
                  "world_to_camera": [[r11, r12, r13, tx], …, [0, 0, 0, 1]]}, …]}

Cameras follow ``render.raycast.Camera``: OpenCV axes (x right, y down, z forward), pixel (0, 0) the centre of
the top-left pixel. "test" cameras are held out of the reconstruction and used for its metrics.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pchands_warp.core.errors import FileFormatError
from pchands_warp.render.raycast import Camera

FORMAT = "pchands_warp.capture_rig/1"
CAMERAS_FILE = "cameras.json"
SPLITS = ("train", "test")


@dataclass(frozen=True, eq=False)
class RigView:
    """One calibrated camera of a rig, with the paths of its image (and mask) relative to the rig folder."""

    name: str
    camera: Camera
    image: str
    split: str = "train"
    mask: str | None = None
    clean_plate: str | None = None


@dataclass(frozen=True, eq=False)
class Rig:
    """A rig folder's calibration: views, capture volume ``lower``/``upper`` [3], optional backdrop sphere."""

    folder: Path
    views: tuple[RigView, ...]
    lower: np.ndarray
    upper: np.ndarray
    background_center: np.ndarray | None = None
    background_radius: float | None = None
    true_mesh: str | None = None
    _images: dict = field(default_factory=dict, init=False, repr=False)

    def split(self, name: str) -> list[RigView]:
        return [v for v in self.views if v.split == name]

    def image(self, view: RigView) -> np.ndarray:
        """The view's image ``[H, W, 3]`` float in [0, 1] (read once)."""
        if view.name not in self._images:
            self._images[view.name] = read_image(self.folder / view.image, view.camera, f"camera '{view.name}' image")
        return self._images[view.name]

    def mask(self, view: RigView) -> np.ndarray | None:
        """The view's foreground mask ``[H, W]`` bool, or None where the rig has none."""
        if view.mask is None:
            return None
        return read_image(self.folder / view.mask, view.camera, f"camera '{view.name}' mask")[..., 0] > 0.5

    def clean_plate(self, view: RigView) -> np.ndarray | None:
        """The view's clean plate ``[H, W, 3]`` in [0, 1] (the empty rig from the same camera), or None."""
        if view.clean_plate is None:
            return None
        return read_image(self.folder / view.clean_plate, view.camera, f"camera '{view.name}' clean_plate")

    def true_surface(self):
        """The ground-truth mesh (``trimesh.Trimesh``) or None."""
        if self.true_mesh is None:
            return None
        import trimesh

        path = self.folder / self.true_mesh
        if not path.is_file():
            raise FileNotFoundError(f"{path}: the rig's true_mesh is missing")
        return trimesh.load(path, process=False, force="mesh")


def read_image(path: Path, camera: Camera, what: str) -> np.ndarray:
    from PIL import Image

    if not path.is_file():
        raise FileNotFoundError(f"{path}: {what} is missing")
    with Image.open(path) as img:
        pixels = np.asarray(img.convert("RGB"), dtype=np.float32) / 255.0
    if pixels.shape[:2] != (camera.height, camera.width):
        raise FileFormatError(f"{path}: {what} is {pixels.shape[1]} x {pixels.shape[0]} pixels, the calibration says "
                         f"{camera.width} x {camera.height}")
    return pixels


def write_image(file: str, pixels: np.ndarray) -> None:
    """An RGB ``[H, W, 3]`` (or grey ``[H, W]``) image in [0, 1] as an 8-bit PNG at exactly ``file``."""
    from PIL import Image

    data = np.round(255.0 * np.clip(np.asarray(pixels, dtype=np.float64), 0.0, 1.0)).astype(np.uint8)
    Image.fromarray(data).save(file, format="PNG", optimize=True)


def _vector(where: str, value, n: int = 3) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise FileFormatError(f"{where}: expected {n} numbers, got {value!r}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise FileFormatError(f"{where}: expected {n} finite numbers, got {value!r}")
    return v


def _view(path: Path, k: int, entry) -> RigView:
    where = f"{path}: cameras[{k}]"
    if not isinstance(entry, dict):
        raise FileFormatError(f"{where}: expected an object")
    missing = [key for key in ("name", "image", "width", "height", "K", "world_to_camera") if key not in entry]
    if missing:
        raise FileFormatError(f"{where}: missing {', '.join(missing)}")
    for key in ("mask", "clean_plate"):
        if entry.get(key) is not None and not isinstance(entry[key], str):
            raise FileFormatError(f"{where}.{key}: expected a path relative to the rig folder, got {entry[key]!r}")
    split = entry.get("split", "train")
    if split not in SPLITS:
        raise FileFormatError(f"{where}.split: expected one of {SPLITS}, got {split!r}")
    try:
        camera = Camera(np.asarray(entry["K"], dtype=np.float64), np.asarray(entry["world_to_camera"],
                                                                              dtype=np.float64),
                        int(entry["width"]), int(entry["height"]))
    except (TypeError, ValueError) as err:
        raise FileFormatError(f"{where}: {err}") from err
    return RigView(str(entry["name"]), camera, str(entry["image"]), split, entry.get("mask"), entry.get("clean_plate"))


def load_rig(folder) -> Rig:
    """Read ``folder/cameras.json`` (layout in the module docstring); images are read when first used."""
    folder = Path(folder)
    path = folder / CAMERAS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no camera file (a rig folder holds {CAMERAS_FILE} and images/)")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise FileFormatError(f"{path}: not valid JSON ({err})") from err
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise FileFormatError(f"{path}: expected \"format\": \"{FORMAT}\"")
    bounds = data.get("bounds")
    if not isinstance(bounds, dict):
        raise FileFormatError(f"{path}: bounds: expected {{\"lower\": [x, y, z], \"upper\": [x, y, z]}}")
    lower, upper = _vector(f"{path}: bounds.lower", bounds.get("lower")), _vector(f"{path}: bounds.upper",
                                                                                   bounds.get("upper"))
    if np.any(upper <= lower):
        raise FileFormatError(f"{path}: bounds: upper {upper.tolist()} must exceed lower {lower.tolist()} on every "
                              "axis")
    cameras = data.get("cameras")
    if not isinstance(cameras, list) or not cameras:
        raise FileFormatError(f"{path}: cameras: expected a non-empty list")
    views = tuple(_view(path, k, entry) for k, entry in enumerate(cameras))
    names = [v.name for v in views]
    if len(set(names)) != len(names):
        raise FileFormatError(f"{path}: cameras: names must be unique")
    center = radius = None
    if data.get("background") is not None:
        back = data["background"]
        if not isinstance(back, dict):
            raise FileFormatError(f"{path}: background: expected {{\"center\": [x, y, z], \"radius\": r}}")
        center = _vector(f"{path}: background.center", back.get("center"))
        radius = float(_vector(f"{path}: background.radius", [back.get("radius")], 1)[0])
        far = max(np.linalg.norm(v.camera.center - center) for v in views)
        if radius <= far:
            raise FileFormatError(f"{path}: background.radius {radius:g} m must enclose every camera (the farthest is "
                             f"{far:.3g} m from its centre)")
    return Rig(folder, views, lower, upper, center, radius, data.get("true_mesh"))


def rig_json(views: list[RigView], lower, upper, background_center=None, background_radius=None,
             true_mesh: str | None = None) -> str:
    """The text of ``cameras.json`` for ``views`` (see the module docstring)."""
    data = {"format": FORMAT, "bounds": {"lower": np.asarray(lower).tolist(), "upper": np.asarray(upper).tolist()}}
    if background_radius is not None:
        data["background"] = {"center": np.asarray(background_center).tolist(), "radius": float(background_radius)}
    if true_mesh is not None:
        data["true_mesh"] = true_mesh
    data["cameras"] = [{"name": v.name, "image": v.image, **({"mask": v.mask} if v.mask else {}),
                        **({"clean_plate": v.clean_plate} if v.clean_plate else {}), "split": v.split,
                        "width": v.camera.width, "height": v.camera.height, "K": v.camera.K.tolist(),
                        "world_to_camera": v.camera.world_to_camera.tolist()} for v in views]
    return json.dumps(data, indent=1)
