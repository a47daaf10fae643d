"""`pchands profile synergy`: the anchor data set (sampling and FK timed apart) and encode/decode throughput.

The FK row is timed against a per-manipulator loop of the same kernel (one launch each) in the same run.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator

from pchands_warp.io.library import bundled_manipulators, load_manipulator
from pchands_warp.kinematics.fk import fk, fk_many
from pchands_warp.profiling.options import SynergyProfile
from pchands_warp.synergy.data import raw_anchors, sample_configurations


def profile_synergy(samples: int = SynergyProfile.samples, model=None, batch: int = 1000,
                    seed: int = 0) -> Iterator[dict]:
    """Yields rows as soon as each is measured: data-set sampling, one-launch FK vs per-manipulator launches, and
    (with a model) encode and decode."""
    ms = [load_manipulator(n) for n in (model.names if model else bundled_manipulators())]
    start = time.perf_counter()
    configs = sample_configurations(ms, samples, seed)
    yield {"what": f"farthest-point sampling, {len(ms)} x {samples}", "seconds": time.perf_counter() - start}
    raw_anchors(ms, [c[:10] for c in configs], device="cpu")  # kernel load and model upload outside the timing
    for m, q in zip(ms, configs):
        fk(m, q[:10], device="cpu")
    start = time.perf_counter()
    fk_many(list(zip(ms, configs)), device="cpu")
    one = time.perf_counter() - start
    start = time.perf_counter()
    for m, q in zip(ms, configs):
        fk(m, q, device="cpu")
    loop = time.perf_counter() - start
    yield {"what": f"anchors, {len(ms)} x {samples}, one FK launch", "seconds": one, "vs": loop / one,
           "baseline": "one launch per manipulator"}
    if model is not None:
        i = max(range(len(model.names)), key=lambda j: model.manipulators[j].dof)  # the hardest IK
        name = model.names[i]
        q = model.manipulators[i].sample(batch, seed=seed + 1)
        model.encode(name, q[:2])
        start = time.perf_counter()
        s = model.encode(name, q)
        enc = time.perf_counter() - start
        yield {"what": f"encode {name}, batch {batch}", "seconds": enc, "per_s": batch / enc}
        start = time.perf_counter()
        model.decode(name, s)
        dec = time.perf_counter() - start
        yield {"what": f"decode {name} (IK, 40 iterations), batch {batch}", "seconds": dec, "per_s": batch / dec}


def format_synergy_rows(rows: Iterable[dict]) -> Iterator[str]:
    """The table's lines: the header first, then one line per row as ``rows`` yields it."""
    yield f"{'what':<52} {'seconds':>9} {'per second':>12} {'speed-up':>9}"
    for r in rows:
        per = f"{r['per_s']:>12,.0f}" if "per_s" in r else " " * 12
        vs = f"{r['vs']:>8.1f}x" if "vs" in r else ""
        yield f"{r['what']:<52} {r['seconds']:>9.3f} {per} {vs}"
