"""One owner for every setting: each option the command line takes from the library's options dataclasses carries
that field's default and says it in its help; options that name a setting the library owns (worlds, seed, solver,
...) come from such a field on every command, and the library functions default to the same fields. No simulation
runs here."""

import argparse
import dataclasses
import inspect

import pytest

from pchands_warp.cli.common import from_args, spelled
from pchands_warp.cli.main import build_parser
from pchands_warp.core.errors import InputError

OWNED = {"worlds", "seed", "solver", "dt", "candidates", "batches", "rays", "steps"}


def commands(parser: argparse.ArgumentParser, path=()):
    """``(command path, parser)`` for the parser and every subcommand below it."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from commands(sub, (*path, name))


def options(parser: argparse.ArgumentParser):
    """Every action of ``parser``, its argument groups' included (each once)."""
    seen = []
    for group in parser._action_groups:
        for action in [*group._group_actions, *parser._actions]:
            if action not in seen and not isinstance(action, argparse._SubParsersAction):
                seen.append(action)
    return seen


def field_of(action) -> dataclasses.Field:
    cls, name = action.owner
    return {f.name: f for f in dataclasses.fields(cls)}[name]


ALL = [(" ".join(path), action) for path, parser in commands(build_parser()) for action in options(parser)]


def test_the_parser_has_owned_options_on_the_commands_that_restated_defaults():
    owned = {path for path, action in ALL if hasattr(action, "owner")}
    for command in ("sim", "task", "grasp", "capture synth", "capture reconstruct", "profile capture", "profile sim",
                    "profile grasp", "profile fk", "profile render", "profile retarget", "retarget", "fk",
                    "synergy fit", "primitives wipe", "register"):
        assert command in owned, command


@pytest.mark.parametrize("command, action", [(p, a) for p, a in ALL if hasattr(a, "owner")],
                         ids=lambda x: x if isinstance(x, str) else "/".join(x.option_strings))
def test_an_owned_option_has_its_fields_default_and_says_it(command, action):
    f = field_of(action)
    assert action.default == f.default, (command, action.option_strings)
    assert action.dest == f.name
    if not isinstance(f.default, bool):
        assert f"(default {spelled(f.default)})" in action.help.replace("%%", "%"), (command, action.help)
    assert f.metadata.get("help", "") in action.help.replace("%%", "%")
    if "choices" in f.metadata:
        assert tuple(action.choices) == tuple(f.metadata["choices"])


def test_options_naming_a_library_setting_have_an_owner_on_every_command():
    unowned = [(command, action.option_strings) for command, action in ALL
               if any(o.lstrip("-").replace("-", "_") in OWNED for o in action.option_strings)
               and not hasattr(action, "owner")]
    assert not unowned  # a restated default: take the option from its options dataclass (cli.common.add_fields)


def test_parsed_defaults_make_the_dataclass_defaults():
    from pchands_warp.cli.scenes import GRASP_OPTIONS
    from pchands_warp.grasp.options import GraspChoice, SynthesisOptions
    from pchands_warp.sim.options import SimOptions, TaskOptions

    parser = build_parser()
    task = parser.parse_args(["task", "lift"])
    assert from_args(TaskOptions, task) == TaskOptions()
    assert from_args(GraspChoice, task, [*GRASP_OPTIONS, "synergies"]) == GraspChoice()
    sim = parser.parse_args(["sim", "scene", "--trajectory", "t.npz", "--out", "r"])
    assert from_args(SimOptions, sim) == SimOptions()
    grasp = parser.parse_args(["grasp", "allegro_hand_right", "mug", "--out", "g"])
    assert from_args(SynthesisOptions, grasp) == SynthesisOptions()
    renamed = parser.parse_args(["task", "lift", "--grasp", "scripted", "--verify-worlds", "2"])
    assert from_args(GraspChoice, renamed, GRASP_OPTIONS) == GraspChoice("scripted", verify=2)
    from pchands_warp.grasp.options import GraspOutputOptions
    from pchands_warp.registration.options import BatchOptions, RegisterOptions

    assert from_args(GraspOutputOptions, grasp) == GraspOutputOptions()
    register = parser.parse_args(["register", "scan.npy", "--out", "r"])
    assert from_args(RegisterOptions, register) == RegisterOptions()
    assert from_args(BatchOptions, register) == BatchOptions()


def test_a_repeated_option_replaces_its_default():
    from pchands_warp.profiling.options import SimProfile

    parser = build_parser()
    assert from_args(SimProfile, parser.parse_args(["profile", "sim"])).solvers == ("mujoco",)
    given = parser.parse_args(["profile", "sim", "--solver", "xpbd", "--solver", "featherstone", "--worlds", "2"])
    assert from_args(SimProfile, given) == SimProfile(worlds=(2,), solvers=("xpbd", "featherstone"))
    shapes = parser.parse_args(["profile", "render", "--rays", "8x4"])
    assert shapes.rays == [(8, 4)]


def test_library_functions_default_to_the_same_fields():
    from pchands_warp.capture.options import FitConfig, SynthOptions
    from pchands_warp.capture.synth import synthesize as synthesize_rig
    from pchands_warp.grasp.options import SynthesisOptions
    from pchands_warp.grasp.synthesis import synthesize
    from pchands_warp.sim.options import DEFAULT_SOLVER, SimOptions, TaskOptions
    from pchands_warp.sim.runner import simulate
    from pchands_warp.tasks.carry import lift, relocate
    from pchands_warp.tasks.matrix import success_matrix
    from pchands_warp.tasks.wipe import wipe

    def defaults(function):
        return {k: p.default for k, p in inspect.signature(function).parameters.items()}

    for task in (lift, relocate, wipe, success_matrix):
        d = defaults(task)
        assert (d["worlds"], d["seed"], d["solver"]) == (TaskOptions.worlds, TaskOptions.seed, TaskOptions.solver)
    assert TaskOptions.worlds == 16 and DEFAULT_SOLVER == "mujoco"
    d = defaults(simulate)
    assert SimOptions() == SimOptions(d["solver"], d["worlds"], d["seed"], d["dt"])
    d = defaults(synthesize)
    assert (d["candidates"], d["steps"], d["seed"]) == (SynthesisOptions.candidates, SynthesisOptions.steps,
                                                       SynthesisOptions.seed)
    d = defaults(synthesize_rig)
    assert SynthOptions() == SynthOptions(**{f.name: d[f.name] for f in dataclasses.fields(SynthOptions)})
    assert FitConfig().rays == 4096


def test_the_other_library_functions_default_to_their_fields_too():
    from pchands_warp.model.manipulator import Manipulator
    from pchands_warp.model.options import SampleOptions
    from pchands_warp.primitives.execute import replay
    from pchands_warp.primitives.options import WipeReplayOptions
    from pchands_warp.profiling.options import GraspProfile, RetargetProfile, SimProfile
    from pchands_warp.retarget.options import RetargetOptions
    from pchands_warp.retarget.pipeline import run
    from pchands_warp.retarget.refine import refine
    from pchands_warp.retarget.solve import retarget
    from pchands_warp.synergy.model import SynergyModel
    from pchands_warp.synergy.options import SynergyFitOptions

    def agree(function, cls, names=None, renamed=None):
        parameters = inspect.signature(function).parameters
        for name in names or [f.name for f in dataclasses.fields(cls)]:
            assert parameters[(renamed or {}).get(name, name)].default == getattr(cls, name), (function, name)

    agree(Manipulator.sample, SampleOptions, ["seed", "method"])
    agree(replay, WipeReplayOptions)
    agree(SynergyModel.fit, SynergyFitOptions)
    agree(retarget, RetargetOptions, ["method"])
    agree(run, RetargetOptions, ["method"])
    agree(refine, RetargetOptions, ["steps"])
    from pchands_warp.profiling.grasp import profile_grasp
    from pchands_warp.profiling.retarget import profile_retarget
    from pchands_warp.profiling.sim import profile_sim

    agree(profile_sim, SimProfile, ["worlds", "steps"])
    agree(profile_grasp, GraspProfile, ["manipulator", "object", "candidates", "steps"], {"object": "obj"})
    agree(profile_retarget, RetargetProfile)
    from pchands_warp.grasp.options import GraspOutputOptions
    from pchands_warp.grasp.report import grasp_stage
    from pchands_warp.registration.batch import register_frames
    from pchands_warp.registration.options import BatchOptions, RegisterOptions

    agree(grasp_stage, GraspOutputOptions, renamed={"show": "count"})
    agree(register_frames, BatchOptions, ["retries", "gpus_per_task"])
    agree(register_frames, RegisterOptions, ["steps_scale"])


def test_options_are_checked_when_made_and_name_the_field():
    from pchands_warp.capture.options import FitConfig
    from pchands_warp.grasp.options import GraspChoice
    from pchands_warp.registration.options import BatchOptions, RegisterOptions
    from pchands_warp.sim.options import SimOptions, TaskOptions

    for make, parameter in ((lambda: GraspChoice(screen_worlds=0), "screen_worlds"),
                            (lambda: GraspChoice(verify=-1), "verify"),
                            (lambda: GraspChoice("grabbed"), "method"),
                            (lambda: TaskOptions(worlds=0), "worlds"),
                            (lambda: SimOptions(solver="bullet"), "solver"),
                            (lambda: SimOptions(dt=0.0), "dt"),
                            (lambda: FitConfig(rays=0), "rays"),
                            (lambda: RegisterOptions(steps_scale=0.0), "steps_scale"),
                            (lambda: BatchOptions(retries=-1), "retries"),
                            (lambda: FitConfig(tv_weight=-1.0), "tv_weight")):
        with pytest.raises(InputError) as err:
            make()
        assert err.value.parameter == parameter


def test_the_profile_synergy_primitives_and_demo_options_have_owners_the_library_shares():
    from pchands_warp.cli.demo import DemoOptions, fk_report
    from pchands_warp.primitives.model import PrimitiveModel
    from pchands_warp.primitives.options import PrimitiveFitOptions
    from pchands_warp.profiling import physics
    from pchands_warp.profiling.capture import profile_capture
    from pchands_warp.profiling.fk import profile_fk
    from pchands_warp.profiling.options import (
        CaptureProfile,
        FKProfile,
        PhysicsProfile,
        PrimitivesProfile,
        RegisterProfile,
        RenderProfile,
        SynergyProfile,
    )
    from pchands_warp.profiling.primitives import profile_primitives
    from pchands_warp.profiling.registration import profile_registration
    from pchands_warp.profiling.render import profile_render
    from pchands_warp.profiling.synergy import profile_synergy
    from pchands_warp.synergy.options import SynergyReportOptions, SynergySweepOptions
    from pchands_warp.synergy.report import sweep_figure, sweep_stage, write_report
    from pchands_warp.tasks.synergy_lift import lift_along_pc1

    owned = {path: {a.dest for a in options(parser) if hasattr(a, "owner")}
             for path, parser in commands(build_parser())}
    for command, dests in {("primitives", "fit"): {"joints", "variance", "n_basis", "samples"},
                           ("synergy", "report"): {"samples", "object", "lift_worlds"}, ("synergy", "sweep"): {"pc"},
                           ("profile", "register"): {"template", "points", "frames", "steps_scale", "threads"},
                           ("profile", "synergy"): {"samples"}, ("demo",): {"samples"}}.items():
        assert dests <= owned[command], command
    unowned = [command for command, action in ALL
               if "--repeats" in action.option_strings and not hasattr(action, "owner")]
    assert not unowned

    def default(function, name):
        return inspect.signature(function).parameters[name].default

    for function, cls in ((profile_fk, FKProfile), (profile_render, RenderProfile),
                          (physics.profile_elastic, PhysicsProfile), (physics.profile_collision, PhysicsProfile),
                          (profile_primitives, PrimitivesProfile), (profile_capture, CaptureProfile)):
        assert default(function, "repeats") == cls.repeats, function
    for name in ("template", "points", "frames", "steps_scale"):
        assert default(profile_registration, name) == getattr(RegisterProfile, name)
    assert default(profile_synergy, "samples") == SynergyProfile.samples
    assert default(profile_primitives, "n_basis") == PrimitiveFitOptions.n_basis
    for name in ("variance", "n_basis", "samples"):
        assert default(PrimitiveModel.fit, name) == getattr(PrimitiveFitOptions, name)
    assert default(write_report, "samples") == SynergyReportOptions.samples
    assert (default(lift_along_pc1, "obj"), default(lift_along_pc1, "worlds")) == (SynergyReportOptions.object,
                                                                                    SynergyReportOptions.lift_worlds)
    assert default(sweep_figure, "pc") == default(sweep_stage, "pc") == SynergySweepOptions.pc
    assert default(fk_report, "samples") == DemoOptions.samples
