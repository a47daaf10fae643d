"""Convert the YCB objects (visual mesh + convex collision parts) into the bundled stages under stages_usd/objects.

    python tools/convert_objects.py SOURCE_DIR   # SOURCE_DIR/<name>/{textured_simple.obj, collision*.obj}

Masses are the measured ones of the YCB object set (Calli et al. 2015, table 1).
"""

import argparse
import sys
from pathlib import Path

import trimesh
from tqdm import tqdm

from pchands_warp.io.objects import write_object_stage

OUT = Path(__file__).resolve().parents[1] / "stages_usd" / "objects"
YCB_MASS_KG = {"tomato_soup_can": 0.349, "mustard_bottle": 0.603, "potted_meat_can": 0.370, "mug": 0.118,
               "bleach_cleanser": 1.131}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("source", type=Path, help="folder with <name>/textured_simple.obj and collision*.obj")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    folders = sorted(d for d in args.source.iterdir() if (d / "textured_simple.obj").exists())
    if not folders:
        print(f"{args.source}: no */textured_simple.obj found", file=sys.stderr)
        return 1
    for folder in tqdm(folders, desc="objects"):
        if folder.name not in YCB_MASS_KG:
            print(f"{folder}: no known mass for '{folder.name}', skipped", file=sys.stderr)
            continue
        visual = trimesh.load(folder / "textured_simple.obj", force="mesh")
        parts = [trimesh.load(p, force="mesh") for p in sorted(folder.glob("collision*.obj"))]
        write_object_stage(args.out / f"{folder.name}.usda", folder.name, visual, parts, YCB_MASS_KG[folder.name],
                           source=f"YCB object set, {folder.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
