"""Every kernel module builds from source: on the CPU (compile included, in the normal run) and for CUDA through
Warp's ahead-of-time compiler, which needs no GPU; `pchands warmup` loads them all."""

import pytest

from pchands_warp.cli.main import main
from pchands_warp.core.kernel_build import KERNEL_MODULES, cold_builds, warm_modules


def _by_module(builds):
    builds = list(builds)
    assert sorted(b.module for b in builds) == sorted(KERNEL_MODULES)
    return {b.module: b for b in builds}


def test_every_kernel_module_builds_from_source_on_the_cpu():
    builds = _by_module(cold_builds(device="cpu"))
    for name, build in builds.items():
        assert build.target == "cpu"
        assert build.kernels > 0, name
        assert build.seconds > 0.0, name


def test_every_kernel_module_builds_for_cuda_without_a_gpu():
    builds = _by_module(cold_builds(arch=90, workers=2))
    assert {b.target for b in builds.values()} == {"sm_90"}


def test_hessian_kernels_live_in_a_module_of_their_own():
    from pchands_warp.kernels import elasticity, elasticity_hessian

    assert not hasattr(elasticity, "neo_hookean_hessian") and not hasattr(elasticity, "project_psd")
    assert hasattr(elasticity_hessian, "neo_hookean_hessian") and hasattr(elasticity_hessian, "arap_hessian")


def test_warmup_loads_every_module_and_reports_each(capsys):
    assert len(list(warm_modules("cpu"))) == len(KERNEL_MODULES)
    assert main(["warmup", "--device", "cpu", "--modules", "fk", "collision"]) == 0
    out = capsys.readouterr().out
    lines = out[out.index("module "):].splitlines()  # after Warp's own banner, if it printed one
    assert lines[0].split() == ["module", "target", "kernels", "seconds"]
    assert sorted(line.split()[0] for line in lines[1:3]) == ["collision", "fk"]
    assert lines[3].startswith("all (wall)")


def test_unknown_module_and_bad_arch_are_refused_before_any_build():
    with pytest.raises(ValueError, match="modules: unknown kernel module 'nope'"):
        cold_builds(device="cpu", modules=["fk", "nope"])
    for arch in (7, 999):
        with pytest.raises(ValueError, match=r"arch: expected a CUDA compute capability .*90.*, got"):
            cold_builds(arch=arch)  # refused when called, before any build or row
    with pytest.raises(ValueError, match="device 'cuda:7' does not exist"):
        warm_modules("cuda:7")


def test_profile_compile_takes_an_architecture_or_devices_not_both(capsys):
    assert main(["profile", "compile", "--arch", "90", "--device", "cpu"]) == 2
    assert "--arch and --device: give one" in capsys.readouterr().err
