"""FK throughput for several manipulators and devices (wraps `pchands profile fk`).

    python tools/bench_fk.py --device cpu --device cuda:0 --batches 10000 1000000
"""

import argparse

from pchands_warp.io.library import load_manipulator
from pchands_warp.profiling.fk import format_rows, profile_fk
from pchands_warp.profiling.options import FKProfile


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--manipulator", nargs="+", default=["shadow_hand_right", "allegro_hand_right", "robotiq_2f85"])
    parser.add_argument("--device", action="append")
    parser.add_argument("--batches", type=int, nargs="+", default=list(FKProfile.batches))
    args = parser.parse_args()
    for name in args.manipulator:
        for device in args.device or [None]:
            for line in format_rows(name, profile_fk(load_manipulator(name), batches=args.batches, device=device)):
                print(line, flush=True)


if __name__ == "__main__":
    main()
