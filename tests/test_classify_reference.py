"""Classification against references computed without qvsym's integrators.

The references are scipy DOP853 runs at rtol = 1e-11 (tests/reference_orbits.py: hand-written
equations, Newton shooting with the variational equations, Floquet multipliers), closed-form
values (Liouville, the linear oscillator) and a few stored DOP853 numbers whose provenance and
rerun command are in docs/references.md, section 7 ("Classification"). Each test is one of the
failures the classifier used to have, or one of the cases it must keep right.
"""

import math

import numpy as np
import pytest

import qvsym
from qvsym.dynamics.classify import ClassifySettings, classify
from reference_orbits import Flow, periodic_orbit

QV_LOW_DAMPING = {"c1": 102.0}
QC2_NS = {"cs": 200.0, "me": 2.0}
TWIN_WELL = dict(k=-1.0, c=0.2, k3=1.0)
UEDA = dict(m=1.0, c=0.05, k=0.0, k3=1.0, F=7.5)


def _reference_orbit(model, params, omega, point, period):
    """DOP853 Newton orbit through (near) ``point``: (point, multipliers, exponents)."""
    y, mu, lam, _ = periodic_orbit(Flow(model, params, omega), np.asarray(point, float), period)
    return y, mu, lam


def _relative(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)) / np.maximum(np.abs(b), 1e-300)))


# ----------------------------------------------------------------------- periodic motion: exact exponents

@pytest.mark.parametrize("model, params, omega, period", [
    ("quarter-car-2dof-exciter", QC2_NS, 78.5, 1),       # complex leading pair, |mu| = 0.9974: QR used to give +0.016
    ("quarter-car-2dof-exciter", QC2_NS, 74.5, 1),       # QR used to give -0.014 against -0.0426
    ("quarter-vehicle", {**QV_LOW_DAMPING, "me": 9.5}, 30.0, 9),   # a true period-9 orbit
    ("duffing", {**TWIN_WELL, "F": 0.05}, 1.0, 1),                  # one well, both exponents -c/(2m)
])
def test_periodic_exponents_are_the_floquet_values(model, params, omega, period):
    c = classify(model, omega, params=params)
    assert c.motion == f"period-{period}"
    point = c.evidence["floquet"]["point"]
    ref_point, ref_mu, ref_lam = _reference_orbit(model, params, omega, point, period)
    assert _relative(point, ref_point) < 1e-4          # the orbit itself (RK4 at 256 steps against DOP853)
    np.testing.assert_allclose(c.lyapunov, ref_lam, rtol=1e-2)   # the 1 %: in fact ~1e-6
    np.testing.assert_allclose(c.lyapunov, ref_lam, rtol=1e-5)
    assert np.all(np.isfinite(c.lyapunov_error)) and np.all(c.lyapunov_error < 1e-3 * np.abs(ref_lam) + 1e-9)
    np.testing.assert_allclose(np.abs(c.evidence["floquet"]["multiplier_abs"]), np.abs(ref_mu), rtol=1e-5)
    assert c.evidence["lyapunov_method"] == "floquet"
    # Liouville: the exponents sum to the time average of tr J on the orbit
    assert np.sum(c.lyapunov) == pytest.approx(c.evidence["liouville_sum"], rel=1e-4)


def test_quarter_vehicle_orbits_have_the_closed_form_exponent():
    # with a complex pair |mu|^2 = det M = exp(-c1 p T / m): both exponents are -c1/(2m) exactly
    for params, omega, period in (({**QV_LOW_DAMPING, "me": 9.0}, 33.0, 1), ({**QV_LOW_DAMPING, "me": 10.0}, 31.0, 3)):
        c = classify("quarter-vehicle", omega, params=params)
        assert c.period == period
        np.testing.assert_allclose(c.lyapunov, -102.0 / (2 * 365.0), rtol=1e-6)


# ----------------------------------------------------------------------- failure 1: attractor vs step

def test_attractor_from_rest_does_not_depend_on_the_step():
    params = {**QV_LOW_DAMPING, "me": 250.0}
    c = classify("quarter-vehicle", 9.804109, params=params)
    steps = c.evidence["attractor_by_step"]
    # RK4 at the default 128 steps per period lands on another (true) attractor; 256 and 512 agree
    assert steps[128]["period"] == 1 and steps[256]["period"] == 2 and steps[512]["period"] == 2
    assert c.evidence["step_check"] == {"steps_per_period": [256, 512], "agreed": True}
    assert (c.motion, c.period) == ("period-2", 2)
    assert any("changed with the step" in n for n in c.evidence["notes"])
    # the label's orbit is the exact one reached from rest (DOP853, stored: docs/references.md)
    point = np.array(c.evidence["floquet"]["point"])
    from_rest = np.array([0.18594484887153184, -0.30901274010170005])
    assert min(_relative(p, from_rest) for p in c.evidence["floquet"]["cycle"]) < 1e-4
    _, mu, lam = _reference_orbit("quarter-vehicle", params, 9.804109, point, 2)
    np.testing.assert_allclose(c.lyapunov, lam, rtol=1e-5)
    np.testing.assert_allclose(lam, -102.0 / 730.0, rtol=1e-8)
    # and what S = 128 reached is a genuine stable period-1 orbit of the exact flow, not an artefact
    p1, mu1, _ = _reference_orbit("quarter-vehicle", params, 9.804109, steps[128]["point"], 1)
    assert np.max(np.abs(mu1)) < 1 and _relative(steps[128]["point"], p1) < 1e-3


@pytest.mark.slow
def test_attractor_of_a_basin_mixed_start_is_the_majority_of_its_neighbours():
    # w = 9.96448: the RK4 attractor alternates P2, P1, P2, P1 at S = 128 ... 1024 (the transient
    # amplifies perturbations by 1e11); DOP853 from rest reaches period 2 (docs/references.md)
    c = classify("quarter-vehicle", 9.96448, params={**QV_LOW_DAMPING, "me": 250.0})
    assert not c.evidence["step_check"]["agreed"]
    sens = c.evidence["start_sensitivity"]
    assert sum(sens.values()) == 8 and c.motion == max(sens, key=sens.get) == "period-2"
    from_rest = np.array([0.1900793726724514, 0.16289420588218875])
    ref, _, _ = _reference_orbit("quarter-vehicle", {**QV_LOW_DAMPING, "me": 250.0}, 9.96448, from_rest, 2)
    assert min(_relative(p, ref) for p in c.evidence["floquet"]["cycle"]) < 1e-4


@pytest.mark.slow
def test_the_period_two_orbit_is_reached_from_rest_by_dop853():
    # recomputes the stored from-rest reference of the test above (about 300 DOP853 periods)
    flow = Flow("quarter-vehicle", {**QV_LOW_DAMPING, "me": 250.0}, 9.804109)
    _, y, _ = flow.run(np.zeros(2), 300)
    point, mu, lam, _ = periodic_orbit(flow, y, 2)
    cycle = [point, flow.run(point, 1)[1]]
    assert min(_relative(p, [0.18594484887153184, -0.30901274010170005]) for p in cycle) < 1e-6


# ----------------------------------------------------------------------- failure 2: aliasing

def test_short_map_windows_do_not_alias():
    settings = ClassifySettings(transient=150, periods=150, max_period=8)   # what qvsym map passes
    cases = [({**QV_LOW_DAMPING, "me": 9.0}, 33.0, 1, [-0.03306536596248739, 0.007761465448173209]),  # was period-4
             ({**QV_LOW_DAMPING, "me": 12.0}, 35.0, 1, [-0.045832775961333776, 0.010477959188802575]),
             ({**QV_LOW_DAMPING, "me": 11.0}, 36.0, 3, [-0.0843331294445997, -1.0257459205359687])]  # period-6
    for params, omega, period, stored in cases:
        c = classify("quarter-vehicle", omega, params=params, settings=settings)
        assert c.period == period, (omega, c.motion, c.evidence["notes"])
        point = c.evidence["floquet"]["point"]
        ref, _, lam = _reference_orbit("quarter-vehicle", params, omega, point, period)
        np.testing.assert_allclose(c.lyapunov, lam, rtol=1e-5)
        cycle = [ref] + [Flow("quarter-vehicle", params, omega).run(ref, k)[1] for k in range(1, period)]
        assert min(_relative(p, stored) for p in cycle) < 1e-3   # the orbit DOP853 reaches from rest


def test_a_slow_spiral_is_period_1_not_period_4():
    # x'' + c x' + x = cos(0.8 t), c = 1e-7: the transient turns by a quarter per forcing period and
    # decays by |mu| = exp(-c T / 2) per period, so the samples return after 4 periods (|mu^4 - 1| =
    # 1.6e-6) long before they approach the fixed point; the old return test called this period-4.
    # They never settle within the budget; Newton shooting from the centre of the samples finds the
    # stable period-1 orbit they approach, and it decides (no longer "unsettled")
    model = qvsym.load_model("duffing").with_params(m=1.0, c=1e-7, k=1.0, k3=0.0, F=1.0)
    c = classify(model, 0.8, transient=100, periods=200, max_transient=1000)
    assert c.motion == "period-1"
    assert any("too slowly to settle" in note for note in c.evidence["notes"])
    cycle = c.evidence["cycle"]
    assert cycle["status"] == "converging" and cycle["distance"] > 1e-2    # far from it, but approaching
    # the orbit is the exact period-1 response of the oscillator, |mu| = exp(-c T / 2)
    A = 1.0 * (1 - 0.64) / ((1 - 0.64) ** 2 + (1e-7 * 0.8) ** 2)
    B = 1.0 * 1e-7 * 0.8 / ((1 - 0.64) ** 2 + (1e-7 * 0.8) ** 2)
    assert cycle["orbit"]["period"] == 1
    np.testing.assert_allclose(cycle["orbit"]["point"], [A, B * 0.8], rtol=1e-5, atol=1e-6 * A)  # RK4 at S = 128
    assert c.evidence["floquet"]["multiplier_abs"][0] == pytest.approx(np.exp(-1e-7 * np.pi / 0.8), abs=1e-7)


def test_map_uses_the_same_decisions():
    from qvsym.sweep.engine import Axis, SweepSpec, run_sweep

    model = qvsym.load_model("quarter-vehicle").with_params(c1=102.0, me=9.0)
    spec = SweepSpec(model=model, x=Axis("omega", 33.0, 34.0, 2), quantity="motion", periods=300,
                     steps_per_period=128, chunk_size=2)
    result = run_sweep(spec, backend="serial")
    assert result.fields["motion"].tolist() == [1, 1]      # used to be [4, 4]
    np.testing.assert_allclose(result.fields["lyapunov"], -102.0 / 730.0, rtol=1e-6)
    assert np.all(result.fields["lyapunov_error"] < 1e-6)


# ----------------------------------------------------------------------- failure 3: the torus

def test_torus_of_the_two_dof_quarter_car_is_quasi_periodic():
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as ns

    c = classify(ns["model"], ns["quasi_periodic_omega"], params=ns["params"])
    assert c.motion == "quasi-periodic"
    lam, err = c.lyapunov, c.lyapunov_error
    assert abs(lam[0]) <= err[0] and abs(lam[0]) < 0.02 and err[0] <= 0.01        # 1/s, not per period
    assert lam[1] == pytest.approx(-0.0239, abs=err[1] + 5e-3)                     # DOP853 QR, 8192 periods
    assert np.sum(lam) == pytest.approx(-(200 * (1 / 365 + 1 / 40) + 50 / 40), abs=2e-3)   # Liouville
    torus = c.evidence["torus"]
    assert torus["passed"] and c.evidence["checks"]["radius_stationary"]
    # DOP853 (docs/references.md): settled spread of zs 0.024836 m, rotation number 0.0919321-0.0919336
    assert np.ptp(c.poincare[0]) == pytest.approx(ns["torus_spread_zs"][75.8], rel=2e-3)
    assert torus["rotation_number"][1] == pytest.approx(0.091933, abs=2e-4)
    origin = c.evidence["neimark_sacker_origin"]       # the unstable period-1 orbit inside the curve
    assert origin["period"] == 1 and origin["multiplier_abs"][0] == pytest.approx(1.00090, abs=1e-4)
    assert abs(lam[0]) < 3 * abs(lam[1])


@pytest.mark.slow
def test_upper_neimark_sacker_point_is_subcritical():
    # above the upper NS point (77.765143 rad/s) the torus carried up from inside the window
    # coexists with the stable period-1 orbit reached from rest: hysteresis, not a circle that
    # shrinks to zero at the point (which a supercritical NS point would give)
    torus = classify("quarter-car-2dof-exciter", 77.7, params=QC2_NS)
    assert torus.motion == "quasi-periodic"
    assert np.ptp(torus.poincare[0]) == pytest.approx(0.070950, rel=2e-3)          # R3
    y = torus.poincare[:, -1]
    above = classify("quarter-car-2dof-exciter", 78.5, params=QC2_NS, x0=y[:2], v0=y[2:])
    assert above.motion == "quasi-periodic" and np.ptp(above.poincare[0]) > 0.08
    rest = classify("quarter-car-2dof-exciter", 78.5, params=QC2_NS)
    assert rest.period == 1 and rest.lyapunov[0] == pytest.approx(-0.031981, rel=1e-4)


def test_single_dof_models_cannot_carry_a_torus(tmp_path):
    from qvsym.dynamics.torus import liouville_excludes_torus

    assert "exp(-0.279452 T)" in liouville_excludes_torus(qvsym.load_model("quarter-vehicle").with_params(c1=102.0))
    assert liouville_excludes_torus(qvsym.load_model("duffing").with_params(**TWIN_WELL)) is not None
    assert liouville_excludes_torus(qvsym.load_model("duffing").with_params(c=-0.1)) is None   # negative damping
    assert liouville_excludes_torus(qvsym.load_model("quarter-car-2dof-exciter").with_params(**QC2_NS)) is None
    # a displacement-dependent damper d x^2 x': a(x) = c1 + d x^2 >= c1, still excluded
    toml = tmp_path / "bumpstop.toml"
    toml.write_text('[model]\nname = "qv-damper"\ncoordinates = ["x"]\n[parameters]\nm = 365.0\nc1 = 250.0\n'
                    'd = 2.0e5\nk1 = 17.9e3\nk3 = 7.2e6\nF = 100.0\n[energy]\nkinetic = "m*x_dot**2/2"\n'
                    'potential = "k1*x**2/2 + k3*x**4/4"\ndissipation = "c1*x_dot**2/2 + d*x**2*x_dot**2/2"\n'
                    '[forces]\nx = "F*cos(w*t)"\n')
    assert "a(x) >= 250 > 0" in liouville_excludes_torus(qvsym.load_model(str(toml)))


# ----------------------------------------------------------------------- chaos, kept right

def test_twin_well_chaos_exponent_with_error_bar():
    c = classify("duffing", 1.0, params={**TWIN_WELL, "F": 0.3}, x0=0.5)
    assert c.motion == "chaotic" and c.zero_one_K > 0.9
    # published 0.15894 (ChaosTools.jl issue 301); DOP853 Benettin 0.1586 +- 0.002 (docs/references.md)
    assert abs(c.lyapunov[0] - 0.1586) <= c.lyapunov_error[0] + 0.002
    assert c.lyapunov_error[0] < 0.016
    assert np.sum(c.lyapunov) == pytest.approx(-0.2, abs=1e-6)


def test_ueda_chaos():
    c = classify("duffing", 1.0, params=UEDA, x0=1.0)
    assert c.motion == "chaotic" and c.zero_one_K > 0.9
    # DOP853 Benettin over 20000 periods: 0.1013 +- 0.001 (0.1035 at rtol 1e-9): docs/references.md
    assert abs(c.lyapunov[0] - 0.1013) <= c.lyapunov_error[0] + 0.002
    assert np.sum(c.lyapunov) == pytest.approx(-0.05, abs=1e-4)   # Liouville, to the RK4 error at S = 128


@pytest.mark.slow
def test_ueda_exponent_by_dop853():
    from reference_orbits import benettin

    flow = Flow("duffing", UEDA, 1.0, rtol=1e-10, atol=1e-12)
    lam, err = benettin(flow, np.array([1.0, 0.0]), 200, 4000)
    assert abs(lam - 0.1013) < err + 0.01


# ----------------------------------------------------------------------- the twin-well period doubling

#: DOP853 Floquet multiplier -1 of the period-3 orbit of x'' + 0.2 x' - x + x^3 = F cos t, continued
#: from F = 0.29 (tests/reference_orbits.py period_doubling; docs/references.md)
TWIN_WELL_PD_3_TO_6 = 0.29192774
#: the same for the period-6 orbit continued from F = 0.29213
TWIN_WELL_PD_6_TO_12 = 0.29250509


def _twin_orbit(F, period, guess):
    # the guess lies on the orbit at a nearby F: DOP853 Newton converges from it directly
    # (a 200-period settling run costs ~10 s of scipy and lands on the same orbit)
    return periodic_orbit(Flow("duffing", {**TWIN_WELL, "F": F}, 1.0), np.asarray(guess, float), period)


def test_twin_well_period_doubling_sequence():
    from qvsym.dynamics.shooting import RK4Map, periodic_orbit as rk4_orbit
    from scipy.optimize import brentq

    guess3 = [-0.5859385974912009, 0.7178811191771327]   # on the period-3 orbit at F = 0.29
    below, mu3, lam3, _ = _twin_orbit(0.2910, 3, guess3)
    c3 = classify("duffing", 1.0, params={**TWIN_WELL, "F": 0.2910}, x0=below[0], v0=below[1], transient=20)
    assert c3.period == 3
    np.testing.assert_allclose(c3.lyapunov, lam3, rtol=1e-4)
    # qvsym's own shooting locates the doubling where DOP853 does
    state = {"y": below}

    def gap(F):
        m = qvsym.load_model("duffing").with_params(**TWIN_WELL, F=F)
        orbit = rk4_orbit(RK4Map(m, 1.0, 256), state["y"], 3, np.abs(state["y"]))
        state["y"] = orbit.point
        real = orbit.multipliers[np.abs(orbit.multipliers.imag) < 1e-9].real
        return float(np.min(real) + 1.0) if real.size else 1.0

    assert brentq(gap, 0.2910, 0.2925, xtol=1e-10) == pytest.approx(TWIN_WELL_PD_3_TO_6, abs=2e-6)
    # past it: a stable period-6 orbit, labelled so, with the DOP853 exponents
    m6 = classify("duffing", 1.0, params={**TWIN_WELL, "F": 0.2922}, x0=below[0] + 1e-3, v0=below[1])
    assert m6.period == 6
    ref6, _, lam6 = periodic_orbit(Flow("duffing", {**TWIN_WELL, "F": 0.2922}, 1.0),
                                   np.array(m6.evidence["floquet"]["point"]), 6)[:3]
    np.testing.assert_allclose(m6.lyapunov, lam6, rtol=1e-4)
    # and the carried diagram (Newmark, the same decisions) shows 3, then 6, then 12, then no period,
    # switching where DOP853 puts the doublings
    from qvsym.dynamics.diagram import bifurcation_diagram

    values = np.array([0.2915, 0.2918, 0.2921, 0.2924, 0.29265, 0.2929])
    d = bifurcation_diagram(qvsym.load_model("duffing").with_params(**TWIN_WELL, F=0.29), "F", values, omega=1.0,
                            x0=below[0], v0=below[1], transient=400, samples=96, steps_per_period=256)
    expected = [3 if F < TWIN_WELL_PD_3_TO_6 else 6 if F < TWIN_WELL_PD_6_TO_12 else None for F in values]
    got = list(d.period)
    assert got[:4] == expected[:4], got
    assert got[4] in (12, 0) and got[5] == 0, got     # 12 (or its band) and then no period
