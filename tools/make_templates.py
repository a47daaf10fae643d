"""Write the bundled registration templates (stages_usd/templates/<name>.usda) from the bundled human hand.

    python tools/make_templates.py [--voxel 0.0015] [--faces 6000] [--max-tet-volume 2e-8]

Needs the ``mesh`` extra (TetGen, fast-simplification). Robot templates are not written: a robot's template is
the manipulator itself (``registration.load_template`` builds it from the bundled stage).
"""

import argparse
import sys
from pathlib import Path

from pchands_warp.io.library import load_manipulator
from pchands_warp.registration.build import human_template
from pchands_warp.registration.stage import write_template

ROOT = Path(__file__).resolve().parents[1]
HUMAN_HANDS = ("human_hand_right",)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--voxel", type=float, default=0.0015, help="marching-cubes grid spacing (m)")
    parser.add_argument("--faces", type=int, default=6000, help="surface triangles after decimation")
    parser.add_argument("--max-tet-volume", type=float, default=2e-8, help="TetGen's tet volume bound (m^3)")
    args = parser.parse_args()
    for name in HUMAN_HANDS:
        template = human_template(load_manipulator(name), args.voxel, args.faces, args.max_tet_volume)
        out = write_template(template, ROOT / "stages_usd" / "templates" / f"{name}.usda", overwrite=True)
        print(f"wrote {out}: {template.n_surface} surface vertices, {template.n_nodes} nodes, "
              f"{len(template.tets)} tets")
    return 0


if __name__ == "__main__":
    sys.exit(main())
