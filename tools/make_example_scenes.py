"""Write the bundled example scenes (stages_usd/scenes/<task>_<manipulator>_<object>.usda) from the task planners.

    python tools/make_example_scenes.py

Each is the scene its task composes for the default manipulator and object, so `pchands scene show` and any USD
viewer show exactly what `pchands task` simulates.
"""

import sys
from pathlib import Path

from pchands_warp.tasks import TASKS, example_scene, example_scene_name

OUT = Path(__file__).resolve().parents[1] / "stages_usd" / "scenes"


def main() -> int:
    for task in TASKS:
        path = example_scene(task).write(OUT / f"{example_scene_name(task)}.usda", overwrite=True)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
