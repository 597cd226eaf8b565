"""The quarter car of examples/quarter-car-stops-liftoff.toml, built from suspension elements
(bump stop, rebound stop, a tyre that leaves the road), through ``qvsym.verify``.

Reference: Newmark integration of the same equations (qvsym.verify: no harmonic balance in
it), at 512 steps per period, no contact location needed: the errors measured here are
below 5e-4 against the tolerance 1e-3. Around the wheel-hop resonance (40..75 rad/s) the
tyre leaves the road for up to a third of the period and both stops engage, so every switch
of the model acts on the checked points.
"""

from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.hb.layout import Layout

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "quarter-car-stops-liftoff.toml"
H = 9


def _contact(model, Q):
    """Tyre deflection d0 + y - zu and suspension compression zu - zs over a period, (M, K)."""
    p = model.params
    th = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    X = Layout(model.coordinates, H, 1).synthesize(Q, th)
    d0 = (p["ms"] + p["mu"]) * p["grav"] / p["kt"]
    return d0 + p["Y"] * np.cos(th)[:, None] - X[1], X[1] - X[0]


@pytest.mark.slow
def test_quarter_car_with_stops_and_lift_off_agrees_with_newmark():
    model = qvsym.load_model(str(EXAMPLE))
    curve = qvsym.frc(model, omega=(40.0, 75.0), harmonics=H)      # no method named
    assert curve.method == "piecewise" and curve.status == 0 and curve.omega[-1] == pytest.approx(75.0)
    check = qvsym.verify(model, curve=curve)
    assert check.status == 0 and len(check.omega) >= 4 and check.passed.all()
    assert check.coefficient_error.max() < check.tolerance
    p = model.params
    tyre, travel = _contact(model, check.Q.reshape(check.Q.shape[0], -1))
    off_road = (tyre < 0).mean(axis=0)
    assert off_road.max() > 0.2 and (off_road == 0).any()     # points with and without lift-off
    assert travel.max() > p["gb"] and travel.min() < -p["gr"]   # both stops engaged


@pytest.mark.slow
def test_body_resonance_with_both_stops_engaged_agrees_with_newmark_at_h15():
    """At the body resonance the travel goes far beyond both gaps (stops about 10x the
    suspension spring): H = 9 misses the tolerance there by truncation (measured 1.6e-3 to
    3.2e-3 coefficient error, unchanged with 2048 Newmark steps per period), H = 15 meets it."""
    model = qvsym.load_model(str(EXAMPLE))
    curve = qvsym.frc(model, omega=(4.0, 12.0), harmonics=15)
    assert curve.method == "piecewise" and curve.status == 0
    check = qvsym.verify(model, curve=curve)
    assert check.status == 0 and len(check.omega) >= 4 and check.passed.all()
    th = np.linspace(0, 2 * np.pi, 512, endpoint=False)
    X = Layout(model.coordinates, 15, 1).synthesize(check.Q.reshape(check.Q.shape[0], -1), th)
    travel = X[1] - X[0]
    assert travel.max() > model.params["gb"] and travel.min() < -model.params["gr"]
