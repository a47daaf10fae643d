"""Resource estimates checked before large work starts: memory against what the device has free, simulated
time against a documented ceiling, and a registration's step scale against a fixed one.

The first two are one ``Limits`` object the process sets once (``set_limits``); a library user who never sets
it gets the defaults (``Limits()``), or opts into the environment with ``set_limits(Limits.from_environment())``,
as the ``pchands`` command does. Every refusal says how to raise the limit: the environment variable where the
limits came from it, else ``set_limits``.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping

import warp as wp

from pchands_warp.core.device import init_warp, resolve_device
from pchands_warp.core.errors import DeviceError, InputError

ENV_MEMORY = "PCHANDS_MEMORY_LIMIT_GB"  # the memory (GiB) one request may plan on, instead of what the device has free
ENV_SIM_SECONDS = "PCHANDS_MAX_SIM_SECONDS"
MAX_SIM_SECONDS = 600.0  # simulated seconds per run, unless raised
MEMORY_FRACTION = 0.8  # of the free memory one request may plan to use
GRASP_BYTES_PER_POINT = 256  # per grasp candidate and link-surface point: positions, queries, gradients, Adam state
FIT_BYTES_PER_SAMPLE = 128  # per ray sample of a field-fit step: point, t, delta, ray, sigma, colour, weights, grads
FIT_BYTES_PER_RAY = 64  # per ray of a field-fit step: its index, origin, direction, backdrop lookup, colour, loss


@dataclasses.dataclass(frozen=True)
class Limits:
    """The process's resource limits. ``memory_bytes``: the memory one request may plan on (``MEMORY_FRACTION``
    of it), instead of what the device has free (None); ``max_sim_seconds``: simulated seconds per run;
    ``from_environment_variables``: whether they were read from the environment (refusals then name its
    variables)."""

    memory_bytes: int | None = None
    max_sim_seconds: float = MAX_SIM_SECONDS
    from_environment_variables: bool = False

    def __post_init__(self):
        if self.memory_bytes is not None and not self.memory_bytes > 0:
            raise InputError(f"expected a positive number of bytes or None, got {self.memory_bytes}",
                             parameter="memory_bytes")
        if not self.max_sim_seconds > 0:
            raise InputError(f"expected a positive number of seconds, got {self.max_sim_seconds}",
                             parameter="max_sim_seconds")

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None) -> Limits:
        """The defaults, with ``$PCHANDS_MEMORY_LIMIT_GB`` (GiB) and ``$PCHANDS_MAX_SIM_SECONDS`` where set."""
        environ = os.environ if environ is None else environ

        def number(name: str, unit: str) -> float | None:
            text = environ.get(name, "").strip()
            if not text:
                return None
            try:
                value = float(text)
            except ValueError:
                value = float("nan")
            if not value > 0 or value == float("inf"):
                raise InputError(f"{name}: expected a positive number of {unit}, got '{text}'")
            return value

        gib, seconds = number(ENV_MEMORY, "GiB"), number(ENV_SIM_SECONDS, "seconds")
        return cls(memory_bytes=None if gib is None else int(gib * 2 ** 30),
                   max_sim_seconds=MAX_SIM_SECONDS if seconds is None else seconds, from_environment_variables=True)

    def raise_hint(self, field: str) -> str:
        """How to raise limit ``field`` ("memory_bytes" or "max_sim_seconds"), as a refusal ends."""
        if self.from_environment_variables:
            return {"memory_bytes": f"set {ENV_MEMORY} to the GiB you allow",
                    "max_sim_seconds": f"set {ENV_SIM_SECONDS}"}[field]
        return f"raise it with pchands_warp.core.limits.set_limits(Limits({field}=...))"


_limits = Limits()  # the process's limits: set once, by set_limits


def set_limits(limits: Limits) -> Limits:
    """Make ``limits`` the process's limits; returns the ones they replace."""
    global _limits
    if not isinstance(limits, Limits):
        raise InputError(f"expected a Limits, got {type(limits).__name__}", parameter="limits")
    previous, _limits = _limits, limits
    return previous


def current_limits() -> Limits:
    """The process's limits: what ``set_limits`` set last, else the defaults."""
    return _limits


def _gb(n: float) -> str:
    return f"{n / 2 ** 30:.1f} GiB"


def available_bytes(device: str) -> int:
    """Free memory of ``device`` (the CPU's available RAM; a CUDA device's free memory), or the limits'
    ``memory_bytes`` where set."""
    memory = current_limits().memory_bytes
    if memory is not None:
        return int(memory)
    init_warp()
    if device.startswith("cuda"):
        return int(wp.get_device(device).free_memory)
    return int(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))


def check_memory(estimate: float, device: str, what: str, parameter: str | None = None) -> None:
    """Refuse work whose estimated memory exceeds what ``device`` has free (a ``DeviceError`` naming ``what``,
    and ``parameter``, the caller's parameter that sets the size, where one does)."""
    free = available_bytes(device)
    if estimate > MEMORY_FRACTION * free:
        raise DeviceError(f"{what}: needs about {_gb(estimate)} on {device}, which has {_gb(free)} free; use a "
                          f"smaller size, or {current_limits().raise_hint('memory_bytes')}", parameter=parameter)


def check_batch(manipulator, n: int, device: str | None, what: str) -> None:
    """FK of ``n`` configurations: inputs, frame poses, points and the copy back to the host."""
    per_config = 4 * (manipulator.dof + 7 * manipulator.n_frames + 3 * 31) * 2 + 8 * manipulator.dof
    check_memory(float(n) * per_config, resolve_device(device), f"{what} {n}")


def check_grasp_candidates(candidates: int, hull_points: int, device: str, what: str,
                           parameter: str | None = None) -> None:
    """Grasp optimisation of ``candidates`` at once: per candidate its link-surface points' world positions,
    distances, closest points and normals, their gradients and the optimiser's state (order of magnitude)."""
    check_memory(float(candidates) * hull_points * GRASP_BYTES_PER_POINT, device, f"{what} {candidates}", parameter)


def check_fit_rays(rays: int, samples_per_ray: int, device: str, what: str, parameter: str | None = None) -> None:
    """One field-fit step of ``rays`` rays with at most ``samples_per_ray`` samples each (the capture box's
    diagonal over the step: empty-space skipping only lowers it)."""
    check_memory(float(rays) * (samples_per_ray * FIT_BYTES_PER_SAMPLE + FIT_BYTES_PER_RAY), device, f"{what} {rays}",
                 parameter)


def check_images(count: int, width: int, height: int, what: str) -> None:
    """``count`` float64 RGB images and masks held on the host until they are written together."""
    check_memory(float(count) * width * height * 4 * 8, "cpu", f"{what} {count}")


MODEL_BYTES_PER_BODY = 16_384  # Newton model, states, control and contact buffers per body and world (measured order)


def check_worlds(worlds: int, bodies: int, device: str, what: str, parameter: str | None = None) -> None:
    """Replicating a scene of ``bodies`` bodies into ``worlds`` worlds."""
    check_memory(float(worlds) * bodies * MODEL_BYTES_PER_BODY, device, f"{what} {worlds}", parameter)


def check_records(worlds: int, ticks: int, floats_per_tick: int, device: str, what: str) -> None:
    """The simulation's per-tick records (and their targets) of every world, kept on ``device``."""
    check_memory(4.0 * worlds * (ticks + 1) * floats_per_tick, device, what)


MAX_STEPS_SCALE = 100.0  # times a registration's default Adam steps: about 1.5 h a human frame on 2 CPU cores


def check_steps_scale(scale: float, parameter: str) -> None:
    """``scale`` (the value of the caller's ``parameter``) in (0, ``MAX_STEPS_SCALE``]."""
    if not 0.0 < scale <= MAX_STEPS_SCALE:
        raise InputError(f"expected a number in (0, {MAX_STEPS_SCALE:g}], got {scale}", parameter=parameter)


def check_sim_time(duration: float, what: str) -> None:
    limits = current_limits()
    if duration > limits.max_sim_seconds:
        raise InputError(f"{what}: {duration:g} s of simulated time exceeds the {limits.max_sim_seconds:g} s limit; "
                         f"shorten it, or {limits.raise_hint('max_sim_seconds')}")
