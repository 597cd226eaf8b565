"""Bench group "piecewise": the bump-stop curve of issue 27 by the exact piecewise projection.

x'' + 0.05 x' + x + 20 max(0, x - 0.5) = 0.1 cos(w t), w 0.5 .. 2, H = 15 (7 when quick),
stability and location on. Rows, each against a baseline measured in the same run:

- ``qvsym.frc`` (method "auto", which picks the exact projection, compiled) against the
  closed-form Duffing curve of the same range and H (the preset; issue goal: the bump stop
  within 5x of it, ratio = Duffing time / bump-stop time >= 0.2);
- the same bump-stop curve by AFT with 1024 samples (``method="aft"``): its time, whether it
  completes, and how many folds it reports (the exact curve has two; a sampled switch puts
  a kink into the residual each time a contact instant crosses a sample, spurious folds);
- the first call in a fresh cache (the switched-force module generated and its projection
  compiled by numba), reported apart.
"""

from __future__ import annotations

import logging
import os
import tempfile
import time

from . import Row

GROUP = "piecewise"


def bump_stop_model():
    """The issue's bump-stop oscillator (written as a new user would)."""
    import qvsym

    return qvsym.Model(name="bump-stop", coordinates=("x",),
                       parameters=(("c", 0.05), ("kb", 20.0), ("g", 0.5), ("F", 0.1)),
                       kinetic="x_dot**2/2", potential="x**2/2 + kb*Max(0, x - g)**2/2",
                       dissipation="c*x_dot**2/2", forces=(("x", "F*cos(w*t)"),))


def _quiet(fn):
    log = logging.getLogger("qvsym.hb.frc")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        return fn()
    finally:
        log.setLevel(level)


def _best(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _first_call(model, omega, H):
    import qvsym

    saved = os.environ.get("QVSYM_CACHE_DIR")
    with tempfile.TemporaryDirectory() as fresh:
        os.environ["QVSYM_CACHE_DIR"] = fresh
        try:
            t0 = time.perf_counter()
            _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H))
            return time.perf_counter() - t0
        finally:
            if saved is None:
                del os.environ["QVSYM_CACHE_DIR"]
            else:
                os.environ["QVSYM_CACHE_DIR"] = saved


def _folds(curve):
    return [round(b.omega, 5) for b in curve.bifurcations if b.kind == "fold"]


def run(quick=False):
    import qvsym
    from qvsym.errors import ConvergenceError

    H = 7 if quick else 15
    omega = (0.5, 2.0)
    repeat = 1 if quick else 3
    model = bump_stop_model()
    first = None if quick else _first_call(model, omega, H)
    _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H))                      # warm
    _quiet(lambda: qvsym.frc("duffing", omega=omega, harmonics=H))
    t, curve = _best(lambda: _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H)), repeat)
    t_duff, duff = _best(lambda: _quiet(lambda: qvsym.frc("duffing", omega=omega, harmonics=H)), repeat)
    extra = {"method": curve.method, "points": len(curve), "folds": _folds(curve), "status": curve.message,
             "duffing_points": len(duff), "per_point_ratio": round((t_duff / len(duff)) / (t / len(curve)), 3),
             "goal_ratio": 0.2, "first_call_fresh_cache_s": None if first is None else round(first, 2)}
    rows = [Row(GROUP, f"bump-stop H={H}: exact piecewise projection (auto) vs closed-form Duffing curve", t, "s",
                t_duff, "closed-form Duffing, same range and H", t_duff / t, extra)]
    samples = 256 if quick else 1024
    t0 = time.perf_counter()
    try:
        aft = _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H, method="aft", samples=samples))
        aft_extra = {"complete": aft.success, "points": len(aft), "folds": len(_folds(aft)), "status": aft.message}
    except ConvergenceError as exc:  # fallback: the failure is the measurement, reported in the row
        part = exc.partial
        aft_extra = {"complete": False, "error": str(exc).splitlines()[0],
                     "points": 0 if part is None else len(part), "folds": 0 if part is None else len(_folds(part))}
    t_aft = time.perf_counter() - t0
    aft_extra["samples"] = samples
    rows.append(Row(GROUP, f"bump-stop H={H}: exact piecewise projection vs AFT with {samples} samples", t, "s",
                    t_aft, f"AFT, {samples} samples", t_aft / t, aft_extra))
    return rows
