"""Bench group "steady_states": every solution at one frequency, and the complete response of the isola model.

Cases:

- ``solutions`` of the Duffing oscillator (c = 0.1, F = 0.3) at w = 1.5 rad/s, H = 5 (three
  coexisting solutions: homotopy at H0 = 1, lifted to H = 5, deflated multistart), against
  the plain ``frc`` over 0.5 .. 2.5 rad/s at the same H (which shows the three as crossings of
  one folded curve); ratio = frc time / solutions time.
- the complete response of the isola example (:data:`qvsym.steady_states.example.ISOLA_EXAMPLE`,
  H = 5, 0.8 .. 1.3 rad/s) against the plain ``frc`` of the same range: the times, and the
  branches and solutions at 1.05 rad/s each finds; ratio = frc time / complete time (below
  one: completeness costs that factor).
- the same complete response with the parameter homotopy in w (one total-degree solve at a
  complex frequency, then every sample by tracking) against a total-degree homotopy per sample
  (``parameter_homotopy=False``, the method before); ratio = per-sample time / parameter time.
- ``solutions`` of the 2-DOF exciter car (``quarter-car-2dof-exciter``) at one frequency,
  H = 3 (homotopy at H0 = 1: 729 paths), against its plain ``frc`` at H = 3 (skipped with
  ``--quick``).
"""

from __future__ import annotations

import time

import numpy as np

from . import Row

#: the 2-DOF exciter car's row: one frequency (rad/s) and the plain frc range around it
EXCITER_FREQUENCY = 10.0
EXCITER_RANGE = (5.0, 20.0)


def _crossings(curve, w):
    """Times the branch passes w (a point exactly at w counts once, with the side above)."""
    side = np.asarray(curve.omega) >= w
    return int(np.sum(side[:-1] != side[1:]))


def run(quick=False):
    import qvsym
    from qvsym.steady_states.complete import complete_frc
    from qvsym.steady_states.example import ISOLA_EXAMPLE

    rows = []
    duffing = qvsym.load_model("duffing").with_params(c=0.1, F=0.3)
    w, H = 1.5, 5
    qvsym.solutions(duffing, w, harmonics=H)   # warm: modules, compilation
    t0 = time.perf_counter()
    states = qvsym.solutions(duffing, w, harmonics=H)
    t_sol = time.perf_counter() - t0
    qvsym.frc(duffing, (0.5, 2.5), harmonics=H)
    t0 = time.perf_counter()
    curve = qvsym.frc(duffing, (0.5, 2.5), harmonics=H)
    t_frc = time.perf_counter() - t0
    ev = states.evidence
    rows.append(Row("steady", f"solutions duffing w={w} H={H} ({len(states)} found)", t_sol, "s", t_frc,
                    "plain frc 0.5..2.5", t_frc / t_sol,
                    {"solutions": len(states), "frc_crossings": _crossings(curve, w), "paths": ev.paths,
                     "at_infinity": ev.at_infinity, "failed": ev.failed, "second_net_only": ev.second_net_only}))
    ex = ISOLA_EXAMPLE
    model, lo_hi, H, w = ex["model"](), ex["omega"], ex["harmonics"], ex["frequency"]
    qvsym.frc(model, lo_hi, harmonics=H)
    t0 = time.perf_counter()
    plain = qvsym.frc(model, lo_hi, harmonics=H)
    t_plain = time.perf_counter() - t0
    t0 = time.perf_counter()
    full = complete_frc(model, lo_hi, harmonics=H, samples=3 if quick else 5)
    t_full = time.perf_counter() - t0
    at_w = full.counts[np.isclose(full.samples, w)]
    rows.append(Row("steady", f"complete frc isola H={H} ({len(full.branches)} branches, {len(full.isolas)} isola)",
                    t_full, "s", t_plain, "plain frc same range", t_plain / t_full,
                    {"branches": len(full.branches), "isolas": len(full.isolas), "samples": len(full.samples),
                     "rounds": full.rounds, "solutions_at_1.05": int(at_w[0]) if at_w.size else None, "plain_at_1.05": _crossings(plain, w),
                     "status": full.message}))
    t0 = time.perf_counter()
    each = complete_frc(model, lo_hi, harmonics=H, samples=3 if quick else 5, parameter_homotopy=False)
    t_each = time.perf_counter() - t0
    rows.append(Row("steady", f"complete frc isola H={H}: parameter homotopy in w ({len(full.branches)} branches)",
                    t_full, "s", t_each, f"total degree per sample ({len(each.branches)} branches)", t_each / t_full,
                    {"samples": len(full.samples), "samples_per_sample_homotopy": len(each.samples),
                     "same_branches": len(each.branches) == len(full.branches)}))
    if not quick:
        rows.append(_two_dof())
    return rows


def _two_dof():
    import qvsym

    car = qvsym.load_model("quarter-car-2dof-exciter")
    w, H = EXCITER_FREQUENCY, 3
    t0 = time.perf_counter()
    states = qvsym.solutions(car, w, harmonics=H)
    t_sol = time.perf_counter() - t0
    t0 = time.perf_counter()
    curve = qvsym.frc(car, EXCITER_RANGE, harmonics=H)
    t_frc = time.perf_counter() - t0
    ev = states.evidence
    return Row("steady", f"solutions 2-dof exciter car w={w} H={H} ({len(states)} found)", t_sol, "s", t_frc,
               f"plain frc {EXCITER_RANGE[0]}..{EXCITER_RANGE[1]}", t_frc / t_sol,
               {"solutions": len(states), "stable": int(np.sum(states.stable)), "frc_crossings": _crossings(curve, w),
                "paths": ev.paths, "finite": ev.finite, "at_infinity": ev.at_infinity, "failed": ev.failed,
                "status": states.message})
