"""The route to quasi-periodic motion as a report section: the frequency response of the 2-DOF
exciter car with its Neimark-Sacker points, the torus born at the lower one (rotation number and
section spread against w) and Newmark runs from rest overlaid, each labelled by its Poincare set."""

from __future__ import annotations

import numpy as np

from qvsym.model.catalog import load_model
from qvsym.studies.report import Section

__all__ = ["section_route", "route_data"]


def _label(points):
    """'period-N', 'torus' or 'unsettled' from Poincare samples (d, K) of a run from rest."""
    from qvsym.dynamics.poincare import detect_period
    from qvsym.dynamics.torus import torus_test

    if not np.all(np.isfinite(points)):
        return "unbounded", None
    period = detect_period(points, max_period=16, rtol=1e-3).period
    if period is not None:
        return f"period-{period}", None
    test = torus_test(points)
    return ("torus", float(abs(np.mean(test.rotation)))) if test.passed else ("unsettled", None)


def route_data(quick=True, progress=None):
    """The curve, the torus branch from the lower NS point and the labelled runs (a dict)."""
    from qvsym.hb.frc import frc
    from qvsym.quasiperiodic.neimark_sacker import tori
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS
    from qvsym.time.newmark import simulate

    model = load_model(NS["model"]).with_params(**NS["params"])
    curve = frc(model, omega=(74.0, 79.0), harmonics=NS["harmonics"])
    points = sorted((b for b in curve.bifurcations if b.kind == "neimark-sacker"), key=lambda b: b.omega)
    branch = tori(model, start=points[0], omega=(74.0, 78.0), harmonics=(NS["harmonics"], 3))
    # away from the NS points, where the multipliers near the unit circle make settling slow
    omegas = np.array([74.5, 75.8, 76.4, 77.0, 77.5, 78.5] if quick else np.arange(74.5, 79.01, 0.25))
    periods, transient = (6000, 4000) if quick else (16000, 12000)
    sim = simulate(model, omegas, periods=periods, transient=transient, steps_per_period=128)
    runs = []
    for b, w in enumerate(omegas):
        label, rho = _label(sim.poincare[:, :, b])
        zs = sim.poincare[0, :, b]
        runs.append({"omega": float(w), "motion": label, "rotation_number": rho,
                     "spread_zs": float(np.ptp(zs)) if np.all(np.isfinite(zs)) else None,
                     "max_abs_zs": float(sim.max_abs[0, b])})
        if progress is not None:
            progress(b + 1, len(omegas))
    return {"model": model, "curve": curve, "ns": points, "branch": branch, "runs": runs,
            "periods": periods, "transient": transient}


def _figure(data):
    import matplotlib.pyplot as plt

    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS

    curve, branch, runs = data["curve"], data["branch"], data["runs"]
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 9.0), sharex=True)
    curve.plot(ax=axes[0], hz=True)
    hz = 2 * np.pi
    marks = {"torus": ("s", "C3"), "unsettled": ("x", "k")}
    for kind in sorted({r["motion"] for r in runs}):
        sel = [r for r in runs if r["motion"] == kind]
        m, c = marks.get(kind, ("o", "C2"))
        axes[0].plot([r["omega"] / hz for r in sel], [r["max_abs_zs"] for r in sel], m, mfc="none", color=c,
                     label=f"Newmark from rest: {kind}")
    axes[0].legend(fontsize="small")
    axes[0].set_title("periodic response (stable solid, unstable dashed) and the Newmark runs")
    f = branch.omega / hz
    axes[1].plot(f, branch.rotation_number, "-", color="C0", label="torus, two-frequency HB")
    tor = [r for r in runs if r["rotation_number"] is not None]
    axes[1].plot([r["omega"] / hz for r in tor], [r["rotation_number"] for r in tor], "s", mfc="none", color="C3",
                 label="Newmark from rest (torus test)")
    axes[1].set_ylabel("rotation number w2 / w (1)")
    axes[1].legend(fontsize="small")
    spread = [branch.torus(i).spread(0, 128) for i in range(len(branch))]
    axes[2].plot(f, np.array(spread) * 1e3, "-", color="C0", label="torus, two-frequency HB")
    axes[2].plot([r["omega"] / hz for r in runs if r["spread_zs"] is not None],
                 [r["spread_zs"] * 1e3 for r in runs if r["spread_zs"] is not None], "s", mfc="none", color="C3",
                 label="Newmark from rest (spread of zs(kT))")
    ref = NS["torus_spread_zs"]
    axes[2].plot(np.array(list(ref)) / hz, np.array(list(ref.values())) * 1e3, "+", color="k",
                 label="DOP853 from rest, 16000 periods")
    axes[2].set_ylabel("spread of zs on the section (mm)")
    axes[2].set_xlabel("excitation frequency (Hz)")
    axes[2].legend(fontsize="small")
    for ax in axes:
        for b in data["ns"]:
            ax.axvline(b.omega / hz, color="0.6", lw=0.6, ls=":")
    fig.tight_layout()
    return fig


def section_route(rep, ctx):
    """Neimark-Sacker points, the torus between them and the simulations: the route figure."""
    s = Section("route", "Route to quasi-periodic motion: Neimark-Sacker points and the torus")
    data = route_data(ctx["quick"])
    branch, runs = data["branch"], data["runs"]
    model = data["model"]
    s.p(f"{model.name} with {', '.join(f'{k} = {v:g}' for k, v in model.params.items() if k in ('cs', 'me'))}: "
        "the periodic response loses stability at the lower Neimark-Sacker point; the torus born there is "
        "computed by two-frequency harmonic balance (qvsym.tori) and continued in w. Newmark runs from rest "
        f"({data['periods']} periods, the last {data['periods'] - data['transient']} on the section, 128 steps per "
        "period) are labelled by their Poincare set: a period test, else the closed-curve torus test.")
    stem = rep.save_figure(_figure(data), "route_torus")
    s.fig(stem, "Top: periodic response (max |zs|) with its Neimark-Sacker points (dotted lines) and the "
                "simulations; middle: rotation number of the torus and of the simulated section points; "
                "bottom: spread of zs on the stroboscopic section (torus, simulations, long DOP853 runs).")
    rows = []
    for r in runs:
        hb = ""
        if branch.omega.min() <= r["omega"] <= branch.omega.max():
            hb = f"{branch.at(r['omega']).rotation_number:.6f}"
        rows.append((f"{r['omega']:.2f}", r["motion"], hb,
                     "" if r["rotation_number"] is None else f"{r['rotation_number']:.6f}",
                     "" if r["spread_zs"] is None else f"{r['spread_zs'] * 1e3:.3f}"))
    s.table(["w (rad/s)", "Newmark from rest", "rotation number (HB torus)", "rotation number (Newmark)",
             "spread of zs(kT) (mm)"], rows)
    s.phenomena.append(("Neimark-Sacker route to a 2-torus", f"{model.name}, cs = 200, me = 2",
                        f"NS points at {', '.join(f'{b.omega:.4f}' for b in data['ns'])} rad/s; torus branch "
                        f"{branch.omega.min():.3f}..{branch.omega.max():.3f} rad/s ({branch.message})"))
    rep.save_data("route_torus", {"torus": branch.to_json(), "runs": runs,
                                  "neimark_sacker": [b.as_dict() for b in data["ns"]]})
    return s
