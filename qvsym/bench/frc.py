"""Bench group "frc": full amplitude-frequency curves by IHBM continuation.

Cases: the pyHarm tutorial Duffing curve (H = 7, w 0.01 .. 2.5) and the quarter-vehicle
primary resonance (H = 5, me = 1.5 kg m, w 0.2 .. 30). Each reports wall time, points and
Newton iterations, with the same curve by AFT as the in-run baseline. When pyharm-os
(``pyHarm``) is importable, it traces the tutorial curve in the same run: once with a step
giving a similar number of points, once with the step it needs for the peak and folds to
be within about 1e-5 of docs/references.md (qvsym locates them exactly); the ratio is
pyHarm time / qvsym time.
"""

from __future__ import annotations

import time

import numpy as np

from . import Row

PYHARM_REF = {"peak_a1": 1.781521, "peak_omega": 1.848864, "folds": (1.616438, 1.862976)}


def _best(fn, repeat):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _errors(curve):
    peak = curve.peak(1)
    folds = sorted(b.omega for b in curve.bifurcations if b.kind == "fold")
    fe = max(abs(a - b) for a, b in zip(folds, PYHARM_REF["folds"])) if len(folds) == 2 else float("nan")
    return {"peak_a1_error": abs(peak.amplitude - PYHARM_REF["peak_a1"]),
            "peak_omega_error": abs(peak.omega - PYHARM_REF["peak_omega"]), "fold_error": fe}


def _pyharm_run(ds_max, harmonics=7):
    """pyHarm's FRF of the tutorial case; returns (seconds, points, errors)."""
    import logging

    from pyHarm.Maestro import Maestro

    data = {
        "export": {"status": False},
        "analysis": {"FRF": {"study": "frf", "puls_inf": 0.01, "puls_sup": 2.5, "ds0": ds_max,
                             "ds_max": ds_max, "verbose": False}},
        "system": {"type": "Base", "nh": harmonics, "nti": 256},
        "substructures": {"sub": {"type": "substructure", "ndofs": 1,
                                  "matrix": {"M": np.array([[1.0]]), "K": np.array([[1.0]]),
                                             "C": np.array([[0.3]])}}},
        "connectors": {
            "cubic": {"type": "CubicSpring", "connect": {"sub": [0]}, "dirs": [0], "k": 1.0},
            "force": {"type": "CosinusForcing", "connect": {"sub": [0]}, "dirs": [0], "amp": 1.0},
        },
    }
    previous = logging.root.manager.disable
    logging.disable(logging.CRITICAL)
    try:
        t0 = time.perf_counter()
        maestro = Maestro(data)
        maestro.operate()
        seconds = time.perf_counter() - t0
    finally:
        logging.disable(previous)
    x = np.array([s.x for s in maestro.nls["FRF"].SolList])
    a1 = np.hypot(x[:, 1], x[:, 2])
    j = int(np.argmax(a1))
    w = x[:, -1]
    dw = np.diff(w)
    folds = sorted(w[i + 1] for i in range(len(dw) - 1) if dw[i] * dw[i + 1] < 0)
    fe = max(abs(a - b) for a, b in zip(folds, PYHARM_REF["folds"])) if len(folds) == 2 else float("nan")
    return seconds, len(x), {"peak_a1_error": abs(a1[j] - PYHARM_REF["peak_a1"]),
                             "peak_omega_error": abs(w[j] - PYHARM_REF["peak_omega"]), "fold_error": fe}


def run(quick=False):
    import qvsym

    repeat = 1 if quick else 3
    rows = []
    cases = [
        ("pyharm-tutorial H=7", "duffing", (0.01, 2.5), 7),
        ("quarter-vehicle H=5 me=1.5", qvsym.load_model("quarter-vehicle").with_params(me=1.5), (0.2, 30.0), 5),
    ]
    ours = {}
    for name, model, omega, H in cases:
        qvsym.frc(model, omega=omega, harmonics=H)  # warm the module imports
        t, curve = _best(lambda: qvsym.frc(model, omega=omega, harmonics=H), repeat)
        t_nostab, _ = _best(lambda: qvsym.frc(model, omega=omega, harmonics=H, stability=False), repeat)
        t_aft, _ = _best(lambda: qvsym.frc(model, omega=omega, harmonics=H, method="aft"), 1)
        extra = {"points": len(curve), "newton_iterations": curve.newton_iterations,
                 "folds": [round(b.omega, 6) for b in curve.bifurcations if b.kind == "fold"],
                 "seconds_without_stability": round(t_nostab, 4)}
        if name.startswith("pyharm"):
            extra.update(_errors(curve))
        ours[name] = t
        rows.append(Row("frc", f"{name}: full curve, stability, located folds", t, "s", t_aft,
                        "same curve by AFT", t_aft / t, extra))
    try:
        import pyHarm  # noqa: F401
    except ImportError:
        rows.append(Row("frc", "pyharm-os peer", float("nan"), "s", None, "pyharm-os not installed", None,
                        {"note": "pip install pyharm-os==1.2.2 to compare"}))
        return rows
    t_ref = ours["pyharm-tutorial H=7"]
    _pyharm_run(0.05)  # first call compiles (jax/numba); not counted
    for ds_max, label in ((0.05, "similar point count"), (0.005, "step needed for ~1e-5 peak and folds")):
        if quick and ds_max < 0.05:
            continue
        seconds, points, errors = _pyharm_run(ds_max)
        rows.append(Row("frc", f"pyharm-tutorial H=7: pyharm-os 1.2.2, ds_max {ds_max} ({label})", t_ref, "s",
                        seconds, "pyharm-os", seconds / t_ref, dict(errors, points=points)))
    return rows
