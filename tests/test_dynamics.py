"""Nonlinear-dynamics analysis: Lyapunov exponents, 0-1 test, Poincare periods, spectra, classify."""

import math

import numpy as np
import pytest

import qvsym
from qvsym.classify import classify
from qvsym.errors import InputError
from qvsym.lyapunov import integrate_variational, lyapunov_spectrum, qr_lyapunov
from qvsym.poincare import closed_curve_test, detect_period, stroboscopic
from qvsym.spectrum import amplitude_spectrum, spectrum_peaks
from qvsym.zero_one import zero_one_test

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


def test_lorenz_spectrum_matches_sprott():
    rhs, jac = _lorenz()
    rng = np.random.default_rng(1)
    y0 = np.array([1.0, 1.0, 20.0])[:, None] + rng.standard_normal((3, 16))
    spec = qr_lyapunov(rhs, jac, y0, dt=0.01, steps=20000, transient_steps=1000, renorm_every=5)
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
    two = classify(model, 15.0)  # w / w_n = 2.14: period doubled (DESIGN.md section 1)
    assert (two.motion, two.period) == ("period-2", 2)
    orders = [p["order"] for p in two.evidence["spectrum_peaks"][:3]]
    assert 0.5 in [round(o, 6) for o in orders]


def test_unbounded_motion():
    # negative linear and cubic stiffness: the state escapes
    c = classify(qvsym.load_model("duffing").with_params(k=-1.0, k3=-1.0), 1.0, x0=2.0, bound=1e3)
    assert c.motion == "unbounded"
