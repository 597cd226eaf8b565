"""Road profiles (qvsym.road) and the ISO 2631-1 figures of merit (qvsym.vehicle.iso2631).

References: ISO 8608:2016 (class means Gd(n0) = 16e-6 4^(k-1) m^3, n0 = 0.1 cycles/m),
ISO 8041:2005 (the weightings' values at the reference frequency 100 rad/s; Wk and Wd against
ISO 2631-1 Table 3 are tested in test_response.py), and closed forms
(VDV and running RMS of a sine, the Fourier integral of a hump, the variance of a power-law PSD).
"""

import math

import numpy as np
import pytest

from qvsym.errors import InputError
from qvsym.road.iso8608 import CLASSES, RoadPSD, class_gd0, class_of
from qvsym.road.obstacles import obstacle_shape, train_fourier
from qvsym.road.profile import RoadProfile
from qvsym.vehicle.iso2631 import WEIGHTINGS, comfort_reaction, comfort_values, point_total_value

@pytest.mark.parametrize("name, value", [("Wd", 0.1261), ("We", 0.06287), ("Wc", 0.5145)])
def test_weightings_at_the_iso8041_reference_frequency(name, value):
    # ISO 8041 states each weighting's value at 100 rad/s (15.915 Hz) to four digits
    assert WEIGHTINGS[name](100 / (2 * math.pi)) == pytest.approx(value, rel=1e-3)


def test_we_is_band_limited_velocity_weighting_above_1hz():
    # We (f3 = f4 = 1 Hz, Q4 = 0.63): between the band limits it falls as 1/f above 1 Hz,
    # |W(f)| f -> f4^2 / f3 ... = 1 Hz times the band limits
    f = np.array([4.0, 8.0])
    ratio = WEIGHTINGS["We"](f) * f
    assert ratio[0] == pytest.approx(ratio[1], rel=2e-2)


def test_vdv_mtvv_crest_of_a_sine():
    a, f, T, dt = 1.3, 2.0, 8.0, 1e-3            # 16 whole periods, 500 samples per period
    t = np.arange(int(round(T / dt))) * dt
    c = comfort_values(a * np.sin(2 * math.pi * f * t), dt, "Wk", weighted=True)
    # the rectangle rule integrates sin^4 exactly over whole periods (more than 4 samples each)
    assert c.vdv == pytest.approx(a * (3 * T / 8) ** 0.25, rel=1e-12)
    assert c.aw == pytest.approx(a / math.sqrt(2), rel=1e-12)
    assert c.mtvv == pytest.approx(a / math.sqrt(2), rel=1e-9)   # 1 s holds two whole periods
    assert c.crest_factor == pytest.approx(math.sqrt(2), rel=1e-5)
    assert c.basic_method_suffices


def test_weighted_signal_of_a_sine_has_the_weighting_gain():
    f, dt = 5.0, 1e-3
    t = np.arange(40000) * dt
    c = comfort_values(np.sin(2 * math.pi * f * t), dt, "Wk")
    # the weighting filter starts from rest; after its transient the RMS is |Wk(5 Hz)| / sqrt 2
    assert c.aw == pytest.approx(WEIGHTINGS["Wk"](f) / math.sqrt(2), rel=2e-3)


def test_point_total_value_and_reactions():
    assert point_total_value({"x": 0.3, "y": 0.4, "z": 1.2}) == pytest.approx(math.sqrt(0.09 + 0.16 + 1.44))
    assert point_total_value({"x": 1.0}, "health") == pytest.approx(1.4)
    assert comfort_reaction(0.2) == "not uncomfortable"
    assert comfort_reaction(0.55) == "a little uncomfortable to fairly uncomfortable"
    assert comfort_reaction(3.0) == "extremely uncomfortable"


def test_class_means():
    assert [class_gd0(c) for c in CLASSES] == pytest.approx([16e-6 * 4 ** k for k in range(8)], rel=1e-15)
    assert class_gd0("c") == pytest.approx(256e-6)
    assert class_of(256e-6 * 1.9) == "C" and class_of(256e-6 * 2.1) == "D"


def test_class_c_profile_recovers_class_and_gd0_by_welch():
    profile = RoadProfile.iso8608("C", 4000.0, seed=3)
    fit = profile.fit_class()
    assert fit.road_class == "C"
    assert fit.gd0 == pytest.approx(class_gd0("C"), rel=0.10)


def test_synthesised_variance_is_the_trapezoid_rule_of_the_psd():
    # amplitudes are deterministic, so the mean square over a period does not depend on the
    # seed; it is the trapezoid rule of the closed-form integral of Gd over the band
    L = 2000.0
    psd = RoadPSD.iso8608("D")
    exact = psd.variance()
    for seed in (0, 7):
        z = RoadProfile.iso8608("D", L, seed=seed).z
        assert np.mean(z ** 2) == pytest.approx(exact, rel=2e-3)
    a, b = RoadProfile.iso8608("D", L, seed=0), RoadProfile.iso8608("D", L, seed=0)
    assert np.array_equal(a.z, b.z)
    assert not np.array_equal(a.z, RoadProfile.iso8608("D", L, seed=1).z)


def test_spline_reproduces_a_harmonic_profile_and_its_derivatives():
    lam, A = 5.0, 0.01
    p = RoadProfile.harmonic(A, lam, 50.0, ds=0.05)
    s = np.linspace(0.0, 49.9, 977)
    k = 2 * math.pi / lam
    np.testing.assert_allclose(p.elevation(s), A * np.cos(k * s), atol=A * 1e-6)
    np.testing.assert_allclose(p.grade(s), -A * k * np.sin(k * s), atol=A * k * 1e-4)
    np.testing.assert_allclose(p.curvature(s), -A * k * k * np.cos(k * s), atol=A * k * k * 2e-2)


@pytest.mark.parametrize("shape", ["half-cosine", "raised-cosine", "table"])
def test_hump_train_fourier_series_against_quadrature(shape):
    h, l, L = 0.08, 3.0, 10.0
    x = np.linspace(-L / 2, L / 2, 400001)
    z, _ = obstacle_shape(x, h, l, shape, ramp=0.6 if shape == "table" else None)
    a = train_fourier(h, l, L, 8, shape, ramp=0.6 if shape == "table" else None)
    quad = [np.trapezoid(z, x) / L] + [2 / L * np.trapezoid(z * np.cos(2 * math.pi * k * x / L), x)
                                       for k in range(1, 9)]
    np.testing.assert_allclose(a, quad, atol=h * 1e-7)


def test_csv_round_trip_and_sums(tmp_path):
    p = RoadProfile.hump(0.05, 2.0, at=3.0, total=20.0, shape="raised-cosine")
    p.to_csv(tmp_path / "p.csv")
    q = RoadProfile.from_csv(tmp_path / "p.csv")
    s = np.linspace(0.0, 20.0, 501)
    np.testing.assert_allclose(q.elevation(s), p.elevation(s), atol=1e-7)
    flat = RoadProfile.flat(20.0)
    np.testing.assert_allclose((p + flat).elevation(s), p.elevation(s), atol=1e-12)


@pytest.mark.parametrize("make, words", [
    (lambda: class_gd0("Z"), "unknown road class"),
    (lambda: RoadProfile.iso8608("C", -5.0), "length must be a positive number"),
    (lambda: RoadProfile.iso8608("C", 100.0, seed=-1), "seed must be a whole number"),
    (lambda: RoadProfile.from_samples([0, 1, 1, 2], [0, 0, 0, 0]), "distances must increase"),
    (lambda: RoadProfile.from_samples([0, 1, 2, 3], [0, float("nan"), 0, 0]), "NaN"),
    (lambda: RoadProfile.hump(0.1, 2.0, shape="bump"), "unknown obstacle shape"),
    (lambda: RoadProfile.flat(10.0).elevation(12.0), "covers 0..10 m"),
])
def test_bad_profile_input_gets_one_clear_line(make, words):
    with pytest.raises(InputError, match=words) as info:
        make()
    assert "\n" not in str(info.value)


def test_bad_csv_names_file_and_line(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("distance_m,elevation_m\n0,0\n1,0.001\n0.5,0\n2,0\n")
    with pytest.raises(InputError, match=r"bad.csv line 4: distance 0.5 does not exceed the previous 1"):
        RoadProfile.from_csv(path)
    path.write_text("distance_m,elevation_m\n0,0\n1,nan\n2,0\n3,0\n")
    with pytest.raises(InputError, match="line 3: NaN"):
        RoadProfile.from_csv(path)
