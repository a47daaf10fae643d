"""Pictures of posed manipulators: their collision shapes ray-cast and shaded (``render.raycast``), each link
coloured by the finger it belongs to, anchors projected as dots, a scale bar; one camera per manipulator frames
all the poses it is shown in."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.core.transforms import quat_multiply, quat_rotate
from pchands_warp.kinematics.fk import fk
from pchands_warp.model.anchors import FINGERTIPS
from pchands_warp.model.geometry import shape_mesh
from pchands_warp.model.manipulator import Manipulator
from pchands_warp.render.raycast import Camera, MeshScene

FINGER_NAMES = ("thumb", "index", "middle", "ring", "little")
FINGER_COLORS = ((0.89, 0.35, 0.25), (0.25, 0.55, 0.85), (0.35, 0.72, 0.38), (0.93, 0.70, 0.20), (0.62, 0.42, 0.80))
PALM_COLOR = (0.72, 0.72, 0.72)
BACKGROUND = (1.0, 1.0, 1.0)
VIEW_FOV = np.deg2rad(30.0)
VIEW_TILT = np.deg2rad(35.0)  # the camera turns this far about the hand's long axis, off its flat face
SCALE_BAR_M = 0.05


@dataclass
class HandView:
    """One rendered pose: ``rgb [H, W, 3]`` in [0, 1], ``mask [H, W]``, anchors in pixels ``[22, 2]`` (None
    without anchors) with their finger index ``[22]`` (-1 palm), and ``pixels_per_metre`` at the hand's centre."""

    rgb: np.ndarray
    mask: np.ndarray
    anchors_px: np.ndarray | None
    anchor_finger: np.ndarray | None
    pixels_per_metre: float


def body_fingers(m: Manipulator) -> np.ndarray:
    """``[n_bodies]`` the finger (0 thumb … 4 little) each body moves with, -1 for bodies every finger hangs
    from (palm, wrist) or none does. Merged gripper fingers take the lowest finger index."""
    out = np.full(m.n_bodies, -1, dtype=np.int32)
    if not m.has_anchors:
        return out
    chains = []
    for tip in FINGERTIPS:
        frame, chain = int(m.anchor_frame[tip]), set()
        while frame >= 0:
            chain.add(frame)
            frame = int(m.frame_parent[frame])
        chains.append(chain)
    for b, frame in enumerate(m.body_frame):
        owners = [f for f, chain in enumerate(chains) if int(frame) in chain]
        if owners and len(owners) < len(chains):
            out[b] = owners[0]
    return out


def anchor_fingers() -> np.ndarray:
    """``[22]`` finger index of every anchor (-1 for the two palm anchors)."""
    return np.array([i // 4 for i in range(20)] + [-1, -1], dtype=np.int32)


def _body_meshes(m: Manipulator) -> list[tuple[int, np.ndarray, np.ndarray]]:
    return [(m.body_index(s.body), *shape_mesh(s)) for s in m.collision_shapes]


def posed_mesh(m: Manipulator, body_pos: np.ndarray, body_quat: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                                       np.ndarray]:
    """``m``'s collision shapes at body poses ``[n_bodies, 3 | 4]`` as one world mesh (one BVH to cast against):
    ``(vertices [V, 3], faces [F, 3], vertex colours [V, 3])``."""
    fingers = body_fingers(m)
    vertices, faces, colors, start = [], [], [], 0
    for body, v, f in m.cached("render.body_meshes", lambda: _body_meshes(m)):
        vertices.append(body_pos[body] + quat_rotate(body_quat[body], v))
        faces.append(f + start)
        colors.append(np.broadcast_to(FINGER_COLORS[fingers[body]] if fingers[body] >= 0 else PALM_COLOR, v.shape))
        start += len(v)
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(colors)


def framing_camera(points: np.ndarray, width: int, height: int) -> Camera:
    """A camera that sees all ``points [N, 3]``: looking at the face their spread is flattest across (tilted
    by ``VIEW_TILT`` about their longest axis), that axis pointing up in the image."""
    centre = 0.5 * (points.min(0) + points.max(0))
    axes = np.linalg.svd(points - points.mean(0), full_matrices=False)[2]
    long_axis, flat_normal = axes[0], axes[2]
    side = np.cross(long_axis, flat_normal)
    view = np.cos(VIEW_TILT) * flat_normal + np.sin(VIEW_TILT) * side
    radius = float(np.linalg.norm(points - centre, axis=1).max()) or 0.05
    fov_min = VIEW_FOV * min(1.0, height / width)
    eye = centre + view * (1.1 * radius / np.sin(0.5 * fov_min))
    return Camera.look_at(eye, centre, VIEW_FOV, width, height, up=long_axis)


def render_poses(m: Manipulator, q: np.ndarray, width: int = 320, height: int = 320, supersample: int = 2,
                 device: str | None = None) -> list[HandView]:
    """``m`` at each configuration of ``q [B, dof]``, every pose seen by one camera framing them all."""
    q = np.atleast_2d(np.asarray(q, dtype=np.float32))
    if not m.collision_shapes:
        raise InputError(f"{m.name}: has no collision shapes to draw")
    result = fk(m, q, device="cpu")
    posed = [posed_mesh(m, result.body_pos[b], result.body_quat[b]) for b in range(len(q))]
    points = np.concatenate([vertices for vertices, _, _ in posed])
    camera = framing_camera(points, width, height)
    depth = float(np.linalg.norm(camera.center - 0.5 * (points.min(0) + points.max(0))))
    views = []
    for b, (vertices, faces, colors) in enumerate(posed):
        rgb, _, mask = MeshScene([(vertices, faces)], [colors], device).render(camera, background=BACKGROUND,
                                                                              supersample=supersample)
        anchors = camera.project(result.anchors[b])[0] if m.has_anchors else None
        views.append(HandView(rgb, mask, anchors, anchor_fingers() if m.has_anchors else None,
                              float(camera.K[0, 0] / depth)))
    return views


def render_scene(m: Manipulator, q, pose, meshes=(), colors=(), width: int = 480, height: int = 360,
                 supersample: int = 2, device: str | None = None) -> np.ndarray:
    """``m`` at ``q [dof]`` with its root at world ``pose [7]`` (position, quaternion x, y, z, w), beside other
    world ``meshes`` (trimesh or ``(vertices, faces)``, one RGB colour each), seen by one camera framing them all:
    ``rgb [H, W, 3]`` in [0, 1]."""
    q = np.asarray(q, dtype=np.float32).reshape(1, -1)
    pose = np.asarray(pose, dtype=np.float64).reshape(7)
    result = fk(m, q, device="cpu")
    body_pos = pose[:3] + quat_rotate(pose[3:], result.body_pos[0].astype(np.float64))
    body_quat = quat_multiply(np.broadcast_to(pose[3:], result.body_quat[0].shape), result.body_quat[0])
    vertices, faces, vertex_colors = posed_mesh(m, body_pos, body_quat)
    meshes = list(meshes)
    points = [vertices] + [np.asarray(mesh.vertices if hasattr(mesh, "vertices") else mesh[0]) for mesh in meshes]
    camera = framing_camera(np.concatenate(points), width, height)
    scene = MeshScene([(vertices, faces)] + meshes, [vertex_colors] + [tuple(c) for c in colors], device)
    return scene.render(camera, background=BACKGROUND, supersample=supersample)[0]


def draw_view(ax, view: HandView, anchors: bool = True, scale_bar: bool = True) -> None:
    """Draw ``view`` into a matplotlib axes: the image, anchors as dots coloured by finger, a 5 cm scale bar."""
    ax.imshow(np.clip(view.rgb, 0.0, 1.0), interpolation="lanczos")
    if anchors and view.anchors_px is not None:
        colors = [FINGER_COLORS[f] if f >= 0 else (0.2, 0.2, 0.2) for f in view.anchor_finger]
        ax.scatter(view.anchors_px[:, 0], view.anchors_px[:, 1], s=10, c=colors, edgecolors="black", linewidths=0.4,
                   zorder=3)
    if scale_bar:
        height, width = view.rgb.shape[:2]
        length = SCALE_BAR_M * view.pixels_per_metre
        x0, y0 = 0.06 * width, 0.94 * height
        ax.plot([x0, x0 + length], [y0, y0], color="black", lw=2)
        ax.text(x0 + 0.5 * length, y0 - 0.02 * height, f"{SCALE_BAR_M * 100:.0f} cm", ha="center", va="bottom",
                fontsize=6)
    ax.set_xticks([])
    ax.set_yticks([])


def finger_legend_handles(anchors: bool = True) -> list:
    """Legend entries: one patch per finger colour and the palm, and the anchor marker."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color=c, label=n) for n, c in zip(FINGER_NAMES, FINGER_COLORS)]
    handles.append(Patch(color=PALM_COLOR, label="palm / wrist"))
    if anchors:
        handles.append(Line2D([], [], marker="o", ls="", markersize=4, markerfacecolor="white",
                              markeredgecolor="black", label="anchors A_00…A_21"))
    return handles
