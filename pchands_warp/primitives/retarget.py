"""Joint-to-joint retargeting of the 20 human finger joints (``human_hand_right`` order) to a simulated hand.

Pham et al. (cleaning tasks) §3.1 map glove joints one to one onto the Shadow hand with a per-joint offset and gain. The
Shadow hand has 18 independent joints, so the map is linear, ``q_shadow = R q_human`` (``SHADOW_FROM_HUMAN``):

- index, middle, ring, little: abduction → J4 (``*0``), MCP → J3 (``*1``), and the mean of PIP and DIP → the
  coupled J2 (``*2``; the Shadow DIP follows it one to one, so the total curl of the two distal joints is kept).
  Ring and little abduction change sign: positive human abduction moves every fingertip towards the little
  finger, the Shadow hand's ring and little J4 move them towards the index (checked by FK in the tests).
- thumb: rotation → THJ5 (``thumb0``), CMC → THJ4 (``thumb1``), MCP → THJ2 (``thumb3``), IP → THJ1 (``thumb4``);
  THJ3 (``thumb2``, ±12°) and the little finger's metacarpal cup (``pinkie00``) have no glove joint and stay 0.

The human hand takes the joints by name. Joints a model does not have (e.g. the abduction of a 15-DOF model)
contribute nothing.
"""

from __future__ import annotations

import numpy as np

from pchands_warp.core.errors import InputError
from pchands_warp.model.manipulator import Manipulator

HUMAN_JOINTS = tuple(f"{f}_{j}" for f in ("index", "middle", "ring", "little") for j in ("abd", "mcp", "pip",
                                                                                         "dip")) + \
    ("thumb_rot", "thumb_cmc", "thumb_mcp", "thumb_ip")
SHADOW_FROM_HUMAN = {  # Shadow joint -> {human joint: coefficient}
    "r_00thumb0": {"thumb_rot": 1.0}, "r_01thumb1": {"thumb_cmc": 1.0}, "r_02thumb2": {},
    "r_03thumb3": {"thumb_mcp": 1.0}, "r_04thumb4": {"thumb_ip": 1.0},
    "r_05index0": {"index_abd": 1.0}, "r_06index1": {"index_mcp": 1.0},
    "r_070index2": {"index_pip": 0.5, "index_dip": 0.5},
    "r_08middle0": {"middle_abd": 1.0}, "r_09middle1": {"middle_mcp": 1.0},
    "r_100middle2": {"middle_pip": 0.5, "middle_dip": 0.5},
    "r_11ring0": {"ring_abd": -1.0}, "r_12ring1": {"ring_mcp": 1.0}, "r_130ring2": {"ring_pip": 0.5, "ring_dip": 0.5},
    "r_14pinkie00": {}, "r_15pinkie0": {"little_abd": -1.0}, "r_16pinkie1": {"little_mcp": 1.0},
    "r_170pinkie2": {"little_pip": 0.5, "little_dip": 0.5},
}


def retarget_matrix(hand: Manipulator, joint_names) -> np.ndarray:
    """R ``[hand.dof, len(joint_names)]`` with q_hand = R q for human joint angles q in ``joint_names`` order."""
    names = list(joint_names)
    unknown = [j for j in names if j not in HUMAN_JOINTS]
    if unknown:
        raise InputError(f"joints {', '.join(unknown)} are not human-hand joints ({', '.join(HUMAN_JOINTS)})")
    if hand.name == "human_hand_right":
        table = {j: {j: 1.0} for j in HUMAN_JOINTS}
    elif hand.name == "shadow_hand_right":
        table = SHADOW_FROM_HUMAN
    else:
        raise InputError(f"no retargeting to '{hand.name}' (human_hand_right and shadow_hand_right have one)")
    r = np.zeros((hand.dof, len(names)))
    for row, joint in enumerate(hand.joint_names):
        for human, coefficient in table[joint].items():
            if human in names:
                r[row, names.index(human)] = coefficient
    return r
