"""Tori born at the Neimark-Sacker points of quarter-car-2dof-exciter (qvsym.tori), against
long time-domain runs started on the computed torus."""

import numpy as np
import pytest

import qvsym
from qvsym.dynamics.torus import torus_test
from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS


@pytest.fixture(scope="module")
def ns_points():
    model = qvsym.load_model(NS["model"]).with_params(**NS["params"])
    curve = qvsym.frc(model, omega=(74.0, 79.0), harmonics=NS["harmonics"])
    points = [b for b in curve.bifurcations if b.kind == "neimark-sacker"]
    assert len(points) == 2
    return model, points


@pytest.mark.slow
def test_torus_from_the_lower_neimark_sacker_point_against_simulation(ns_points):
    model, (lower, _) = ns_points
    branch = qvsym.tori(model, start=lower, omega=(74.0, 78.0), harmonics=(NS["harmonics"], 3))
    assert branch.success and "end of the range" in branch.message
    # born at the NS point with the critical multiplier's angle: arg mu / 2 pi there
    assert branch.omega[0] == pytest.approx(lower.omega, abs=1e-3)
    mu = lower.multipliers[np.argmax(np.abs(lower.multipliers.imag))]
    assert branch.rotation_number[0] == pytest.approx(abs(np.angle(mu)) / (2 * np.pi), abs=1e-4)
    for w in (75.8, 77.0):
        torus = branch.at(w)
        x = torus.state(0.0, 0.0)
        # Newmark from a point of the torus (the lower NS point is supercritical, the torus
        # attracts); S = 256 steps per period shift the body mode's period by ~1e-6
        sim = qvsym.simulate(model, w, periods=3000, steps_per_period=256, transient=0, x0=x[:2], v0=x[2:])
        points = sim.poincare[:, 1000:, 0]
        test = torus_test(points)
        assert test.passed
        assert abs(abs(np.mean(test.rotation)) - torus.rotation_number) < 1e-3
        # every simulated section point within 1 % (of the curve's spread) of the invariant curve
        assert np.max(torus.distance(points)) < 1e-2
        # the spread of zs on the section against the long DOP853 runs from rest (the example)
        assert torus.spread(0) == pytest.approx(NS["torus_spread_zs"][w], rel=2e-3)
    assert branch.at(75.8).rotation_number == pytest.approx(NS["rotation_number"], abs=1e-4)
    # attracting: QR Lyapunov spectrum from the torus, 32000 periods (measured 0.0007 +- 0.0017
    # and -0.0223 +- 0.0021 1/s; the example's Benettin run over 65536 periods: lambda_2 = -0.024)
    x = branch.at(75.8).state(0.0, 0.0)
    spectrum = qvsym.lyapunov_spectrum(model, 75.8, x0=x[:2], v0=x[2:], periods=32000, transient=0)
    lam, err = spectrum.exponents, spectrum.errors
    assert abs(lam[0]) < 3 * err[0] and err[0] < 0.005
    assert lam[1] < -5 * err[1] and lam[1] == pytest.approx(-0.024, abs=0.006)
    assert np.all(lam[2:] < -1.0)
    # carried back down from w = 77, the torus shrinks onto the periodic branch at the NS point
    back = qvsym.tori(model, start=branch.at(77.0), omega=(74.0, 78.0), direction=-1)
    assert back.success and back.collapse == pytest.approx(lower.omega, abs=1e-3)
    assert "collapsed onto the periodic branch" in back.message


@pytest.mark.slow
def test_torus_from_the_upper_neimark_sacker_point_grows_above_it(ns_points):
    # the upper NS point is subcritical (NEIMARK_SACKER_EXAMPLE): the torus born there exists
    # above it, where the periodic orbit is stable again
    model, (_, upper) = ns_points
    branch = qvsym.tori(model, start=upper, omega=(74.0, 80.0), harmonics=(NS["harmonics"], 3))
    assert branch.success and branch.collapse is None
    assert np.all(branch.omega >= upper.omega - 1e-6) and branch.omega[-1] > 80.0
    assert np.all(np.diff(branch.amplitude) > 0)


def test_tori_refuses_a_start_that_is_not_a_neimark_sacker_point():
    with pytest.raises(qvsym.InputError, match="Neimark-Sacker Bifurcation"):
        qvsym.tori("quarter-car-2dof-exciter", start=None, omega=(70.0, 80.0))
