"""`pchands grasp MANIPULATOR OBJECT --out DIR`: synthesise grasps; writes grasps.npz, grasps.usda, grasps.png."""

from __future__ import annotations

from pathlib import Path

from pchands_warp.cli.common import add_device, add_fields, add_overwrite, from_args


def grasp_table(grasps, count: int = 5) -> str:
    """The best ``count`` grasps, one line each: rank, total and every term, approach direction."""
    from pchands_warp.grasp.problem import TERMS

    header = f"{'rank':>4} {'total':>9} " + " ".join(f"{t:>14}" for t in TERMS) + "  approach (world)   clear"
    rows = [header]
    for k in range(min(count, len(grasps))):
        a = grasps.approach[k]
        rows.append(f"{k:>4} {grasps.total[k]:9.4g} " + " ".join(f"{grasps.energies[t][k]:14.4g}" for t in TERMS)
                    + f"  ({a[0]:+.2f}, {a[1]:+.2f}, {a[2]:+.2f})  {bool(grasps.approach_clear[k])}")
    return "\n".join(rows)


def space_for(args, manipulator, device: str, synergies: int):
    """The synergy space of ``--synergy`` (its first ``synergies``), or None for joint space."""
    if not args.synergy:
        return None
    from pchands_warp.grasp.synergy_space import SynergySpace
    from pchands_warp.synergy.model import SynergyModel

    return SynergySpace(SynergyModel.load(args.synergy), manipulator, k=synergies, device=device)


def cmd_grasp(args) -> int:
    from pchands_warp.core.device import resolve_device
    from pchands_warp.grasp.options import GraspOutputOptions, SynthesisOptions
    from pchands_warp.grasp.report import grasp_figure, grasp_stage
    from pchands_warp.grasp.synthesis import synthesize
    from pchands_warp.io.files import check_output_dir, save_all, write_png, write_stage
    from pchands_warp.io.library import as_manipulator
    from pchands_warp.io.objects import object_stage_path

    options, output = from_args(SynthesisOptions, args), from_args(GraspOutputOptions, args)
    m = as_manipulator(args.manipulator)
    obj_path = object_stage_path(args.object)
    out = check_output_dir(args.out, inputs=[args.synergy, obj_path, m.source], overwrite=args.overwrite)
    device = resolve_device(args.device)
    grasps = synthesize(m, args.object, candidates=options.candidates, steps=options.steps, seed=options.seed,
                        device=device, space=space_for(args, m, device, options.synergies), progress=True)
    stage = grasp_stage(m, args.object, grasps, output.show)
    fig = grasp_figure(grasps, m)
    written = save_all({out / "grasps.npz": grasps.save, out / "grasps.usda": lambda tmp: write_stage(stage, tmp),
                        out / "grasps.png": lambda tmp: write_png(fig, tmp)})
    print(grasp_table(grasps))
    print(f"{len(grasps)} candidates of {m.name} on {grasps.object} ({grasps.space} space, {device}) in "
          f"{grasps.seconds:.1f} s -> {', '.join(map(str, written))}")
    return 0


def add_commands(sub) -> None:
    from pchands_warp.grasp.options import GraspOutputOptions, SynthesisOptions

    p = sub.add_parser("grasp", help="optimise grasps of a manipulator on an object; writes grasps.npz/.usda/.png")
    p.add_argument("manipulator", help="bundled name, or a manipulator stage / URDF / MJCF file")
    p.add_argument("object", help="bundled object name, or an object stage (pchands scene import-object)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_fields(p, SynthesisOptions, ["candidates", "steps"])
    p.add_argument("--synergy", type=Path, help="a synergy model (.pt): optimise its latent s instead of q")
    add_fields(p, SynthesisOptions, ["synergies"])
    add_fields(p, GraspOutputOptions, ["show"])
    add_fields(p, SynthesisOptions, ["seed"])
    add_device(p)
    add_overwrite(p)
    p.set_defaults(run=cmd_grasp)
