"""Resource estimates checked before large work starts: memory against what the device has free, simulated
time against a documented ceiling (both can be raised by the environment, named in every message), and a
registration's step scale against a fixed one."""

from __future__ import annotations

import os

import warp as wp

from pchands_warp.core.device import init_warp
from pchands_warp.core.errors import DeviceError, InputError

ENV_MEMORY = "PCHANDS_MEMORY_LIMIT_GB"  # overrides the memory available to one request
ENV_SIM_SECONDS = "PCHANDS_MAX_SIM_SECONDS"
MAX_SIM_SECONDS = 600.0  # simulated seconds per run, unless raised by the environment
MEMORY_FRACTION = 0.8  # of the free memory one request may plan to use
GRASP_BYTES_PER_POINT = 256  # per grasp candidate and link-surface point: positions, queries, gradients, Adam state
FIT_BYTES_PER_SAMPLE = 128  # per ray sample of a field-fit step: point, t, delta, ray, sigma, colour, weights, grads
FIT_BYTES_PER_RAY = 64  # per ray of a field-fit step: its index, origin, direction, backdrop lookup, colour, loss


def _gb(n: float) -> str:
    return f"{n / 2 ** 30:.1f} GiB"


def available_bytes(device: str) -> int:
    """Free memory of ``device`` (the CPU's available RAM; a CUDA device's free memory), or the override."""
    if os.environ.get(ENV_MEMORY):
        return int(float(os.environ[ENV_MEMORY]) * 2 ** 30)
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
                          f"smaller size, or set {ENV_MEMORY} to the GiB you allow", parameter=parameter)


def check_batch(manipulator, n: int, device: str | None, what: str) -> None:
    """FK of ``n`` configurations: inputs, frame poses, points and the copy back to the host."""
    from pchands_warp.core.device import resolve_device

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
    limit = float(os.environ.get(ENV_SIM_SECONDS, MAX_SIM_SECONDS))
    if duration > limit:
        raise InputError(f"{what}: {duration:g} s of simulated time exceeds the {limit:g} s limit; shorten it, or "
                         f"set {ENV_SIM_SECONDS}")
