"""Bench group "monodromy": the compiled monodromy fallback of the Floquet multipliers.

The case of issue 29: the road-driven ``quarter-car-2dof`` at H = 1, w 5-90 rad/s, where
Hill's multipliers fail Liouville's check at most points and the monodromy matrix decides.
Rows, each against a baseline measured in the same run:

- the H = 1 curve (``qvsym.frc``, stability, folds and peaks) against the same curve at
  H = 7 (issue goal: the H = 1 curve costs at most 2x the H = 7 one, ratio >= 0.5);
- the same H = 1 curve with the compiled path switched off (every fallback on scipy's DOP853
  with a Python right-hand side, the path before issue 29), not in ``--quick``;
- the monodromy matrix per point at the curve's fallback points: compiled (all points in one
  call, as ``floquet_multipliers_batch`` does; and one call per point, as the bifurcation
  location does) against scipy's DOP853 at the fallback's rtol 1e-10, with the largest
  multiplier difference.
"""

from __future__ import annotations

import time
from unittest import mock

import numpy as np

from . import Row, timeit
from .frc import set_distance

GROUP = "monodromy"
MODEL = "quarter-car-2dof"
OMEGA = (5.0, 90.0)


def _best(fn, repeat):
    """(best seconds of ``repeat`` calls, the last result)."""
    out = []
    seconds = timeit(lambda: out.append(fn()), min_time=0.0, repeat=repeat)
    return seconds, out[-1]


def _curve(H):
    import logging

    import qvsym

    log = logging.getLogger("qvsym.hb.frc")
    level = log.level
    log.setLevel(logging.ERROR)   # the H = 1 truncation warning is the point of the case
    try:
        return qvsym.frc(MODEL, omega=OMEGA, harmonics=H)
    finally:
        log.setLevel(level)


def _scipy_only():
    """The compiled monodromy reported unavailable: every fallback takes the scipy path."""
    import qvsym.hb.monodromy as compiled

    return mock.patch.object(compiled, "unavailable_reason", lambda time_module: "bench baseline: the scipy path")


def _fallback_points(curve, system, count):
    """Up to ``count`` points of the curve whose Hill multipliers fail Liouville's check and
    whose orbit the scipy path integrates."""
    from qvsym.hb.stability import floquet_multipliers_batch

    params = np.repeat(np.asarray(system.params, dtype=float)[:, None], len(curve), axis=1)
    J = np.array([system.jacobian(curve.Q[:, k], curve.omega[k])[0] for k in range(len(curve))])
    _, methods = floquet_multipliers_batch(system, curve.Q, curve.omega, params, J)
    chosen = [k for k, m in enumerate(methods) if m == "monodromy"]
    return np.array(chosen[::max(1, len(chosen) // count)][:count], dtype=int), methods


def run(quick: bool):
    import qvsym
    from qvsym.hb.monodromy import monodromy_many, orbit_monodromy, scipy_monodromy

    repeat = 1 if quick else 3
    rows = []
    _curve(1), _curve(7)                                    # generate and compile first
    t7, c7 = _best(lambda: _curve(7), repeat)
    t1, c1 = _best(lambda: _curve(1), repeat)
    system = qvsym.harmonic_system(MODEL, 1)
    pick, methods = _fallback_points(c1, system, 12 if quick else 40)
    counts = {m: methods.count(m) for m in sorted(set(methods))}
    rows.append(Row(GROUP, f"{MODEL} H=1 curve (w {OMEGA[0]:g}-{OMEGA[1]:g}) with monodromy fallback vs H=7 curve",
                    t1, "s", t7, "same curve at H = 7", t7 / t1,
                    {"points_h1": len(c1), "points_h7": len(c7), "fallbacks_h1": c1.stability_fallbacks,
                     "methods_h1": counts, "goal_ratio": 0.5, "message_h1": c1.message}))
    if not quick:
        with _scipy_only():
            t0 = time.perf_counter()
            old = _curve(1)
            t_old = time.perf_counter() - t0
        rows.append(Row(GROUP, f"{MODEL} H=1 curve: compiled monodromy fallback vs scipy DOP853 fallback", t1, "s",
                        t_old, "the same curve with every fallback on scipy (before issue 29)", t_old / t1,
                        {"h7_curve_s": t7, "scipy_curve_vs_h7": t_old / t7,
                         "same_stable_flags": bool(np.array_equal(old.stable, c1.stable))}))
    Q, w = c1.Q[:, pick], c1.omega[pick]
    params = np.repeat(np.asarray(system.params, dtype=float)[:, None], pick.size, axis=1)
    monodromy_many(system, Q, w, params)                    # compiled once
    t_batch, batch = _best(lambda: monodromy_many(system, Q, w, params), repeat)
    t_single, _ = _best(lambda: [orbit_monodromy(system, Q[:, m], w[m]) for m in range(pick.size)], repeat)
    t0 = time.perf_counter()
    ref = [scipy_monodromy(system, Q[:, m], w[m], rtol=1e-10) for m in range(pick.size)]
    t_scipy = time.perf_counter() - t0
    worst = max(set_distance(a.multipliers, b.multipliers) for a, b in zip(batch, ref))
    steps = [b.steps for b in batch]
    per = pick.size
    rows.append(Row(GROUP, f"{MODEL} H=1: compiled vs scipy monodromy per point ({per} fallback points, one call)",
                    t_batch / per, "s", t_scipy / per, "scipy DOP853 rtol 1e-10, Python right-hand side",
                    t_scipy / t_batch, {"max_multiplier_difference": worst, "median_steps_per_period":
                                        float(np.median(steps)), "max_error_estimate": max(b.error for b in batch)}))
    rows.append(Row(GROUP, f"{MODEL} H=1: compiled (one call per point) vs scipy monodromy per point",
                    t_single / per, "s", t_scipy / per, "scipy DOP853 rtol 1e-10, Python right-hand side",
                    t_scipy / t_single, {}))
    return rows
