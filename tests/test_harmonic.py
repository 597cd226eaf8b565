"""Closed-form projection against AFT, Jacobians against finite differences, structure."""

import numpy as np
import pytest

import qvsym
from qvsym.codegen.loader import load_module
from qvsym.codegen.naming import committed_dirs
from qvsym.codegen.committed import COMMITTED
from qvsym.errors import GenerationError

FUNCS = ["residual", "jacobian", "residual_jacobian", "jacobian_params", "velocity_jacobian"]
CASES = [(name, H, v) for name, by_v in COMMITTED.items() for v, hs in by_v.items() for H in hs]


def _random_point(model, hs, rng, B=5, scale=0.05):
    Q = rng.normal(size=(hs.size, B)) * scale
    w = rng.uniform(0.5, 12.0, B)
    p0 = np.array(model.parameter_vector())
    p = p0[:, None] * rng.uniform(0.5, 1.5, (len(p0), B))
    return Q, w, p


@pytest.mark.parametrize("name,H,v", CASES)
def test_closed_form_equals_aft(name, H, v, rng):
    """AFT is exact here: the sample count default_samples() picks exceeds
    (d + 1) H + 2 r v for state degree d (3 for every preset) and forcing ratio r = 1, so
    every trigonometric product of the projection is sampled without aliasing and the
    discrete Fourier sums equal the integrals."""
    model = qvsym.load_model(name)
    cf = qvsym.harmonic_system(model, H, v)
    af = qvsym.harmonic_system(model, H, v, method="aft")
    assert af.module.samples > 4 * H + 2 * v
    Q, w, p = _random_point(model, cf, rng)
    for fn in FUNCS:
        a, b = getattr(cf, fn)(Q, w, p), getattr(af, fn)(Q, w, p)
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            assert x.shape == y.shape
            scale = np.max(np.abs(y))
            assert np.max(np.abs(x - y)) <= 1e-12 * scale, (fn, np.max(np.abs(x - y)) / scale)


@pytest.mark.parametrize("name", list(COMMITTED))
def test_jacobians_equal_central_differences(name, rng):
    model = qvsym.load_model(name)
    hs = qvsym.harmonic_system(model, 3)
    Q, w, p = _random_point(model, hs, rng, B=1)
    Q, w, p = Q[:, 0], float(w[0]), p[:, 0]
    R, JQ, Jw = hs.residual_jacobian(Q, w, p)
    Jp = hs.jacobian_params(Q, w, p)
    scale = np.max(np.abs(JQ))
    for j in range(hs.size):
        h = 1e-6 * max(1.0, abs(Q[j]))
        e = np.zeros_like(Q)
        e[j] = h
        fd = (hs.residual(Q + e, w, p) - hs.residual(Q - e, w, p)) / (2 * h)
        assert np.allclose(JQ[:, j], fd, rtol=1e-6, atol=1e-7 * scale)
    h = 1e-6 * w
    fd = (hs.residual(Q, w + h, p) - hs.residual(Q, w - h, p)) / (2 * h)
    assert np.allclose(Jw, fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(Jw)))
    for k in range(len(p)):
        # a larger relative step: R is polynomial of low degree in each parameter (truncation
        # error ~1e-8), and small parameters (tire damping 50 N s/m beside 1e5 N/m stiffness
        # terms) would otherwise drown in round-off
        h = 1e-4 * abs(p[k])
        e = np.zeros_like(p)
        e[k] = h
        fd = (hs.residual(Q, w, p + e) - hs.residual(Q, w, p - e)) / (2 * h)
        assert np.allclose(Jp[:, k], fd, rtol=1e-6, atol=1e-7 * max(np.max(np.abs(Jp[:, k])), 1e-300))


def test_time_domain_tangents_equal_central_differences(preset, rng):
    td = qvsym.time_domain(preset)
    n = preset.n_dof
    q, qd = rng.normal(size=n) * 0.05, rng.normal(size=n) * 0.3
    t, w, p = 0.37, 6.0, np.array(preset.parameter_vector())
    f, K, C = td.force_and_tangents(q, qd, t, w, p)
    for j in range(n):
        e = np.zeros(n)
        e[j] = 1e-6
        assert np.allclose(K[:, j], (td.force(q + e, qd, t, w, p) - td.force(q - e, qd, t, w, p)) / 2e-6,
                           rtol=1e-6, atol=1e-6 * np.max(np.abs(K)))
        assert np.allclose(C[:, j], (td.force(q, qd + e, t, w, p) - td.force(q, qd - e, t, w, p)) / 2e-6,
                           rtol=1e-6, atol=1e-6 * np.max(np.abs(C)))


def test_linear_oscillator_residual_is_the_hb_matrix_equation(rng):
    model = qvsym.Model("linear", ("x",), (("m", 2.0), ("c", 0.3), ("k", 5.0), ("F", 1.5)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2", dissipation="c*x_dot**2/2",
                        forces=(("x", "F*cos(w*t)"),))
    hs = qvsym.harmonic_system(model, 3)
    Q = rng.normal(size=7)
    w = 1.7
    R = hs.residual(Q, w)
    m, c, k, F = 2.0, 0.3, 5.0, 1.5
    expect = [k * Q[0]]
    for j in range(1, 4):
        a, b = Q[2 * j - 1], Q[2 * j]
        expect += [(k - m * (j * w) ** 2) * a + c * j * w * b - (F if j == 1 else 0),
                   (k - m * (j * w) ** 2) * b - c * j * w * a]
    assert np.allclose(R, expect, rtol=1e-14, atol=1e-14)


def test_odd_nonlinearity_keeps_even_harmonics_zero(rng):
    hs = qvsym.harmonic_system("duffing", 7)
    Q = rng.normal(size=(hs.size, 3))
    lay = hs.layout
    even = [lay.index(0, 0)] + [lay.index(0, k, s) for k in (2, 4, 6) for s in "cs"]
    Q[even] = 0.0
    R = hs.residual(Q, np.array([0.5, 1.0, 2.0]))
    assert np.all(R[even] == 0.0)
    assert np.all(np.abs(R[[lay.index(0, 3, "c")]]) > 0)


def test_quadratic_terms_feed_dc_and_even_harmonics():
    hs = qvsym.harmonic_system("quarter-vehicle", 5)
    lay = hs.layout
    Q = np.zeros(hs.size)
    Q[lay.index(0, 1, "c")] = 0.02
    R = hs.residual(Q, 7.0)
    # k2 x^2 + c2 x'^2 with x = A cos: DC (k2 + c2 w^2) A^2 / 2, second harmonic (k2 - c2 w^2) A^2 / 2
    A, w, k2, c2 = 0.02, 7.0, 1.8e5, 300.0
    assert R[lay.index(0, 0)] == pytest.approx((k2 + c2 * w**2) * A**2 / 2 + 7.2e6 * 0 , rel=1e-12)
    assert R[lay.index(0, 2, "c")] == pytest.approx((k2 - c2 * w**2) * A**2 / 2, rel=1e-12)


def test_new_nonlinear_term_end_to_end(tmp_path, rng, monkeypatch):
    """A progressive spring k5 x^5 (symmetric, so not a bump stop) and a damper d x^2 x_dot added
    in a TOML file: generated on first use into the cache, reused on the second, and equal to AFT."""
    path = tmp_path / "progressive.toml"
    path.write_text("""
[model]
name = "progressive-spring"
coordinates = ["x"]
[parameters]
m = 365.0
c1 = 250.0
k1 = 17.9e3
k3 = 7.2e6
k5 = 4.0e9
d = 2.0e5
me = 5.5
[energy]
kinetic = "m*x_dot**2/2"
potential = "k1*x**2/2 + k3*x**4/4 + k5*x**6/6"
dissipation = "c1*x_dot**2/2 + d*x**2*x_dot**2/2"
[forces]
x = "me*w**2*cos(w*t)"
""")
    model = qvsym.load_model(str(path))
    hs = qvsym.harmonic_system(model, 5)
    td = load_module(model)
    assert td.STATE_DEGREE == 5
    af = qvsym.harmonic_system(model, 5, method="aft")
    assert af.module.samples > 6 * 5 + 2
    Q, w, p = _random_point(model, hs, rng, scale=0.03)
    for fn in ("residual", "jacobian_params"):
        a, b = getattr(hs, fn)(Q, w, p), getattr(af, fn)(Q, w, p)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))
    import os

    cache = os.environ["QVSYM_CACHE_DIR"]
    files = sorted(os.listdir(cache))
    assert any(f.startswith("progressive_spring_h5_") for f in files)
    mtime = {f: os.stat(os.path.join(cache, f)).st_mtime_ns for f in files}
    qvsym.harmonic_system(model, 5)  # reused, not rebuilt
    assert {f: os.stat(os.path.join(cache, f)).st_mtime_ns for f in files} == mtime


def test_non_polynomial_term_refused_in_closed_form_and_handled_by_aft(rng):
    model = qvsym.Model("abs-damper", ("x",), (("m", 1.0), ("c", 0.1), ("k", 1.0), ("F", 0.5)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2",
                        forces=(("x", "F*cos(w*t) - c*x_dot*abs(x_dot)"),))
    with pytest.raises(GenerationError, match=r"method='auto'.*method='aft'"):
        qvsym.harmonic_system(model, 3, method="closed-form")
    assert qvsym.harmonic_system(model, 3).method == "piecewise"     # the default chooses the exact projection
    af = qvsym.harmonic_system(model, 3, method="aft", samples=512)
    Q = rng.normal(size=7) * 0.3
    R = af.residual(Q, 1.3)
    # check one component against quadrature of the time signal
    th = np.linspace(0, 2 * np.pi, 20001)[:-1]
    x = af.layout.synthesize(Q, th)[0]
    xd = af.layout.synthesize(Q, th, 1)[0] * 1.3
    xdd = af.layout.synthesize(Q, th, 2)[0] * 1.3**2
    g = xdd + x + 0.1 * xd * np.abs(xd) - 0.5 * np.cos(th)
    assert R[1] == pytest.approx(2 * np.mean(g * np.cos(th)), abs=1e-6)


def test_committed_modules_are_found_without_generation(preset):
    td = load_module(preset, generate=False)
    assert any(str(d) in td.__file__ for d in map(str, committed_dirs()))
    hs = qvsym.harmonic_system(preset, 3)
    assert hs.module.FINGERPRINT == preset.fingerprint


def test_stale_cache_entry_is_rebuilt(tmp_path, monkeypatch):
    model = qvsym.Model("stale-test", ("x",), (("m", 1.0), ("k", 1.0), ("F", 1.0)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2", forces=(("x", "F*cos(w*t)"),))
    import os

    hs = qvsym.harmonic_system(model, 1)
    path = hs.module.__file__
    with open(path, "w") as fh:
        fh.write("this is not python (")
    hs2 = qvsym.harmonic_system(model, 1)
    assert os.path.samefile(hs2.module.__file__, path)
    assert np.allclose(hs2.residual(np.zeros(3), 1.0), [0, -1, 0])


# ----------------------------------------------------------------- outputs and inputs

RESPONSE_CASES = [(name, H, v) for name, H, v in CASES if qvsym.load_model(name).output_names]


@pytest.mark.parametrize("name,H,v", RESPONSE_CASES)
def test_output_and_input_harmonics_closed_form_equal_aft(name, H, v, rng):
    """The generated output_harmonics / input_harmonics against AFT of the generated
    output_values / input_values (exact sample count for the output degree: no aliasing)."""
    model = qvsym.load_model(name)
    cf = qvsym.harmonic_system(model, H, v)
    af = qvsym.harmonic_system(model, H, v, method="aft")
    assert hasattr(cf.module, "output_harmonics") and not hasattr(af.responses(), "residual")
    Q, w, p = _random_point(model, cf, rng)
    for a, b in ((cf.output_harmonics(Q, w, p), af.output_harmonics(Q, w, p)),
                 (cf.input_harmonics(w, p), af.input_harmonics(w, p))):
        assert a.shape == b.shape and a.shape[1:] == (2 * H + 1, 5)
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))
    # one point, scalar arguments, matches the batch
    one = cf.output_harmonics(Q[:, 0], float(w[0]), p[:, 0])
    np.testing.assert_allclose(one, cf.output_harmonics(Q, w, p)[..., 0], rtol=1e-14, atol=1e-300)


def test_time_domain_outputs_of_the_road_car_written_out(rng):
    td = qvsym.time_domain("quarter-car-2dof")
    m = qvsym.load_model("quarter-car-2dof").params
    q, qd = rng.normal(size=(2, 3)) * 0.02, rng.normal(size=(2, 3)) * 0.3
    t, w = rng.uniform(0, 1, 3), rng.uniform(3, 60, 3)
    p = np.array(qvsym.load_model("quarter-car-2dof").parameter_vector())
    out = td.output_values(q, qd, t, w, p)
    y, yd = m["Y"] * np.cos(w * t), -m["Y"] * w * np.sin(w * t)
    s, sd = q[0] - q[1], qd[0] - qd[1]
    Fs = m["cs"] * sd + m["cs2"] * sd**2 + m["ks"] * s + m["ks2"] * s**2 + m["ks3"] * s**3
    tire = m["kt"] * (y - q[1]) + m["ct"] * (yd - qd[1])
    expected = [s, tire, tire / ((m["ms"] + m["mu"]) * 9.81), -Fs / m["ms"]]
    np.testing.assert_allclose(out, expected, rtol=1e-13)
    np.testing.assert_allclose(td.input_values(t, w, p)[0], y, rtol=1e-15)
    assert td.OUTPUTS == ("travel", "tire_force", "tire_load_ratio", "body_acc") and td.OUTPUT_DEGREE == 3


def test_non_polynomial_output_is_left_to_aft(rng):
    model = qvsym.Model("clipped", ("x",), (("m", 1.0), ("c", 0.1), ("k", 1.0), ("F", 0.5)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2", dissipation="c*x_dot**2/2",
                        forces=(("x", "F*cos(w*t)"),), outputs=(("stop", "Max(x - 1/2, 0)"), ("acc", "x_ddot")))
    hs = qvsym.harmonic_system(model, 3)
    assert not hasattr(hs.module, "output_harmonics") and hs.output_names == ("stop", "acc")
    Q = rng.normal(size=7) * 0.5
    O = hs.output_harmonics(Q, 1.3)
    th = np.linspace(0, 2 * np.pi, 40001)[:-1]
    x = hs.layout.synthesize(Q, th)[0]
    # AFT with the default 16 H + 64 samples on a kink: first-order agreement with quadrature
    assert O[0, 0] == pytest.approx(np.mean(np.maximum(x - 0.5, 0)), abs=2e-3)
    # the polynomial output beside it is exact: -(c x' + k x - F cos) / m
    xd = hs.layout.synthesize(Q, th, 1)[0] * 1.3
    acc = -(0.1 * xd + x - 0.5 * np.cos(th))
    assert O[1, 1] == pytest.approx(2 * np.mean(acc * np.cos(th)), abs=1e-12)
