"""Targets in and state out of a simulation, on the device: every control tick's joint targets are uploaded once
before the run, and each tick's body poses, joint coordinates, contact forces and divergence flag are written
into device histories indexed by a device-side tick counter (so one captured CUDA graph serves every tick, and
the host reads the record once at the end)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from pchands_warp.kernels import collision as kernels

NO_BAD_BODY = np.iinfo(np.int32).max


@dataclass
class DeviceHistory:
    tick: wp.array  # [1] int: states recorded so far (the next record's row)
    targets: wp.array  # [ticks, worlds * coords] joint targets per tick
    body_q: wp.array  # [ticks + 1, worlds * bodies] transform
    joint_q: wp.array  # [ticks + 1, worlds * coords]
    force: wp.array  # [ticks + 1, links] vec3 (empty without a contact sensor)
    first_bad: wp.array  # [ticks + 1] int: lowest body index with a NaN or exploding state, NO_BAD_BODY if none

    @classmethod
    def allocate(cls, targets: np.ndarray, bodies: int, coords: int, links: int, device: str) -> DeviceHistory:
        ticks = len(targets)
        return cls(wp.zeros(1, dtype=wp.int32, device=device),
                   wp.array(targets.reshape(ticks, -1).astype(np.float32), dtype=wp.float32, device=device),
                   wp.empty((ticks + 1, bodies), dtype=wp.transform, device=device),
                   wp.empty((ticks + 1, coords), dtype=wp.float32, device=device),
                   wp.zeros((ticks + 1, links), dtype=wp.vec3, device=device),
                   wp.full(ticks + 1, NO_BAD_BODY, dtype=wp.int32, device=device))

    def load_targets(self, control) -> None:
        """Set the joint targets of the current tick (launched inside the tick, before its steps)."""
        wp.launch(kernels.load_tick_targets, dim=self.targets.shape[1], inputs=[self.tick, self.targets],
                  outputs=[control.joint_target_q], device=self.tick.device)

    def record(self, state, forces, max_linear: float, max_angular: float) -> None:
        """Store the state at the current tick, flag divergence, and move to the next tick."""
        device = self.tick.device
        wp.launch(kernels.record_bodies, dim=self.body_q.shape[1], inputs=[self.tick, state.body_q, state.body_qd,
                  float(max_linear), float(max_angular)], outputs=[self.body_q, self.first_bad], device=device)
        wp.launch(kernels.record_values, dim=self.joint_q.shape[1], inputs=[self.tick, state.joint_q],
                  outputs=[self.joint_q], device=device)
        if forces is not None and self.force.shape[1]:
            wp.launch(kernels.record_vectors, dim=self.force.shape[1], inputs=[self.tick, forces],
                      outputs=[self.force], device=device)
        wp.launch(kernels.advance_tick, dim=1, inputs=[self.tick], device=device)

    def first_diverged(self, upto: int) -> int | None:
        """The first tick (≤ ``upto``) with a diverged body, or None (a small read: one int per tick)."""
        flags = self.first_bad[:upto + 1].numpy()
        bad = np.flatnonzero(flags != NO_BAD_BODY)
        return int(bad[0]) if len(bad) else None
