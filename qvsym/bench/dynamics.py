"""Bench group "dynamics": bifurcation diagram and basin map throughput.

Rows (quarter-vehicle, Newmark S = 128 steps per period):

- a bifurcation diagram in omega with 1000 values (quick: 100), carried state (sequential),
  200 transient periods + 64 Poincare samples per value: wall time, values/s; baseline the
  numpy Newmark engine on the first 10 values (quick: 3), scaled, ratio numpy / kernel;
- the same diagram with fresh initial conditions (one batch of 1000 trajectories);
- a basin map of 200 x 200 initial conditions (quick: 40 x 40), 100 transient periods + 32
  samples: wall time, initial conditions/s; baseline the numpy engine on 20 x 20 (quick:
  10 x 10), scaled;
- classify (RK4 + variational equations + 0-1 test) on the twin-well Duffing chaotic case:
  wall time per classification.
"""

from __future__ import annotations

import time

import numpy as np

from . import Row

GROUP = "dynamics"


def _time(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def run(quick: bool):
    from qvsym.dynamics.basins import basins_of_attraction
    from qvsym.dynamics.classify import classify
    from qvsym.dynamics.diagram import bifurcation_diagram

    rows = []
    model = "quarter-vehicle"
    M = 100 if quick else 1000
    values = np.linspace(5.0, 40.0, M)
    tr, ns = (100, 32) if quick else (200, 64)
    # warm-up: compile the kernels outside the timings
    bifurcation_diagram(model, "omega", values[:2], transient=2, samples=4)
    basins_of_attraction(model, 17.0, (-0.1, 0.1), (-1, 1), grid=(2, 2), transient=2, samples=16)
    classify("duffing", 1.0, periods=100, transient=1)

    sub = values[: 3 if quick else 10]
    t_np, _ = _time(lambda: bifurcation_diagram(model, "omega", sub, transient=tr, samples=ns, extend=0,
                                                backend="numpy"))
    t_np *= M / sub.size
    t_bd, d = _time(lambda: bifurcation_diagram(model, "omega", values, transient=tr, samples=ns, extend=0))
    rows.append(Row(GROUP, f"bifurcation diagram, {M} values carried (omega 5..40 rad/s)", t_bd, "s",
                    baseline=t_np, baseline_name=f"numpy Newmark engine (scaled from {sub.size} values)",
                    ratio=t_np / t_bd,
                    extra={"values_per_s": M / t_bd, "periods_per_value": tr + ns,
                           "periodic": int(np.sum(d.period > 0)), "non_periodic": int(np.sum(d.period == 0))}))
    t_fr, _ = _time(lambda: bifurcation_diagram(model, "omega", values, transient=tr, samples=ns, extend=0,
                                                carry=False))
    rows.append(Row(GROUP, f"bifurcation diagram, {M} values fresh (one batch)", t_fr, "s",
                    baseline=t_bd, baseline_name="carried sweep", ratio=t_bd / t_fr,
                    extra={"values_per_s": M / t_fr}))

    G = 40 if quick else 200
    btr, bns = 100, 32
    small = 10 if quick else 20
    t_bnp, _ = _time(lambda: basins_of_attraction(model, 17.0, (-0.1, 0.1), (-1.5, 1.5), grid=(small, small),
                                                  transient=btr, samples=bns, backend="numpy"))
    t_bnp *= (G * G) / (small * small)
    t_b, bm = _time(lambda: basins_of_attraction(model, 17.0, (-0.1, 0.1), (-1.5, 1.5), grid=(G, G),
                                                 transient=btr, samples=bns))
    rows.append(Row(GROUP, f"basin map {G} x {G} initial conditions (w = 17 rad/s)", t_b, "s",
                    baseline=t_bnp, baseline_name=f"numpy Newmark engine (scaled from {small} x {small})",
                    ratio=t_bnp / t_b,
                    extra={"initial_conditions_per_s": G * G / t_b, "attractors": len(bm.attractors),
                           "periods": btr + bns}))

    t_c, c = _time(lambda: classify("duffing", 1.0, params=dict(k=-1.0, c=0.2, k3=1.0, F=0.3), x0=0.5))
    rows.append(Row(GROUP, "classify twin-well Duffing (500 periods x 4 members, RK4 + tangents)", t_c, "s",
                    extra={"motion": c.motion, "lyapunov_1": float(c.lyapunov[0]), "K": c.zero_one_K}))
    return rows
