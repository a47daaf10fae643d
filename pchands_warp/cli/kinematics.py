"""`pchands manipulators`, `pchands fk` and `pchands import`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args
from pchands_warp.core.errors import FileFormatError, InputError


def cmd_manipulators(args) -> int:
    from pchands_warp.io.library import bundled_manipulators, load_manipulator

    print(f"{'name':<22} {'fingers':>7} {'dof':>4} {'bodies':>6} {'anchors':>7}")
    for name in bundled_manipulators():
        m = load_manipulator(name)
        print(f"{name:<22} {m.n_fingers:>7} {m.dof:>4} {m.n_bodies:>6} {'yes' if m.has_anchors else 'no':>7}")
    return 0


def read_configurations(path) -> np.ndarray:
    """``[B, dof]`` configurations from a ``.npy`` file (no pickles), with errors naming the file."""
    path = Path(path)
    if path.suffix.lower() != ".npy":
        raise InputError(f"--q {path}: expected a .npy file of configurations [B, dof]")
    try:
        q = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise FileFormatError(f"--q {path}: not a readable .npy array ({err})") from err
    if not isinstance(q, np.ndarray):
        q.close()
        raise FileFormatError(f"--q {path}: expected a .npy array, got an .npz archive")
    if not np.issubdtype(q.dtype, np.number):
        raise FileFormatError(f"--q {path}: expected numbers, got an array of {q.dtype}")
    return q


def cmd_fk(args) -> int:
    from pchands_warp.core.limits import check_batch
    from pchands_warp.io.files import check_output, save_npz_atomically
    from pchands_warp.io.library import load_manipulator
    from pchands_warp.kinematics.fk import fk
    from pchands_warp.model.options import SampleOptions

    sampling = from_args(SampleOptions, args)
    m = load_manipulator(args.manipulator, root=args.root)
    out = check_output(args.out, ".npz", inputs=[m.source, args.q], overwrite=args.overwrite)
    if args.q:
        q = read_configurations(args.q)
    else:
        check_batch(m, sampling.samples, args.device, what="--samples")
        q = m.sample(sampling.samples, seed=sampling.seed, method=sampling.method)
    result = fk(m, q, device=args.device)
    arrays = {"q": q, "body_pos": result.body_pos, "body_quat": result.body_quat, "body_names": np.array(m.body_names)}
    if m.has_anchors:
        arrays.update(anchors=result.anchors, keypoints=result.keypoints)
    save_npz_atomically(out, **arrays)
    print(f"{m.name}: {len(q)} configurations, {m.n_bodies} bodies"
          f"{', 22 anchors, 9 keypoints' if m.has_anchors else ''} -> {out}")
    return 0


def cmd_import(args) -> int:
    from pchands_warp.io.convert import import_manipulator

    out = import_manipulator(args.source, args.out, root=args.root, name=args.name, overwrite=args.overwrite,
                              allow_outside=args.allow_outside)
    print(f"wrote {out}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.model.options import SampleOptions

    p = sub.add_parser("manipulators", help="list the bundled manipulators")
    p.set_defaults(run=cmd_manipulators)

    p = sub.add_parser("fk", help="forward kinematics of sampled or given configurations, written to .npz")
    p.add_argument("manipulator", help="bundled name, or a URDF / MJCF / USD file")
    p.add_argument("--root", help="keep only the subtree below this link (e.g. eef_link)")
    p.add_argument("--q", help=".npy file of configurations [B, dof] (default: sample)")
    add_fields(p, SampleOptions)
    p.add_argument("--out", default="fk.npz", help=".npz file (default fk.npz)")
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_fk)

    p = sub.add_parser("import", help="convert a URDF / MJCF / USD manipulator into a pchands USD stage")
    p.add_argument("source", help="the model file; its collision meshes are read from the paths it gives")
    p.add_argument("--out", required=True, help=".usda file")
    p.add_argument("--root", help="keep only the subtree below this link (e.g. eef_link)")
    p.add_argument("--name")
    p.add_argument("--allow-outside", action="store_true",
                   help="read mesh and include files outside the source's folder (refused by default)")
    add_overwrite(p)
    p.set_defaults(run=cmd_import)
