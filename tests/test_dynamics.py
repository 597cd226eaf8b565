"""Nonlinear-dynamics analysis: Lyapunov exponents, 0-1 test, Poincare periods, spectra, classify."""

import math

import numpy as np
import pytest

import qvsym
from qvsym.dynamics.classify import classify
from qvsym.dynamics.lyapunov import (
    integrate_variational,
    lyapunov_spectrum,
    qr_lyapunov,
)
from qvsym.dynamics.poincare import closed_curve_test, detect_period, stroboscopic
from qvsym.dynamics.spectrum import amplitude_spectrum, spectrum_peaks
from qvsym.dynamics.zero_one import zero_one_test
from qvsym.errors import InputError

TWIN_WELL = dict(k=-1.0, c=0.2, k3=1.0, F=0.3)


# ----------------------------------------------------------------- Lyapunov

def _lorenz(sigma=10.0, rho=28.0, beta=8.0 / 3.0):
    def rhs(t, y):
        x, yy, z = y
        return np.array([sigma * (yy - x), x * (rho - z) - yy, x * yy - beta * z])

    def jac(t, y):
        x, yy, z = y
        o, one = np.zeros_like(x), np.ones_like(x)
        return np.array([[-sigma * one, sigma * one, o], [rho - z, -one, -x], [yy, x, -beta * one]])

    return rhs, jac


def _lorenz_spectrum(steps):
    rhs, jac = _lorenz()
    rng = np.random.default_rng(1)
    y0 = np.array([1.0, 1.0, 20.0])[:, None] + rng.standard_normal((3, 16))
    return qr_lyapunov(rhs, jac, y0, dt=0.01, steps=steps, transient_steps=1000, renorm_every=5)


def test_lorenz_spectrum_matches_sprott_short_window():
    # the default-suite version (8000 steps, ~9 s): Sprott's values within the wider error of
    # the shorter window; the 20000-step check below is the tight one
    spec = _lorenz_spectrum(8000)
    assert np.allclose(spec.exponents, [0.9056, 0.0, -14.5723], atol=0.04)
    assert spec.sum == pytest.approx(-(10 + 1 + 8 / 3), abs=1e-3)
    assert spec.largest_error < 0.04


@pytest.mark.slow
def test_lorenz_spectrum_matches_sprott():
    spec = _lorenz_spectrum(20000)     # ~30 s of Python RK4
    assert np.allclose(spec.exponents, [0.9056, 0.0, -14.5723], atol=0.02)
    # the sum is the divergence -(sigma + 1 + beta), exactly for the QR method up to RK4 error
    assert spec.sum == pytest.approx(-(10 + 1 + 8 / 3), abs=1e-3)
    assert spec.largest_error < 0.02


def test_twin_well_duffing_largest_exponent():
    model = qvsym.load_model("duffing").with_params(**TWIN_WELL)
    spec = lyapunov_spectrum(model, 1.0, x0=0.5, periods=300, transient=200, ensemble=16,
                             steps_per_period=128)
    assert spec.largest == pytest.approx(0.159, abs=0.01)
    assert spec.sum == pytest.approx(-0.2, abs=1e-6)  # linear damping: Liouville -c/m


def test_quarter_vehicle_exponents_sum_to_minus_c1_over_m():
    model = qvsym.load_model("quarter-vehicle")
    for omega in (7.0, 15.0):  # period-1 and period-2 motions
        spec = lyapunov_spectrum(model, omega, periods=200, transient=300)
        assert spec.sum == pytest.approx(-250.0 / 365.0, abs=1e-6)
        assert spec.largest < 0


def test_numba_and_numpy_paths_agree():
    model = qvsym.load_model("quarter-car-2dof")
    y0 = np.array([0.01, 0.0, 0.0, 0.0])
    a = integrate_variational(model, 30.0, y0, periods=3, steps_per_period=64, backend="numpy", record=8)
    b = integrate_variational(model, 30.0, y0, periods=3, steps_per_period=64, backend="auto", record=8)
    assert np.allclose(a.poincare, b.poincare, rtol=1e-10, atol=1e-14)
    assert np.allclose(a.logs, b.logs, rtol=1e-9, atol=1e-12)
    assert np.allclose(a.dense[:, 7::8], a.poincare)


def test_rk4_matches_linear_oscillator_exactly():
    # m x'' + c x' + k x = F cos w t: steady amplitude F / sqrt((k - m w^2)^2 + (c w)^2)
    model = qvsym.load_model("duffing").with_params(k3=0.0, c=0.5)
    run = integrate_variational(model, 1.3, np.zeros(2), periods=120, steps_per_period=128, tangent=False,
                                record=64)
    sp = amplitude_spectrum(run.dense[0, :, 0], 2 * np.pi / 1.3 / 64, 1.3, periods=20)
    assert sp.amplitude[20] == pytest.approx(1.0 / math.hypot(1 - 1.3 ** 2, 0.5 * 1.3), rel=1e-6)


# ----------------------------------------------------------------- 0-1 test

def _logistic(N=2000, r=3.97):
    x = np.empty(N)
    x[0] = 0.3
    for i in range(1, N):
        x[i] = r * x[i - 1] * (1 - x[i - 1])
    return x


def test_zero_one_chaotic_and_regular():
    j = np.arange(2000)
    golden = (math.sqrt(5) - 1) / 2
    assert zero_one_test(_logistic()).K > 0.9
    assert zero_one_test(np.full(2000, 0.2)).K == 0.0
    assert abs(zero_one_test(np.where(j % 2, 0.3, 0.1)).K) < 0.1
    assert abs(zero_one_test(np.array([0.1, 0.5, -0.2, 0.7, 0.3])[j % 5]).K) < 0.1
    quasi = 0.2 + np.cos(2 * np.pi * golden * j) + 0.3 * np.sin(4 * np.pi * golden * j + 1)
    assert abs(zero_one_test(quasi).K) < 0.1


def test_zero_one_rejects_short_input():
    with pytest.raises(InputError):
        zero_one_test(np.ones(50))


# ----------------------------------------------------------------- Poincare

def _cycle(points, K=200):
    points = np.asarray(points, dtype=float)  # (d, N)
    return points[:, np.arange(K) % points.shape[1]]


def test_period_detection_exact():
    rng = np.random.default_rng(3)
    for N in (1, 2, 5):
        P = _cycle(rng.standard_normal((2, N)), 200)
        assert detect_period(P, max_period=16).period == N
    golden = (math.sqrt(5) - 1) / 2
    th = 2 * np.pi * golden * np.arange(400)
    quasi = np.array([np.cos(th), 0.5 * np.sin(th)])
    assert detect_period(quasi, max_period=16).period is None
    assert closed_curve_test(quasi).closed
    assert not closed_curve_test(_cycle(rng.standard_normal((2, 5)), 400)).closed
    assert not closed_curve_test(rng.standard_normal((2, 400))).closed


def test_stroboscopic_interpolation():
    t = np.linspace(0, 20, 2001)
    y = np.array([np.sin(1.7 * t)])
    ts, P = stroboscopic(t, y, omega=2.0)
    assert np.allclose(P[0], np.sin(1.7 * ts), atol=1e-7)
    assert np.allclose(np.diff(ts), np.pi)


# ----------------------------------------------------------------- spectrum

def test_amplitude_spectrum_reads_harmonic_amplitudes():
    omega, spp = 3.0, 64
    T = 2 * np.pi / omega
    t = np.arange(spp * 10) * T / spp
    x = 0.5 + 2.0 * np.cos(omega * t + 0.3) + 0.25 * np.sin(3 * omega * t) + 0.1 * np.cos(0.5 * omega * t)
    sp = amplitude_spectrum(x, T / spp, omega)
    amp = dict(zip(np.round(sp.order, 6), sp.amplitude))
    assert amp[0.0] == pytest.approx(0.5)
    assert amp[1.0] == pytest.approx(2.0)
    assert amp[3.0] == pytest.approx(0.25)
    assert amp[0.5] == pytest.approx(0.1)
    assert sp.frequency[10] == pytest.approx(omega / (2 * np.pi))  # order 1 is bin 10 of 10 periods
    peaks = spectrum_peaks(sp, count=2)
    assert [p["order"] for p in peaks] == pytest.approx([1.0, 0.0])
    hann = amplitude_spectrum(x, T / spp, omega, window="flattop")
    assert hann.amplitude[10] == pytest.approx(2.0, rel=1e-3)


# ----------------------------------------------------------------- classify

def test_twin_well_duffing_classified_chaotic():
    c = classify(qvsym.load_model("duffing").with_params(**TWIN_WELL), 1.0, x0=0.5)
    assert c.motion == "chaotic"
    assert c.zero_one_K > 0.9
    assert c.lyapunov[0] == pytest.approx(0.159, abs=0.015)
    assert c.poincare.shape == (2, 500)


def test_quarter_vehicle_period_one_and_two():
    model = qvsym.load_model("quarter-vehicle")
    one = classify(model, 7.0)
    assert (one.motion, one.period) == ("period-1", 1)
    assert abs(one.zero_one_K) < 0.1
    assert np.sum(one.lyapunov) == pytest.approx(-250 / 365, abs=1e-6)
    two = classify(model, 15.0)  # w / w_n = 2.14: period doubled (docs/design.md section 1)
    assert (two.motion, two.period) == ("period-2", 2)
    orders = [p["order"] for p in two.evidence["spectrum_peaks"][:3]]
    assert 0.5 in [round(o, 6) for o in orders]


def test_unbounded_motion():
    # negative linear and cubic stiffness: the state escapes
    c = classify(qvsym.load_model("duffing").with_params(k=-1.0, k3=-1.0), 1.0, x0=2.0, bound=1e3)
    assert c.motion == "unbounded"


def test_quarter_car_2dof_beyond_neimark_sacker_is_quasi_periodic():
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as ns

    model = qvsym.load_model(ns["model"]).with_params(**ns["params"])
    lo, hi = ns["neimark_sacker"]
    inside = classify(model, ns["quasi_periodic_omega"])
    assert lo < ns["quasi_periodic_omega"] < hi
    assert inside.motion == "quasi-periodic"
    assert inside.evidence["curve_test"]["closed"]
    assert abs(inside.zero_one_K) < 0.1
    assert abs(inside.evidence["lyapunov_per_period"][0]) < 0.01
    below = classify(model, lo - 1.5)  # the period-1 orbit is still stable (weakly) here
    assert below.motion == "period-1"


# ----------------------------------------------------------------- bifurcation diagrams, basins

def _ihbm_points(omegas, harmonics=5):
    """Poincare points [x(0), x'(0)] of the resonant period-1 branch of quarter-vehicle by IHBM."""
    curve = qvsym.frc("quarter-vehicle", omega=(min(omegas) - 0.5, max(omegas) + 0.5), harmonics=harmonics)
    out = []
    for w in omegas:
        i = int(np.argmin(np.abs(curve.omega - w)))
        x = curve.layout.synthesize(curve.Q[:, i], np.array([0.0]), 0)[0, 0]
        v = curve.layout.synthesize(curve.Q[:, i], np.array([0.0]), 1)[0, 0] * curve.omega[i]
        out.append((curve.omega[i], x, v))
    return out


def test_bifurcation_diagram_follows_ihbm_branch_and_shows_hysteresis():
    from qvsym.dynamics.diagram import bifurcation_diagram

    model = qvsym.load_model("quarter-vehicle")
    pts = _ihbm_points([12.0, 13.0, 14.0])
    omegas = np.array([p[0] for p in pts])
    d = bifurcation_diagram(model, "omega", omegas, x0=pts[0][1], v0=pts[0][2], transient=150, samples=16)
    for (w, x, v), P, per in zip(pts, d.poincare, d.period):
        assert per == 1
        assert P[-1, 0] == pytest.approx(x, rel=2e-3)  # Newmark (S = 128) against IHBM (H = 5)
        assert P[-1, 1] == pytest.approx(v, rel=5e-3)
    # from rest the sweep takes the non-resonant branch, which doubles its period near 14.5 rad/s
    both = bifurcation_diagram(model, "omega", np.linspace(13.5, 17.5, 9), direction="both", samples=32)
    fwd, bwd = both.period[both.sweep == "forward"], both.period[both.sweep == "backward"][::-1]
    assert fwd[0] == 1 and fwd[-1] == 2  # period 2 carried up to 17.5 rad/s
    assert bwd[-1] == 1 and bwd[0] == 1  # period 1 reached from rest at 17.5 rad/s and carried down
    js = both.to_json()
    assert len(js["values"]) == len(js["poincare"]) == 18 and js["direction"] == "both"
    assert len(js["poincare"][0]) == 32 and len(js["poincare"][0][0]) == 2


def test_bifurcation_in_a_model_parameter_and_fresh_starts():
    from qvsym.dynamics.diagram import bifurcation_diagram

    model = qvsym.load_model("quarter-vehicle")
    d = bifurcation_diagram(model, "c1", [150.0, 250.0, 600.0], omega=15.0, carry=False, samples=32)
    assert list(d.period) == [2, 2, 1]  # enough damping removes the period doubling
    with pytest.raises(InputError):
        bifurcation_diagram(model, "c1", [1.0], omega=None)
    with pytest.raises(InputError):
        bifurcation_diagram(model, "nope", [1.0], omega=15.0)


def test_basins_of_coexisting_attractors():
    from qvsym.dynamics.basins import basins_of_attraction

    b = basins_of_attraction("quarter-vehicle", 17.0, (-0.1, 0.1), (-1.5, 1.5), grid=(16, 16))
    assert sorted(a.period for a in b.attractors) == [1, 1, 2]
    assert sum(a.count for a in b.attractors) == b.labels.size
    # each attractor is confirmed by the independent RK4 integrator of classify
    for a in b.attractors:
        c = classify("quarter-vehicle", 17.0, x0=a.points[0, 0], v0=a.points[1, 0], transient=20)
        assert c.period == a.period
        assert np.min(np.abs(c.poincare[0, -1] - a.points[0])) < 1e-3 * a.max_abs


# ----------------------------------------------------------------- quarter-vehicle route to chaos

def test_quarter_vehicle_period_doubling_cascade_to_chaos():
    from qvsym.studies.examples import CHAOS_EXAMPLE as ex
    from qvsym.studies.examples import chaos_example_diagram

    model = qvsym.load_model(ex["model"]).with_params(**ex["params"])
    wn = ex["omega_n"]
    assert wn == pytest.approx(math.sqrt(model.params["k1"] / model.params["m"]), rel=1e-6)
    d = chaos_example_diagram()
    r = d.values / wn
    per = list(d.period)
    first = {p: per.index(p) for p in (2, 4, 8, 16) if p in per}
    assert list(first) == [2, 4, 8, 16] and sorted(first.values()) == list(first.values())
    chaos = [i for i, p in enumerate(per) if p == 0 and i > first[16]]
    lo, hi = ex["chaotic_band"]["newmark_S512"]
    assert chaos and lo - 5e-4 <= r[chaos[0]] and r[chaos[-1]] <= hi + 5e-4
    assert per[-1] in (1, 2)  # the crisis ends the band on a periodic orbit
    assert r[first[4]] == pytest.approx(ex["period_doubling"]["2->4"], abs=0.01)
    assert r[first[8]] == pytest.approx(ex["period_doubling"]["4->8"], abs=5e-4)
    assert r[first[16]] == pytest.approx(ex["period_doubling"]["8->16"], abs=5e-4)


def test_quarter_vehicle_chaotic_band_evidence():
    from qvsym.studies.examples import CHAOS_EXAMPLE as ex

    model = qvsym.load_model(ex["model"]).with_params(**ex["params"])
    x0, v0 = ex["chaotic_state"]
    c = classify(model, ex["chaotic_omega"], x0=x0, v0=v0, steps_per_period=256, periods=2000, transient=100)
    assert c.motion == "chaotic"
    assert c.lyapunov[0] == pytest.approx(ex["lyapunov"][0], abs=0.03)
    assert c.lyapunov[0] > 3 * c.evidence["lyapunov_error"]
    assert np.sum(c.lyapunov) == pytest.approx(-102.0 / 365.0, abs=1e-5)
    assert c.zero_one_K > 0.9 and c.evidence["bands"] >= 2


def test_cli_classify_and_bifurcation_figures(tmp_path):
    import json

    from qvsym.cli import main

    js, fig = tmp_path / "c.json", tmp_path / "c.png"
    assert main(["classify", "quarter-vehicle", "--omega", "15", "--json", str(js), "--plot", str(fig), "--quiet"]) == 0
    data = json.loads(js.read_text())
    assert (data["motion"], data["period"]) == ("period-2", 2)
    assert fig.stat().st_size > 20000
    bj, bf = tmp_path / "b.json", tmp_path / "b.png"
    assert main(["bifurcation", "quarter-vehicle", "--range", "13:17:5", "--direction", "both", "--samples", "8",
                 "--transient", "100", "--json", str(bj), "--plot", str(bf), "--quiet"]) == 0
    data = json.loads(bj.read_text())
    assert data["direction"] == "both" and len(data["poincare"]) == 10 and data["period"][4] == 2
    assert bf.stat().st_size > 10000
    assert main(["classify", "quarter-vehicle", "--omega", "15", "--steps-per-period", "100"]) == 2


def test_classify_settings_and_cli_options(tmp_path, capsys):
    import json

    from qvsym.cli import main
    from qvsym.dynamics.classify import ClassifySettings

    with pytest.raises(InputError, match="unknown option"):
        classify("quarter-vehicle", 7.0, periods=200, lambda_tolerance=0.1)
    with pytest.raises(InputError, match="multiple of 32"):
        ClassifySettings(steps_per_period=100)
    s = ClassifySettings(transient=50)
    assert s.max_transient == 20000 and s.max_periods == 8192 and s.window == 128
    js = tmp_path / "c.json"
    assert main(["classify", "quarter-vehicle", "--omega", "7", "--no-step-check", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    data = json.loads(js.read_text())
    assert data["motion"] == "period-1" and list(data["evidence"]["attractor_by_step"]) == ["128"]
    # the exact exponents of the period-1 orbit: both -c1/(2m) (complex pair, Liouville)
    assert data["lyapunov"] == pytest.approx([-250 / 730] * 2, rel=1e-6) and len(data["lyapunov_error"]) == 2
    assert "Floquet multipliers of the orbit" in out and "+-" in out
