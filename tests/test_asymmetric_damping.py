"""Asymmetric (rebound/compression) damping by the exact piecewise projection, against an
independent integration.

x'' + c(x') x' + x + k3 x^3 = F cos(w t) with c = cr in rebound (x' > 0) and cc in
compression, written as the dissipation cc x'^2/2 + (cr - cc) max(0, x')^2/2. The damper
force is continuous (kinked at x' = 0), so no jump terms. Reference: event-located DOP853
shooting of tests/nonsmooth_reference.py (events at x' = 0): the periodic orbit, its mean
(the "jacking" offset an asymmetric damper produces) and its Floquet multipliers.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.hb.branch import Problem
from qvsym.hb.continuation import continue_branch
from qvsym.hb.frc import solve_at
from qvsym.hb.system import harmonic_system
from qvsym.hb.stability import floquet_multipliers

sys.path.insert(0, str(Path(__file__).parent))
from nonsmooth_reference import integrate, periodic_orbit  # noqa: E402

CC, CR, K3, F = 0.05, 0.4, 0.3, 0.25
H = 11


def damper_model():
    return qvsym.Model(name="asymmetric-damper", coordinates=("x",),
                       parameters=(("cc", CC), ("cr", CR), ("k3", K3), ("F", F)),
                       kinetic="x_dot**2/2", potential="x**2/2 + k3*x**4/4",
                       dissipation="cc*x_dot**2/2 + (cr - cc)*Max(0, x_dot)**2/2", forces=(("x", "F*cos(w*t)"),))


def rhs(t, y, w):
    x, v = y
    c = CR if v > 0 else CC
    return np.array([v, F * math.cos(w * t) - c * v - x - K3 * x ** 3])


@pytest.mark.slow
def test_asymmetric_damping_against_event_located_integration():
    system = harmonic_system(damper_model(), H)
    assert system.method == "piecewise"
    curve = continue_branch(Problem(system), (0.6, 1.6))
    assert curve.success
    th = np.linspace(0, 2 * math.pi, 48, endpoint=False)
    for w in (0.8, 1.1, 1.4):
        j = int(np.argmin(np.abs(curve.omega - w)))
        Q = solve_at(system, curve.Q[:, j], w)
        x_hb = system.layout.synthesize(Q, th)[0]
        v_hb = system.layout.synthesize(Q, th, derivative=1)[0] * w
        y, mu_ref = periodic_orbit(rhs, [lambda t, yy: yy[1]], [x_hb[0], v_hb[0]], w)
        x_ref, yy, t = [], y, 0.0
        for tk in th / w:
            yy = integrate(rhs, yy, t, tk, w, [lambda t_, y_: y_[1]]) if tk > t else yy
            t = tk
            x_ref.append(yy[0])
        x_ref = np.array(x_ref)
        last = np.max(system.layout.amplitudes(Q, 0)[H - 2:])   # the truncation, measured
        assert np.max(np.abs(x_ref - x_hb)) < 3 * last + 1e-9
        # the jacking offset: rebound damping above compression damping pulls the mean down
        assert Q[0] < 0 and Q[0] == pytest.approx(x_ref.mean(), abs=3 * last + 1e-9)
        mu, how = floquet_multipliers(system, Q, w)
        assert np.sort(np.abs(mu)) == pytest.approx(np.sort(np.abs(mu_ref)), rel=1e-3)
