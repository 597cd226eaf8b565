"""Worked examples: parameter sets where the toolkit shows a phenomenon, with what was found there.

These are data for the report, the notebooks and the tests, kept apart from the algorithms.
"""

from __future__ import annotations

import numpy as np

from qvsym.dynamics.diagram import bifurcation_diagram
from qvsym.model.catalog import load_model

__all__ = ["NEIMARK_SACKER_EXAMPLE", "CHAOS_EXAMPLE", "chaos_example_diagram"]


# A parameter set of quarter-car-2dof-exciter with Neimark-Sacker bifurcations of the period-1
# branch near the wheel-hop resonance (softer shock absorber, cs 600 -> 200 N s/m, and a
# smaller exciter, me 5.5 -> 2 kg m). Between the two NS points (rad/s) the period-1
# orbit is unstable through a complex pair (|mu| > 1, arg mu = +-0.18 pi at the points).
# Checked by tests/test_bifurcations.py (Hill and monodromy, H = 3, 5, 7 agree to 1e-6 rad/s).
# What the settled time-domain runs show (spread of zs on the Poincare section, m, after
# 16000 periods from rest, two successive 4000-period windows agreeing to 1e-3; DOP853 at
# rtol 1e-11, reproduced by qvsym's RK4 at 128 steps per period to 2e-7 at 77.0 and 77.7 rad/s
# and to 2e-3 by classify at 75.8 rad/s; docs/references.md):
#   w      75.0     75.6     75.8     76.0     77.0     77.7     78.5
#   zs     P1       0.01549  0.02484  0.03176  0.05676  0.07095  P1
# The lower NS point is supercritical: the invariant circle grows from it as sqrt(w - 75.4687).
# The upper one is not: at 77.7 rad/s, 0.065 rad/s below it, the torus reached from rest is
# large (0.071 m) rather than small, and carried upwards in small steps it persists beyond the
# NS point, coexisting with the stable period-1 orbit (spread 0.0857 m at 78.5, 0.111 m at 80,
# 0.173 m at 84 rad/s), while carried downwards from the period-1 orbit the motion stays
# period-1 down to the NS point and then leaves for the large torus: a subcritical NS point
# with hysteresis (tests/test_classify_reference.py). At 75.8 rad/s the torus has
# a largest exponent of 0.0007 +- 0.0015 1/s (Benettin over 65536 periods), lambda_2 = -0.024 1/s
# and rotation number 0.09193 about the unstable period-1 orbit (|mu| = 1.00090, arg mu / 2 pi =
# 0.09100); classify reports 0.003 +- 0.006 1/s from a 4000-period window.
NEIMARK_SACKER_EXAMPLE = {
    "model": "quarter-car-2dof-exciter",
    "params": {"cs": 200.0, "me": 2.0},
    "omega": (60.0, 90.0),
    "harmonics": 5,
    "neimark_sacker": (75.468651, 77.765143),
    "quasi_periodic_omega": 75.8,
    "criticality": {"lower": "supercritical", "upper": "subcritical (hysteresis, the torus persists above it)"},
    "torus_spread_zs": {75.6: 0.015491, 75.8: 0.024836, 76.0: 0.031759, 77.0: 0.056763, 77.7: 0.070950},
    "rotation_number": 0.091933,
}


#: A quarter-vehicle parameter set with a route to chaos in omega (found by brute-force sweeps
#: with this module and :func:`qvsym.classify`). Damping ratio lowered to 0.02 (c1 = 102 N s/m)
#: and a strong exciter (me = 250 kg m: at w = 1.42 w_n the force amplitude is 250 w^2 = 25 kN,
#: about 7 times the car's weight share, so the spring works deep in its cubic range, x ~ 0.2 m).
#: Starting from rest at w = 1.30 w_n (period 2) and carrying the state upwards in steps of
#: at most 0.005 w_n (0.0002 w_n from 1.41 w_n; coarser steps jump to coexisting orbits):
#: period 2 -> 4 near 1.327 w_n, 4 -> 8 near 1.4152 w_n, 8 -> 16 near 1.4208 w_n (a
#: period-doubling cascade, Feigenbaum-like), a narrow chaotic band and a boundary crisis back
#: to a periodic orbit. The band sits at w / w_n = 1.4217..1.4230 with Newmark S = 512 and at
#: 1.4225..1.4230 with RK4 S = 256 (the band is 1e-3 w_n wide, so the integrators' period
#: errors move it visibly); across it the largest exponent grows from 0.06 to 0.13 1/s.
#: ``chaotic_state`` is a Poincare point [x, x'] on the chaotic attractor at ``chaotic_omega``
#: (w / w_n = 1.4229). From it scipy's DOP853 (rtol 1e-10, 100 periods discarded) gives a largest
#: exponent of 0.1244 1/s over 2000 periods (window-halving error 0.0005; docs/references.md);
#: classify (RK4 S = 256, 2000 periods) gives 0.121 +- 0.006 1/s, the second exponent -0.400
#: (sum -c1/m), 4 bands, K = 0.97 on every 4th Poincare sample.
CHAOS_EXAMPLE = {
    "model": "quarter-vehicle",
    "params": {"c1": 102.0, "me": 250.0},
    "omega_n": 7.002935,
    "start": {"omega": 1.30 * 7.002935, "x0": 0.0, "v0": 0.0},
    "omega": (1.30 * 7.002935, 1.425 * 7.002935),
    "route": "period-doubling cascade 2 -> 4 -> 8 -> 16 -> chaos, then a boundary crisis",
    "period_doubling": {"2->4": 1.327, "4->8": 1.4152, "8->16": 1.4208},
    "chaotic_band": {"newmark_S512": (1.4217, 1.4230), "rk4_S256": (1.4225, 1.4230)},
    "chaotic_omega": 9.96448,
    "chaotic_state": (0.17419395, 3.88987371),
    "lyapunov": (0.1244, -0.4039),
}


def chaos_example_diagram(steps_per_period=512, transient=300, samples=64, coarse=23, fine=0.0002):
    """The :data:`CHAOS_EXAMPLE` diagram: from rest at 1.30 w_n up to 1.424 w_n.

    ``coarse`` values from 1.30 to 1.41 w_n, then steps of ``fine`` w_n (the cascade needs
    small steps: coarse ones jump to coexisting orbits). About 15 s at S = 512.
    Returns a :class:`BifurcationDiagram` in omega (rad/s); plot it with ``scale=omega_n``.
    """
    ex = CHAOS_EXAMPLE
    model = load_model(ex["model"]).with_params(**ex["params"])
    r = np.concatenate([np.linspace(1.30, 1.41, int(coarse))[:-1], np.arange(1.41, 1.4240, float(fine))])
    return bifurcation_diagram(model, "omega", r * ex["omega_n"], steps_per_period=steps_per_period,
                               transient=transient, samples=samples)
