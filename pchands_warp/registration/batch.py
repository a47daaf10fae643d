"""Many frames: one result folder per frame (``OUT/<frame stem>/``, the four outputs renamed into place
together), frames already done skipped (resumable), a frame that fails recorded (``OUT/<stem>.failed.json``,
replaced by its result when a later run succeeds) instead of stopping the batch.

- in order in this process, optionally as a sequence: each frame warm-started from the last (``temporal``
  term, shorter stages);
- or as Ray tasks (``ray``, ``pip install pchands_warp[ray]``), one CPU or GPU share each, on a local Ray or the
  cluster at an address; a task that raises is retried ``retries`` times before its failure is recorded.
"""

from __future__ import annotations

import json
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from pchands_warp.core.errors import InputError
from pchands_warp.registration.options import BatchOptions, RegisterOptions
from pchands_warp.registration.outputs import OUTPUT_NAMES, RegistrationSummary, save_registration, summary
from pchands_warp.registration.register import DEFAULT_STAGES, SEQUENCE_STAGES, register, with_stages
from pchands_warp.registration.targets import frame_landmarks, frame_paths
from pchands_warp.registration.template import Template

RAY_LOCAL_CPUS_DEFAULT = None  # a local Ray takes every core unless told


@dataclass(frozen=True)
class BatchReport:
    """Frames registered (name -> summary), skipped (already done), failed (name -> error), and seconds."""

    registered: dict[str, RegistrationSummary] = field(default_factory=dict)
    skipped: tuple[str, ...] = ()
    failed: dict[str, str] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def frames(self) -> int:
        return len(self.registered) + len(self.skipped) + len(self.failed)

    def to_json(self) -> dict:
        return {"frames": self.frames, "registered": {name: s.to_json() for name, s in self.registered.items()},
                "skipped": list(self.skipped), "failed": dict(self.failed), "seconds": self.seconds}


def frame_dir(out: Path, frame: Path) -> Path:
    return Path(out) / frame.stem


def failure_path(out: Path, frame: Path) -> Path:
    return Path(out) / f"{frame.stem}.failed.json"


def is_done(out: Path, frame: Path) -> bool:
    """Whether every output of ``frame`` is in place."""
    folder = frame_dir(out, frame)
    return all((folder / name).is_file() for name in OUTPUT_NAMES)


def record_failure(out: Path, frame: Path, error: str) -> None:
    from pchands_warp.io.files import save_text_atomically

    save_text_atomically(failure_path(out, frame), json.dumps({"frame": str(frame), "error": error}, indent=2))


def register_frame(frame: str, template: Template, out: str, steps_scale: float = RegisterOptions.steps_scale,
                   device: str | None = None, init=None, stages=DEFAULT_STAGES, overwrite: bool = False):
    """Register one frame file to ``template`` (loaded once by the caller for all its frames) and write its
    folder; returns ``(summary, registration)``."""
    frame_path, out = Path(frame), Path(out)
    reg = register(template, frame_path, frame_landmarks(frame_path), stages=with_stages(stages, steps_scale),
                   init=init, device=device)
    paths = save_registration(reg, frame_dir(out, frame_path), overwrite=overwrite, inputs=[frame_path])
    failure_path(out, frame_path).unlink(missing_ok=True)
    return summary(reg, paths), reg


def _ray_task(frame: str, template_ref: str, out: str, steps_scale: float, device: str | None) -> RegistrationSummary:
    """One frame in a Ray worker: the template loaded in the task from its reference, the frame registered (its
    summary; the registration itself stays in the worker)."""
    from pchands_warp.registration.stage import load_template

    return register_frame(frame, load_template(template_ref), out, steps_scale, device, overwrite=True)[0]


def register_frames(source, template_ref: str, out, *, sequence: bool = False, ray_address: str | None = None,
                    use_ray: bool = False, retries: int = BatchOptions.retries,
                    steps_scale: float = RegisterOptions.steps_scale, device: str | None = None,
                    num_cpus: int | None = None, gpus_per_task: float = BatchOptions.gpus_per_task) -> BatchReport:
    """Register every frame of ``source`` (a folder or a sequence file) into ``out`` (module docstring). In this
    process the template ``template_ref`` is loaded once for all the frames; each Ray task loads it itself."""
    from pchands_warp.core.limits import check_steps_scale
    from pchands_warp.io.files import check_output_dir
    from pchands_warp.registration.stage import load_template

    start = time.perf_counter()
    if retries < 0:
        raise InputError(f"must be >= 0, got {retries}", parameter="retries")
    check_steps_scale(steps_scale, "steps_scale")
    frames = frame_paths(source)
    out = check_output_dir(out, frames, overwrite=True)
    out.mkdir(parents=True, exist_ok=True)
    registered, failed = {}, {}
    done = [is_done(out, frame) for frame in frames]
    skipped = tuple(frame.stem for frame, d in zip(frames, done) if d)
    todo = [frame for frame, d in zip(frames, done) if not d]
    if use_ray:
        if sequence:
            raise InputError("frames of a sequence run in order, one warm-starting the next; it does not combine "
                             "with Ray tasks (use_ray)", parameter="sequence")
        _run_ray(todo, template_ref, out, registered, failed, ray_address, retries, steps_scale, device, num_cpus,
                 gpus_per_task)
    elif todo:
        template = load_template(template_ref)
        previous = None
        for frame in todo:
            for attempt in range(retries + 1):
                try:
                    stages = SEQUENCE_STAGES if sequence and previous is not None else DEFAULT_STAGES
                    result, reg = register_frame(str(frame), template, str(out), steps_scale, device,
                                                 init=previous if sequence else None, stages=stages, overwrite=True)
                    registered[frame.stem] = result
                    previous = reg
                    break
                except Exception as err:  # a frame's failure of any kind is recorded, the batch goes on
                    if attempt == retries:
                        message = f"{type(err).__name__}: {err}"
                        record_failure(out, frame, message + "\n" + traceback.format_exc())
                        failed[frame.stem] = message
                        previous = None
    return BatchReport(registered, skipped, failed, time.perf_counter() - start)


def _run_ray(frames, template_ref, out, registered, failed, address, retries, steps_scale, device, num_cpus,
             gpus_per_task):
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, num_cpus=num_cpus if address is None else None, include_dashboard=False,
                 log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1 if not gpus_per_task else 0, num_gpus=gpus_per_task, max_retries=retries,
                          retry_exceptions=True)(_ray_task)
        pending = {task.remote(str(f), template_ref, str(out), steps_scale, device): f for f in frames}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            frame = pending.pop(done[0])
            try:
                registered[frame.stem] = ray.get(done[0])
            except Exception as err:  # RayTaskError wraps the worker's exception; record it, go on
                cause = getattr(err, "cause", None) or err
                message = f"{type(cause).__name__}: {cause}".splitlines()[0]
                record_failure(out, frame, str(err))
                failed[frame.stem] = message
    finally:
        if started_here:
            ray.shutdown()
