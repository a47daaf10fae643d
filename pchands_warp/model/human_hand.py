"""The project's parametric adult human hand, written as a URDF in the PCHands anchor schema.

Skeleton: a palm and five fingers laid out like the Shadow hand's palm frame (fingers along +z, index at +x,
palmar side -y, flexion positive about +x), so the end-effector frame starts close to the other hands'.

- Bone lengths are fractions of hand length (wrist crease to middle fingertip) from Buchholz, Armstrong and
  Goldstein, "Anthropometric data for describing the kinematics of the human hand", Ergonomics 35 (1992),
  table 1; default hand length 0.19 m (adult male median).
- Joint limits (degrees) from Hume et al., J. Hand Surg. 15A (1990) and Lee and Jung, Int. J. Ind. Ergon. 2015:
  finger MCP flexion -20..90, abduction ±20; PIP 0..110; DIP 0..80; thumb CMC abduction 0..60, CMC rotation
  ±45 (opposition), MCP -10..60, IP -15..80.
- Collision: a box palm and a cylinder per phalanx; a distal phalanx is a cylinder capped by a sphere of its
  radius, its front at the fingertip anchor: a rounded fingertip, not a flat end whose rim touches the object at
  one edge point.
- Anchors (Puang et al. 2025, anchor schema): per finger one anchor on the palmar side of each phalanx and one at the
  tip (thumb 0-3, index 4-7, middle 8-11, ring 12-15, little 16-19), two on the palm (20 index side, 21 little side).
"""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError

HAND_LENGTH = 0.19
# metacarpal (palm, wrist to MCP), proximal, middle, distal as fractions of hand length (Buchholz et al. 1992)
FINGER_BONES = {"index": (0.374, 0.265, 0.143, 0.097), "middle": (0.373, 0.277, 0.170, 0.108),
                "ring": (0.336, 0.259, 0.165, 0.107), "little": (0.295, 0.206, 0.117, 0.093)}
THUMB_BONES = (0.251, 0.196, 0.158)  # metacarpal, proximal, distal
FINGER_X = {"index": 0.16, "middle": 0.05, "ring": -0.05, "little": -0.15}  # MCP spread, fraction of hand length
FINGER_LIMITS = {"abd": (-20, 20), "mcp": (-20, 90), "pip": (0, 110), "dip": (0, 80)}
THUMB_LIMITS = {"rot": (-45, 45), "cmc": (0, 60), "mcp": (-10, 60), "ip": (-15, 80)}
# the wrist frame of the PCHands hands (as the Shadow hand's eef_link -> palm_base_link)
EEF_TO_PALM = ("-0.054 0.038 0", "1.5708 -1.5708 0.7854")
PHALANX_RADIUS = (0.0095, 0.0085, 0.0075)


def _link(name: str, mass: float, collision: str = "") -> str:
    inertia = 1e-6 if mass < 0.1 else 3e-4
    return (f'  <link name="{name}"><inertial><origin xyz="0 0 0"/><mass value="{mass}"/>'
            f'<inertia ixx="{inertia}" iyy="{inertia}" izz="{inertia}" ixy="0" ixz="0" iyz="0"/></inertial>'
            f'{collision}</link>\n')


def _cylinder(length: float, radius: float) -> str:
    return (f'<collision><origin xyz="0 0 {length / 2:.5f}"/><geometry>'
            f'<cylinder radius="{radius}" length="{length:.5f}"/></geometry></collision>')


def _phalanx(length: float, radius: float, distal: bool) -> str:
    """A phalanx's collision: a cylinder; a distal one ends in a sphere (the fingertip), its front at ``length``."""
    if not distal:
        return _cylinder(length, radius)
    return _cylinder(length - radius, radius) + (f'<collision><origin xyz="0 0 {length - radius:.5f}"/><geometry>'
                                                 f'<sphere radius="{radius}"/></geometry></collision>')


def _joint(name: str, kind: str, parent: str, child: str, xyz: str, rpy: str = "0 0 0", axis: str = "1 0 0",
           limits: tuple[float, float] | None = None) -> str:
    limit = ""
    if limits is not None:
        lo, hi = np.deg2rad(limits)
        limit = f'<axis xyz="{axis}"/><limit lower="{lo:.6f}" upper="{hi:.6f}" effort="5" velocity="5"/>'
    return (f'  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/>{limit}</joint>\n')


def _anchor(index: int, parent: str, xyz: str) -> str:
    name = f"A_{index:02d}"
    return _link(name, 0.0) + _joint(f"joint_{name}", "fixed", parent, name, xyz)


def human_hand_urdf(hand_length: float = HAND_LENGTH, name: str = "human_hand_right") -> str:
    """URDF text of a right human hand of the given hand length (metres); see the module docstring."""
    if not 0.1 <= hand_length <= 0.3:
        raise InputError(f"hand_length must be between 0.1 and 0.3 m, got {hand_length}")
    L = hand_length
    parts = [f'<?xml version="1.0"?>\n<robot name="{name}">\n', _link("eef_link", 0.001),
             _link("palm_base_link", 0.4, f'<collision><origin xyz="0 0 {0.2 * L:.5f}"/><geometry>'
                                          f'<box size="{0.42 * L:.5f} {0.14 * L:.5f} {0.4 * L:.5f}"/>'
                                          '</geometry></collision>'),
             _joint("wrist_fixed", "fixed", "eef_link", "palm_base_link", *EEF_TO_PALM)]
    for f, (meta, prox, mid, dist) in FINGER_BONES.items():
        x, lengths = FINGER_X[f] * L, (prox * L, mid * L, dist * L)
        links = [f"{f}_base", f"{f}_proximal", f"{f}_middle", f"{f}_distal"]
        parts.append(_link(links[0], 0.005))
        parts.append(_joint(f"{f}_abd", "revolute", "palm_base_link", links[0], f"{x:.5f} 0 {meta * L:.5f}",
                            axis="0 -1 0", limits=FINGER_LIMITS["abd"]))
        offsets = (0.0, *lengths[:2])
        for k, (joint, length) in enumerate(zip(("mcp", "pip", "dip"), lengths)):
            parts.append(_link(links[k + 1], 0.02 - 0.005 * k, _phalanx(length, PHALANX_RADIUS[k], k == 2)))
            parts.append(_joint(f"{f}_{joint}", "revolute", links[k], links[k + 1], f"0 0 {offsets[k]:.5f}",
                                limits=FINGER_LIMITS[joint]))
        base = 4 * (1 + list(FINGER_BONES).index(f))
        for k, length in enumerate(lengths):
            parts.append(_anchor(base + k, links[k + 1], f"0 {-0.8 * PHALANX_RADIUS[k]:.5f} {length / 2:.5f}"))
        parts.append(_anchor(base + 3, links[3], f"0 0 {lengths[2]:.5f}"))
    meta, prox, dist = (b * L for b in THUMB_BONES)
    thumb = ["thumb_base", "thumb_metacarpal", "thumb_proximal", "thumb_distal"]
    parts.append(_link(thumb[0], 0.005))
    parts.append(_joint("thumb_rot", "revolute", "palm_base_link", thumb[0],
                        f"{0.13 * L:.5f} {-0.045 * L:.5f} {0.13 * L:.5f}",
                        rpy="-0.7854 0 -1.5708", axis="0 0 -1", limits=THUMB_LIMITS["rot"]))
    chain = (("cmc", "0 1 0", 0.0, meta), ("mcp", "1 0 0", meta, prox), ("ip", "1 0 0", prox, dist))
    for k, (joint, axis, offset, length) in enumerate(chain):
        parts.append(_link(thumb[k + 1], 0.02 - 0.005 * k, _phalanx(length, PHALANX_RADIUS[0] + 0.001, k == 2)))
        parts.append(_joint(f"thumb_{joint}", "revolute", thumb[k], thumb[k + 1], f"0 0 {offset:.5f}", axis=axis,
                            limits=THUMB_LIMITS[joint]))
    for k, (_, _, _, length) in enumerate(chain):
        parts.append(_anchor(k, thumb[k + 1], f"0 {-0.8 * PHALANX_RADIUS[0]:.5f} {length / 2:.5f}"))
    parts.append(_anchor(3, thumb[3], f"0 0 {dist:.5f}"))
    parts.append(_anchor(20, "palm_base_link", f"{0.17 * L:.5f} {-0.06 * L:.5f} {0.34 * L:.5f}"))
    parts.append(_anchor(21, "palm_base_link", f"{-0.17 * L:.5f} {-0.06 * L:.5f} {0.32 * L:.5f}"))
    parts.append("</robot>\n")
    return "".join(parts)
