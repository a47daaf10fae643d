"""Convert the PCHands URDF manipulators into the bundled stages under stages_usd/manipulators.

    python tools/convert_manipulators.py SOURCE_DIR   # SOURCE_DIR/<name>/model.urdf, e.g. the PCHands assets

Each model is re-rooted at its end-effector link (``eef_link``), which drops the URDF's six floating-base
joints: the bundled stages hold the hand alone, in its end-effector frame.
"""

import argparse
import shutil
import sys
from pathlib import Path

from tqdm import tqdm

from pchands_warp.io.convert import import_manipulator

OUT = Path(__file__).resolve().parents[1] / "stages_usd" / "manipulators"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", type=Path, help="folder with <name>/model.urdf and a LICENSE")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    urdfs = sorted(args.source.glob("*/model.urdf"))
    if not urdfs:
        print(f"{args.source}: no */model.urdf found", file=sys.stderr)
        return 1
    for urdf in tqdm(urdfs, desc="manipulators"):
        import_manipulator(urdf, args.out / f"{urdf.parent.name}.usda", root="eef_link", name=urdf.parent.name,
                           overwrite=True)
    shutil.copyfile(args.source / "LICENSE", args.out / "LICENSE")
    return 0


if __name__ == "__main__":
    sys.exit(main())
