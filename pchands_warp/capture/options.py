"""The capture settings, each owned here once: what a density-field fit does (``FitConfig``: ``fit_field``,
``reconstruct``, ``pchands capture reconstruct``, ``pchands profile capture``) and how a synthetic rig is rendered
(``SynthOptions``: ``capture.synth.synthesize``, ``pchands capture synth``).

Import-light (dataclasses only): the command line reads these defaults and help texts for ``--help`` without
importing torch or Warp.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.errors import InputError
from pchands_warp.core.options import check_fields

INITIAL_RAW_DENSITY = -7.0  # softplus(-7) ~ 1e-3 per density unit: a faint, almost transparent start


@dataclass(frozen=True)
class Stage:
    """One coarse-to-fine stage: nodes along the capture box's longest side (the voxel size), iterations."""

    voxels: int
    iterations: int


def _help(text: str) -> dict:
    return {"help": text}


def _weight(text: str) -> dict:
    return {"help": text, "weight": True}


@dataclass(frozen=True)
class FitConfig:
    """What a fit does; the defaults are the CPU setting (a few minutes on 2 cores)."""

    stages: tuple[Stage, ...] = field(default=(Stage(48, 400), Stage(96, 1000)), metadata=_help(
        "coarse-to-fine stages: nodes along the capture box per stage, iterations per stage"))
    rays: int = field(default=4096, metadata={"help": "rays per iteration, drawn from all training pixels", "min": 1})
    lr: float = field(default=0.5, metadata=_help("Adam's learning rate, on raw grid values"))
    lr_decay: float = field(default=0.1, metadata=_help("the learning rates' factor over each stage (exponential)"))
    backdrop_lr: float = field(default=0.5, metadata=_help("the backdrop texture's learning rate (each texel is seen "
                                                           "by few rays of a batch)"))
    backdrop_size: tuple[int, int] | None = field(default=None, metadata=_help(
        "longitude x latitude texels of the learned backdrop (None: from the rig, background.py)"))
    samples_per_voxel: float = field(default=2.0, metadata=_help("ray samples per voxel size"))
    initial_raw_density: float = field(default=INITIAL_RAW_DENSITY, metadata=_help(
        "the starting fog (softplus(-3) ~ 0.05 per voxel carves more)"))
    near_weight: float = field(default=1e-3, metadata=_weight("OMT-style near-field penalty (0: off)"))
    near_fraction: float = field(default=0.7, metadata=_help(
        "near = this x the nearest camera's distance to the capture centre"))
    far_weight: float = field(default=1e-4, metadata=_weight("far-background penalty (0: off)"))
    opacity_weight: float = field(default=1e-2, metadata=_weight(
        "mean ray opacity: what the backdrop can explain stays empty (0: off)"))
    tv_weight: float = field(default=0.0, metadata=_weight(
        "total variation of the raw density grid (squared neighbour differences)"))
    entropy_weight: float = field(default=1e-2, metadata=_weight(
        "mean binary entropy of the ray opacities: a ray is clear or opaque (0: off)"))
    distortion_weight: float = field(default=1e-2, metadata=_weight(
        "Mip-NeRF 360 distortion, t in capture-box diagonals (0: off)"))
    far_fraction: float = field(default=1.3, metadata=_help("far = this x the farthest camera's distance"))
    far_scale: float = field(default=0.05, metadata=_help("exponential scale, x the farthest camera's distance"))
    occupancy_alpha: float = field(default=1e-4, metadata=_help(
        "cells below this opacity per sample (a tenth of the start) are skipped"))
    warmup: int = field(default=100, metadata=_help("first-stage iterations before any cell is skipped"))
    occupancy_every: int = field(default=50, metadata=_help("iterations between occupancy updates"))
    crop_alpha: float = field(default=0.05, metadata=_help(
        "the next stage's box holds the nodes above this opacity per voxel"))
    crop_margin: float = field(default=3.0, metadata=_help("voxels of the finished stage around them"))
    seed: int = field(default=0, metadata=_help("ray-batch seed"))

    def __post_init__(self):
        if not self.stages or any(s.voxels < 4 or s.iterations < 1 for s in self.stages):
            raise InputError("expected at least one stage of >= 4 voxels and >= 1 iteration", parameter="stages")
        check_fields(self)
        for name in ("samples_per_voxel", "lr", "backdrop_lr"):
            if not getattr(self, name) > 0:
                raise InputError(f"expected > 0, got {getattr(self, name)}", parameter=name)
        if self.backdrop_size is not None and (len(self.backdrop_size) != 2 or min(self.backdrop_size) < 1):
            raise InputError(f"expected None or two positive counts, got {self.backdrop_size}",
                             parameter="backdrop_size")
        for f in FIT_WEIGHTS:
            if getattr(self, f) < 0:
                raise InputError(f"expected >= 0, got {getattr(self, f)}", parameter=f)


FIT_WEIGHTS = tuple(name for name, f in FitConfig.__dataclass_fields__.items() if f.metadata.get("weight"))


@dataclass(frozen=True)
class SynthOptions:
    """How ``capture.synth.synthesize`` renders a rig: ``views`` training and ``held_out`` test cameras, square
    images of ``size`` pixels with ``supersample`` x ``supersample`` rays per pixel, backdrop clutter from
    ``seed``."""

    views: int = field(default=20, metadata={"help": "training cameras", "min": 1})
    held_out: int = field(default=4, metadata={"help": "held-out cameras for the metrics", "min": 0})
    size: int = field(default=128, metadata={"help": "image width = height in pixels", "min": 1})
    supersample: int = field(default=3, metadata={"help": "rays per pixel side", "min": 1})
    seed: int = field(default=0, metadata={"help": "backdrop clutter seed"})

    def __post_init__(self):
        check_fields(self)
