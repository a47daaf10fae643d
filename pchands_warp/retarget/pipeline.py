"""One retargeting run as the command runs it: kinematic retargeting, optional refinement and replay, metrics."""

from __future__ import annotations

from dataclasses import dataclass, field

from pchands_warp.core.errors import InputError
from pchands_warp.io.library import as_manipulator
from pchands_warp.retarget.contacts import CONTACT_ENTER, Contacts, fingertip_contacts
from pchands_warp.retarget.metrics import evaluate
from pchands_warp.retarget.motion import HandMotion
from pchands_warp.retarget.objects import ObjectGeometry
from pchands_warp.retarget.options import RetargetOptions
from pchands_warp.retarget.refine import Refinement, RefineWeights, refine
from pchands_warp.retarget.replay import GRIP, replay
from pchands_warp.retarget.solve import Retargeted, retarget


@dataclass
class RetargetRun:
    motion: HandMotion
    kinematic: Retargeted
    obj: ObjectGeometry | None = None
    human: Contacts | None = None
    refinement: Refinement | None = None
    sim: dict | None = None
    record: object = None
    metrics: dict = field(default_factory=dict)

    @property
    def final(self) -> Retargeted:
        return self.refinement.retargeted if self.refinement is not None else self.kinematic


def run(motion: HandMotion, manipulator, method: str = RetargetOptions.method, human=None,
        refine_steps: int | None = None, sim: bool = False, contact_enter: float = CONTACT_ENTER,
        weights: RefineWeights | None = None, grip: float = GRIP, device: str | None = None,
        progress: bool = False) -> RetargetRun:
    """Retarget ``motion`` onto ``manipulator``; ``refine_steps`` refines (RoboEdit supp. §A.2) and ``sim`` replays in
    Newton, both with the motion's object; ``human``: the hand that made the motion (default: the motion's ``hand``,
    as ``retarget`` says). ``metrics`` holds every figure the command prints."""
    m = as_manipulator(manipulator)
    if (refine_steps or sim) and motion.object is None:
        raise InputError(f"{motion.source}: refine_steps and sim need the motion's object ('object', "
                         "'object_pose')")
    kinematic = retarget(motion, m, method, human=human, device=device)
    out = RetargetRun(motion, kinematic)
    if motion.object is not None:
        out.obj = ObjectGeometry.load(motion.object, motion.object_pose, device)
        out.human = fingertip_contacts(out.obj, motion.fingertips, contact_enter)
    frames = len(motion)
    metrics = {"motion": motion.source, "manipulator": m.name, "method": method, "frames": frames, "fps": motion.fps,
               "object": motion.object, "kinematic": evaluate(kinematic, motion, out.obj, out.human),
               "seconds": {"retarget": kinematic.seconds}}
    if kinematic.maps is not None:
        metrics["maps"] = kinematic.maps.summary()
    if out.human is not None:
        metrics["human_contact_frames"] = out.human.active.sum(axis=0).tolist()
    if refine_steps:
        out.refinement = refine(kinematic, out.obj, out.human, weights, steps=refine_steps, device=device or "cpu",
                                progress=progress)
        metrics["refined"] = evaluate(out.refinement.retargeted, motion, out.obj, out.human)
        metrics["refinement"] = out.refinement.summary()
        metrics["seconds"]["refine"] = out.refinement.seconds
    if sim:
        out.sim, out.record = replay(out.final, motion, out.human, grip, device=device, progress=progress)
        metrics["sim"] = out.sim
        metrics["seconds"]["sim"] = out.sim["loop_seconds"]
    metrics["frames_per_s"] = {k: frames / v for k, v in metrics["seconds"].items() if v > 0}
    out.metrics = metrics
    return out
