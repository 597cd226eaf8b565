"""Bench group "frc": the public ``qvsym.frc`` on full amplitude-frequency curves.

Rows, each against a baseline measured in the same run:

- the pyHarm tutorial Duffing curve (m = 1, c = 0.3, k = 1, k3 = 1, F = 1, H = 7,
  w 0.01 .. 2.5, default settings: stability, folds and peaks located), ``qvsym.frc`` against
  pyharm-os 1.2.2 (the ``bench`` extra) at a similar point count (its ds_max 0.05, about 150
  points) and at the step it needs for the peak and folds to be within about 1e-5 of
  docs/references.md; ratio = pyHarm time / qvsym time (issue goal: at least 10);
- the same curve on the reference path (``engine="python"``, the Python continuation loop
  with a full eigenvalue problem per point): ratio = reference / compiled, with the largest
  differences of the located peak, folds, points and multipliers (``extra``; goal 1e-9);
- the same curve by AFT (``method="aft"``) and the quarter-vehicle primary resonance
  (H = 5, me = 1.5 kg m, w 0.2 .. 30) against its AFT curve;
- the first call in a fresh cache (the closed form compiled to machine code), reported apart;
- the floor of the pyHarm curve: one Newton iteration of the compiled corrector (compiled
  residual + Jacobian + bordered solve, ``kernel.newton_floor``) against the same from
  Python, and the curve's time over (Newton iterations + points) such iterations;
- where the time of the pyHarm curve goes: the shares of the step loop, the multipliers, the
  location and the truncation estimate under cProfile.
"""

from __future__ import annotations

import logging
import os
import tempfile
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


#: two multipliers of one set closer than this (relative) to each other's conjugate are a pair
PAIR_TOLERANCE = 1e-10


def _reflect_lone(mu):
    """``mu`` with every multiplier that has no conjugate partner in its own set reflected to
    Im >= 0. Such a multiplier is real in exact arithmetic (the set of a real system is closed
    under conjugation); Hill's truncated problem represents it by exp(s T) of one exponent s
    of the family a + i (k w / 2v + delta) or of its conjugate, which tie in the selection, so
    two correct computations may return the two signs of the truncation artefact Im mu."""
    mu = np.asarray(mu, dtype=complex).copy()
    for i, m in enumerate(mu):
        gap = np.abs(mu - np.conj(m))
        gap[i] = np.abs(m - np.conj(m))
        partnered = np.any(np.delete(gap, i) <= PAIR_TOLERANCE * max(1.0, abs(m))) or \
            gap[i] <= PAIR_TOLERANCE * max(1.0, abs(m))
        if not partnered and m.imag < 0:
            mu[i] = np.conj(m)
    return mu


def set_distance(a, b):
    """Largest distance from a member of either set of numbers (multipliers) to the nearest
    member of the other: both ways, so a set with one multiplier twice and its conjugate
    missing is not equal to the right one. A multiplier without a conjugate partner in its
    set (a real one, up to the truncation of Hill's method) is compared by its reflection to
    Im >= 0 (:func:`_reflect_lone`), so the sign of its spurious imaginary part does not count;
    a missing partner of a complex pair still does."""
    gap = np.abs(_reflect_lone(a)[:, None] - _reflect_lone(b)[None, :])
    return max(float(np.max(np.min(gap, axis=1))), float(np.max(np.min(gap, axis=0))))


def differences(a, b):
    """Largest differences between two curves of the same trace (compiled and reference
    paths, or a batched and a single trace): points, multipliers (as sets), located
    bifurcations and peaks. Returns a dict (inf where the structure differs)."""
    out = {"points": float("inf"), "multipliers": float("inf"), "bifurcations": float("inf"), "peaks": float("inf"),
           "stable_flags_differ": -1}
    if len(a) != len(b) or [x.kind for x in a.bifurcations] != [x.kind for x in b.bifurcations] or \
            [p.harmonic for p in a.peaks] != [p.harmonic for p in b.peaks]:
        return out
    scale = max(float(np.max(np.abs(b.Q))), 1e-300)
    out["points"] = max(float(np.max(np.abs(a.Q - b.Q))) / scale, float(np.max(np.abs(a.values - b.values))))
    worst = 0.0
    for x, y in zip(np.asarray(a.multipliers), np.asarray(b.multipliers)):
        if np.all(np.isfinite(x)) and np.all(np.isfinite(y)):
            worst = max(worst, set_distance(x, y))
    out["multipliers"] = worst
    out["bifurcations"] = max([max(abs(x.value - y.value), abs(x.amplitude - y.amplitude))
                               for x, y in zip(a.bifurcations, b.bifurcations)] or [0.0])
    out["peaks"] = max([max(abs(x.value - y.value), abs(x.amplitude - y.amplitude)) for x, y in zip(a.peaks, b.peaks)]
                       or [0.0])
    out["stable_flags_differ"] = int(np.count_nonzero(np.asarray(a.stable) != np.asarray(b.stable)))
    return out


def _pyharm_run(ds_max, harmonics=7):
    """pyHarm's FRF of the tutorial case; returns (seconds, points, errors)."""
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


def _quiet(fn):
    """Run ``fn`` with qvsym's truncation warnings silenced (H = 7 is what the peer uses)."""
    log = logging.getLogger("qvsym.hb.frc")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        return fn()
    finally:
        log.setLevel(level)


def _first_call_row(model, omega, H):
    """The first frc in a fresh cache: compiling the closed form (and loading the kernels)."""
    import qvsym
    from qvsym.hb import compiled

    saved = os.environ.get("QVSYM_CACHE_DIR")
    with tempfile.TemporaryDirectory() as fresh:
        os.environ["QVSYM_CACHE_DIR"] = fresh
        memo = dict(compiled._MODULES)
        compiled._MODULES.clear()
        try:
            t0 = time.perf_counter()
            _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H))
            first = time.perf_counter() - t0
        finally:
            compiled._MODULES.clear()
            compiled._MODULES.update(memo)
            if saved is None:
                del os.environ["QVSYM_CACHE_DIR"]
            else:
                os.environ["QVSYM_CACHE_DIR"] = saved
    return first


def _floor_row(curve, seconds):
    """What one compiled residual + Jacobian + bordered solve costs (the floor of a Newton
    iteration of the compiled step), against the same from Python, and the curve's time
    against its floor: (Newton iterations + points) such iterations (each point also
    evaluates R and J once more where Newton converged and solves for its tangent)."""
    from qvsym.hb import kernel
    from qvsym.hb.system import harmonic_system

    system = harmonic_system(curve.model, curve.harmonics)
    addr = system.compiled.address("residual_jacobian")
    k = len(curve) // 2
    Q, w, p = np.ascontiguousarray(curve.Q[:, k]), float(curve.omega[k]), np.ascontiguousarray(system.params)
    kernel.newton_floor(addr, Q, w, p, 1)
    repeat = 20000
    floor, _ = _best(lambda: kernel.newton_floor(addr, Q, w, p, repeat), 3)
    floor /= repeat
    N = system.size
    A = np.zeros((N + 1, N + 1))
    A[N] = 1.0

    def python_iteration():
        R, J, Jw = system.residual_jacobian(Q, w)
        A[:N, :N], A[:N, N] = J, Jw
        return np.linalg.solve(A, np.concatenate([-np.asarray(R), [0.0]]))

    python_floor, _ = _best(lambda: [python_iteration() for _ in range(200)], 3)
    python_floor /= 200
    iterations = curve.newton_iterations + len(curve)
    return Row("frc", f"pyharm-tutorial H=7: floor, one compiled residual + Jacobian + bordered solve (N = {N})",
               floor, "s", python_floor, "the same from Python (residual_jacobian, numpy solve)", python_floor / floor,
               {"iterations_of_the_curve": iterations, "floor_of_the_curve_s": iterations * floor,
                "curve_s": seconds, "curve_over_floor": seconds / (iterations * floor)})


#: where the time of a frc call goes (functions timed under cProfile, which inflates Python-level work)
STAGES = {"step loop (kernel.trace)": ("hb/kernel.py", "trace"),
          "multipliers (floquet_multipliers_batch)": ("hb/stability.py", "floquet_multipliers_batch"),
          "location of folds and peaks (locate_all)": ("hb/detection.py", "locate_all"),
          "truncation estimate (truncation_ratio)": ("hb/aft.py", "truncation_ratio")}


def _breakdown_row(call, seconds):
    """Shares of the named stages in one call under cProfile (the rest: building the system,
    the start, points and curve objects, test functions)."""
    import cProfile
    import pstats

    profile = cProfile.Profile()
    profile.enable()
    call()
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = max(sum(v[2] for v in stats.values()), 1e-300)   # tottime of everything
    shares = {}
    for name, (path, function) in STAGES.items():
        cum = sum(v[3] for (file, _, fn), v in stats.items() if file.replace(os.sep, "/").endswith(path) and fn == function)
        shares[name] = round(cum / total, 3)
    shares["rest"] = round(1.0 - sum(shares.values()), 3)
    return Row("frc", "pyharm-tutorial H=7: where the time goes (shares under cProfile)", seconds, "s", None, "", None,
               shares)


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
        first = _first_call_row(model, omega, H)
        _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H))  # warm: modules, kernels
        t, curve = _best(lambda: _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H)), repeat)
        t_ref, ref = _best(lambda: _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H, engine="python")), 1)
        t_aft, _ = _best(lambda: _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H, method="aft")), 1)
        extra = {"points": len(curve), "newton_iterations": curve.newton_iterations,
                 "folds": [round(b.omega, 6) for b in curve.bifurcations if b.kind == "fold"],
                 "first_call_fresh_cache_s": round(first, 3), "stability_fallbacks": curve.stability_fallbacks}
        if name.startswith("pyharm"):
            extra.update(_errors(curve))
            rows.append(_floor_row(curve, t))
            rows.append(_breakdown_row(lambda: _quiet(lambda: qvsym.frc(model, omega=omega, harmonics=H)), t))
        ours[name] = t
        rows.append(Row("frc", f"{name}: qvsym.frc, stability, located folds and peaks", t, "s", t_aft,
                        "same curve by AFT", t_aft / t, extra))
        rows.append(Row("frc", f"{name}: compiled core vs reference path (engine='python')", t, "s", t_ref,
                        "reference Python loop", t_ref / t, differences(curve, ref)))
    try:
        import pyHarm  # noqa: F401
    except ImportError:  # fallback: the peer's row says 'pyharm-os not installed' and how to get it
        rows.append(Row("frc", "pyharm-os peer", float("nan"), "s", None, "pyharm-os not installed", None,
                        {"note": "pip install -e '.[bench]' (pyharm-os==1.2.2) to compare"}))
        return rows
    t_ref = ours["pyharm-tutorial H=7"]
    _pyharm_run(0.05)  # first call compiles (jax/numba); not counted
    for ds_max, label in ((0.05, "similar point count"), (0.005, "step needed for ~1e-5 peak and folds")):
        if quick and ds_max < 0.05:
            continue
        seconds, points, errors = _pyharm_run(ds_max)
        # qvsym again right after, so both see the same load
        t_now, _ = _best(lambda: _quiet(lambda: qvsym.frc("duffing", omega=(0.01, 2.5), harmonics=7)), repeat)
        t_ref = min(t_ref, t_now)
        rows.append(Row("frc", f"pyharm-tutorial H=7: qvsym.frc vs pyharm-os 1.2.2, ds_max {ds_max} ({label})",
                        t_ref, "s", seconds, "pyharm-os", seconds / t_ref, dict(errors, points=points, goal=10.0)))
    return rows
