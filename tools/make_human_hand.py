"""Write the project's parametric human hand: its URDF (tests/data/urdf/) and its bundled USD stage.

    python tools/make_human_hand.py [--hand-length 0.19]
"""

import argparse
import sys
from pathlib import Path

from pchands_warp.io.convert import import_manipulator
from pchands_warp.model.human_hand import HAND_LENGTH, human_hand_urdf

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hand-length", type=float, default=HAND_LENGTH, help="wrist crease to middle fingertip (m)")
    args = parser.parse_args()
    urdf = ROOT / "tests" / "data" / "urdf" / "human_hand_right.urdf"
    urdf.write_text(human_hand_urdf(args.hand_length))
    out = import_manipulator(urdf, ROOT / "stages_usd" / "manipulators" / "human_hand_right.usda", root="eef_link",
                             name="human_hand_right", overwrite=True)
    print(f"wrote {urdf} and {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
