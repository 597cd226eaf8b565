"""Bench group "torus": quasi-periodic motion computed by two-frequency harmonic balance
against the simulation that :func:`qvsym.classify` needs to tell it at one frequency.

Rows (quarter-car-2dof-exciter, cs = 200 N s/m, me = 2 kg m, harmonics (5, 3); the Neimark-
Sacker point from a frequency response over 74..79 rad/s, H = 5, computed outside the timings):

- one torus point at 75.8 rad/s (Newton on the two-frequency system from the branch's
  interpolation): wall time; baseline ``classify`` at 75.8 rad/s from rest, ratio classify / point;
- the torus branch from the lower Neimark-Sacker point over 74..78 rad/s: wall time;
  baseline the same classify, ratio classify / branch (above 1: the whole branch costs less
  than one classified frequency).
"""

from __future__ import annotations

import time

from . import Row

GROUP = "torus"


def _time(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run(quick: bool):
    from qvsym.dynamics.classify import classify
    from qvsym.hb.frc import frc
    from qvsym.model.catalog import load_model
    from qvsym.quasiperiodic.neimark_sacker import tori
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS

    model = load_model(NS["model"]).with_params(**NS["params"])
    w = NS["quasi_periodic_omega"]
    t_frc, curve = _time(lambda: frc(model, omega=(74.0, 79.0), harmonics=NS["harmonics"]))
    lower = min((b for b in curve.bifurcations if b.kind == "neimark-sacker"), key=lambda b: b.omega)
    t_branch, branch = _time(lambda: tori(model, lower, (74.0, 78.0), harmonics=(NS["harmonics"], 3)))
    t_point, torus = _time(lambda: branch.at(w))
    t_cls, c = _time(lambda: classify(model, w))
    common = {"frc_s": t_frc, "classify_motion": c.motion}
    return [
        Row(GROUP, f"one torus point at {w} rad/s (two-frequency HB, harmonics (5, 3))", t_point, "s",
            baseline=t_cls, baseline_name=f"classify at {w} rad/s from rest", ratio=t_cls / t_point,
            extra={**common, "rotation_number": torus.rotation_number, "spread_zs_m": torus.spread(0)}),
        Row(GROUP, f"torus branch 74..78 rad/s from the NS point at {lower.omega:.6g} rad/s ({len(branch)} points)",
            t_branch, "s", baseline=t_cls, baseline_name=f"classify at {w} rad/s from rest",
            ratio=t_cls / t_branch, extra={**common, "points": len(branch), "message": branch.message}),
    ]
