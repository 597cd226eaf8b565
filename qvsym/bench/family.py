"""Bench group "family": a family of frequency responses, batched against single calls.

The issue's case: 64 FRCs of quarter-vehicle (c1 from 150 to 800 N s/m, me = 1.5 kg m,
H = 7, w 0.5 .. 25 rad/s, stability and location on), ``qvsym.frc_family`` (all members in
the same compiled calls) against 64 calls of ``qvsym.frc`` in the same run; ratio = single
calls / batched (issue goal: at least 8), with the largest difference between a batched
member and its single trace (``extra``; goal 1e-9). Quick: 8 members.

``extra`` also says where the time goes: the cost per point of single and batched calls, and
the time a member saves by being traced in the batch. A single ``qvsym.frc`` already runs the
compiled core and the batched multipliers over all its points, so what batching can still
save is the cost per call that does not scale with the points.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from . import Row
from .frc import differences

GROUP = "family"


def run(quick=False):
    import qvsym

    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    B = 8 if quick else 64
    values = np.linspace(150.0, 800.0, B)
    omega, H = (0.5, 25.0), 7
    log = logging.getLogger("qvsym.hb.frc")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        qvsym.frc_family(model, vary={"c1": values[:2]}, omega=omega, harmonics=H)  # warm
        t0 = time.perf_counter()
        study = qvsym.frc_family(model, vary={"c1": values}, omega=omega, harmonics=H)
        t_batch = time.perf_counter() - t0
        t0 = time.perf_counter()
        singles = [qvsym.frc(model.with_params(c1=float(v)), omega=omega, harmonics=H) for v in values]
        t_single = time.perf_counter() - t0
    finally:
        log.setLevel(level)
    worst = {}
    for a, b in zip(study.items, singles):
        for key, value in differences(a, b).items():
            worst[key] = max(worst.get(key, 0.0), value)
    points = int(sum(len(c) for c in singles))
    # where a single call's time goes: the part a batch can save is what does not scale with
    # the points (set-up, start, Python per call); the rest (Hill eigenvalues, truncation
    # estimate, location) costs the same per point batched or not
    extra = {"members": B, "points": points, "status": study.status, "goal": 8.0,
             "single_ms_per_call": 1e3 * t_single / B, "single_us_per_point": 1e6 * t_single / points,
             "batched_us_per_point": 1e6 * t_batch / points,
             "saved_ms_per_member": 1e3 * (t_single - t_batch) / B,
             **{f"max_difference_{k}": v for k, v in worst.items()}}
    return [Row(GROUP, f"{B} FRCs quarter-vehicle c1 150..800, me=1.5, H=7: frc_family vs {B} qvsym.frc calls",
                t_batch, "s", t_single, f"{B} single qvsym.frc calls", t_single / t_batch, extra)]
