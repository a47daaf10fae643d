"""Write the bundled synthetic capture: the human hand in its relaxed pose, 20 training + 4 held-out views of
128 x 128 pixels, into ``stages_usd/captures/human_hand_right`` (about 0.5 MB).

    python tools/make_capture_rig.py [--overwrite]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pchands_warp.capture.synth import manipulator_source, relaxed_pose, synthesize
from pchands_warp.io.library import load_manipulator

OUT = Path(__file__).resolve().parents[1] / "stages_usd" / "captures" / "human_hand_right"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--overwrite", action="store_true")
    args = parser.parse_args()
    m = load_manipulator("human_hand_right")
    out = synthesize(manipulator_source(m), relaxed_pose(m), OUT, views=20, held_out=4, size=128, supersample=3,
                     seed=0, overwrite=args.overwrite, device="cpu", progress=True)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
