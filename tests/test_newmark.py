"""Newmark-beta integration (qvsym.time.newmark) against exact solutions, docs/references.md and DOP853."""

import numpy as np
import pytest

import qvsym
from qvsym.errors import InputError
from qvsym.time.newmark import integrate, simulate

BACKENDS = ["numpy", "numba"]


def linear_exact(t, m, c, k, F, w, x0, v0):
    """Exact x(t) of m x'' + c x' + k x = F cos(w t), underdamped, with its transient."""
    D = (k - m * w**2) ** 2 + (c * w) ** 2
    A, Bs = F * (k - m * w**2) / D, F * c * w / D
    wn = np.sqrt(k / m)
    zeta = c / (2 * np.sqrt(k * m))
    wd = wn * np.sqrt(1 - zeta**2)
    C1 = x0 - A
    C2 = (v0 - Bs * w + zeta * wn * C1) / wd
    return np.exp(-zeta * wn * t) * (C1 * np.cos(wd * t) + C2 * np.sin(wd * t)) + A * np.cos(w * t) + Bs * np.sin(w * t)


@pytest.fixture(scope="module")
def linear():
    return qvsym.load_model("duffing").with_params(m=2.0, c=0.3, k=3.0, k3=0.0, F=0.7)


@pytest.mark.parametrize("backend", BACKENDS)
def test_linear_oscillator_matches_exact_solution_with_transient(linear, backend):
    m, c, k, F = 2.0, 0.3, 3.0, 0.7
    omega = np.array([0.6, 1.1, 2.5])
    x0, v0 = np.array([0.4, -0.2, 0.0]), np.array([0.0, 0.5, 1.0])
    errors = []
    for S in (256, 512):
        sim = simulate(linear, omega, record="all", periods=10, steps_per_period=S, x0=x0, v0=v0, transient=0,
                       backend=backend)
        exact = linear_exact(sim.t, m, c, k, F, omega[None, :], x0[None, :], v0[None, :])
        errors.append(np.max(np.abs(sim.q[0] - exact), axis=0) / np.max(np.abs(exact), axis=0))
    # second order: the gap over the whole run (transient included) shrinks 4x per halving of dt
    assert np.all(errors[0] < 1e-3)
    np.testing.assert_allclose(errors[0] / errors[1], 4.0, rtol=0.03)


@pytest.mark.parametrize("beta,ratios", [(0.25, [1.000329, 1.008171, 1.032075, 1.120033]),
                                         (1 / 6, [1.000164, 1.004084, 1.016002, 1.059145])])
def test_period_elongation_matches_references(beta, ratios):
    # undamped unit oscillator; omega = w_n only sets dt = T / S (F = 0)
    model = qvsym.load_model("duffing").with_params(m=1.0, c=0.0, k=1.0, k3=0.0, F=0.0)
    for S, want in zip((100, 20, 10, 5), ratios):
        sim = simulate(model, 1.0, record="all", periods=3, steps_per_period=S, x0=1.0, beta=beta, transient=0)
        x = sim.q[0, :, 0]
        # the discrete solution obeys x_{j+1} + x_{j-1} = 2 cos(W_b) x_j exactly
        j = np.argmax(np.abs(x[1:-1])) + 1
        Wb = np.arccos((x[j + 1] + x[j - 1]) / (2 * x[j]))
        ratio = (2 * np.pi / S) / Wb
        assert abs(ratio - want) < 1e-5, (S, ratio, want)
        # and the closed form of docs/references.md: cos(Wb) = 1 - W^2 / (2 (1 + beta W^2))
        W = 2 * np.pi / S
        assert abs(ratio - W / np.arccos(1 - W**2 / (2 * (1 + beta * W**2)))) < 1e-9
        # no amplitude decay at gamma = 1/2
        assert abs(np.max(np.abs(x[-S:])) - 1.0) < 1.1 * (1 - np.cos(np.pi / S)) + 1e-12


def test_gamma_above_half_damps_numerically():
    model = qvsym.load_model("duffing").with_params(c=0.0, k3=0.0, F=0.0)
    sim = simulate(model, 1.0, record="all", periods=20, steps_per_period=20, x0=1.0, gamma=0.6, beta=0.3025,
                   transient=0)
    peaks = np.max(np.abs(sim.q[0].reshape(-1)[:-1].reshape(20, 20)), axis=1)
    assert peaks[-1] < 0.5 * peaks[0]


@pytest.mark.parametrize("backend", BACKENDS)
def test_steady_state_harmonics_of_linear_oscillator(linear, backend):
    m, c, k, F = 2.0, 0.3, 3.0, 0.7
    omega = np.array([0.6, 1.1, 2.5])
    D = (k - m * omega**2) ** 2 + (c * omega) ** 2
    A, Bs = F * (k - m * omega**2) / D, F * c * omega / D
    # start on the exact steady state: only the O(dt^2) mismatch is left as a transient
    sim = simulate(linear, omega, x0=A, v0=Bs * omega, periods=30, steps_per_period=512, transient=10,
                   backend=backend)  # the default record: summaries only
    X = F / np.sqrt(D)
    np.testing.assert_allclose(sim.harmonics[0, 1], X, rtol=1e-4)
    assert np.all(sim.harmonics[0, 2:] < 1e-7 * X)  # leakage of the decaying O(dt^2) transient
    assert np.all(sim.harmonics[0, 0] < 1e-7 * X)
    np.testing.assert_allclose(sim.max_abs[0], X, rtol=1e-4)
    # the Fourier coefficients are in the IHBM layout: Qc1 = A, Qs1 = B of the particular solution
    np.testing.assert_allclose(sim.coefficients[0, 1], A, rtol=1e-3, atol=1e-5 * X.max())
    np.testing.assert_allclose(sim.coefficients[0, 2], Bs, rtol=1e-3, atol=1e-5 * X.max())
    assert sim.t.shape == (0, 3) and sim.poincare.shape == (2, 21, 3)


def test_engines_agree_and_fallback(monkeypatch):
    model = qvsym.load_model("quarter-car-2dof")
    runs = [simulate(model, [5.0, 12.0, 40.0], record="all", periods=6, steps_per_period=64, transient=3,
                     backend=b)
            for b in BACKENDS]
    assert [r.backend for r in runs] == BACKENDS
    np.testing.assert_allclose(runs[0].q, runs[1].q, rtol=0, atol=1e-12 * np.max(np.abs(runs[0].q)))
    np.testing.assert_allclose(runs[0].poincare, runs[1].poincare, rtol=1e-10, atol=1e-14)
    c = runs[0].coefficients
    np.testing.assert_allclose(runs[1].coefficients, c, rtol=0, atol=1e-12 * np.max(np.abs(c)))
    monkeypatch.setenv("QVSYM_NO_NUMBA", "1")
    auto = simulate(model, [5.0, 12.0, 40.0], record="all", periods=6, steps_per_period=64, transient=3)
    assert auto.backend == "numpy"
    np.testing.assert_array_equal(auto.q, runs[0].q)
    with pytest.raises(InputError, match="numba backend is unavailable"):
        simulate(model, 5.0, record="all", periods=2, steps_per_period=16, backend="numba")


@pytest.mark.parametrize("backend", BACKENDS)
def test_divergence_is_reported_per_trajectory(backend):
    # softening Duffing: x0 = 2 lies beyond the potential barrier at x = 1 and escapes
    model = qvsym.load_model("duffing").with_params(k3=-1.0, F=0.0, c=0.0)
    x0 = np.array([0.5, 2.0, 0.9])
    sim = simulate(model, 1.0, x0=x0, record="all", periods=20, steps_per_period=64, backend=backend, bound=100.0)
    assert sim.diverged.tolist() == [False, True, False]
    assert 0 < sim.diverged_time[1] < 2 * np.pi and np.isnan(sim.diverged_time[[0, 2]]).all()
    diverged = [m for m in sim.messages if "diverged" in m]
    assert len(diverged) == 1 and "trajectory 1" in diverged[0]
    assert np.isnan(sim.final_q[0, 1]) and np.isnan(sim.max_abs[0, 1])
    # the survivors are unaffected by their neighbour's failure
    alone = simulate(model, 1.0, x0=x0[[0, 2]], record="all", periods=20, steps_per_period=64, backend=backend)
    np.testing.assert_array_equal(sim.q[:, :, [0, 2]], alone.q)
    # the undamped bounded orbits keep their amplitude
    np.testing.assert_allclose(sim.max_abs[0, [0, 2]], x0[[0, 2]], rtol=1e-5)


def test_poincare_samples_fall_on_periods(linear):
    sim = simulate(linear, [0.9, 1.7], record="all", periods=12, steps_per_period=32, transient=4, x0=0.1)
    S = 32
    np.testing.assert_array_equal(sim.poincare[0], sim.q[0, 4 * S::S])
    np.testing.assert_array_equal(sim.poincare[1], sim.qd[0, 4 * S::S])
    np.testing.assert_allclose(sim.t[4 * S::S], np.arange(4, 13)[:, None] * 2 * np.pi / sim.omega, rtol=1e-14)
    dec = simulate(linear, [0.9, 1.7], record="all", periods=12, steps_per_period=32, transient=4, x0=0.1,
                   decimate=8)
    np.testing.assert_array_equal(dec.q, sim.q[:, ::8])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("subharmonic,H", [(1, 6), (2, 6), (2, 0)])
def test_harmonics_are_the_dft_of_the_steady_samples(backend, subharmonic, H):
    # The engines sum the DFT window by phase (one add per step) and take the DFT of those v S
    # sums at the end. Independent check: the DFT of the stored samples themselves, every term
    # summed exactly (math.fsum) with cos/sin evaluated afresh; the difference is round-off.
    import math

    model = qvsym.load_model("quarter-vehicle")
    S, periods, transient = 64, 21, 10
    sim = simulate(model, [4.0, 9.0, 23.0], x0=0.01, record="steady", periods=periods, steps_per_period=S,
                   transient=transient, max_harmonic=H, subharmonic=subharmonic, backend=backend)
    steady = periods - transient
    first = periods - (steady // subharmonic) * subharmonic  # first period of the window
    n_dft = (periods - first) * S
    s = first * S + np.arange(n_dft)  # the window's steps; the stored samples start at transient S
    q = sim.q[0, (first - transient) * S:(first - transient) * S + n_dft]
    theta = 2 * np.pi * s / (subharmonic * S)
    worst = 0.0
    for b in range(3):
        ref = [math.fsum(q[:, b]) / n_dft]
        for k in range(1, H + 1):
            ref += [2 * math.fsum(q[:, b] * np.cos(k * theta)) / n_dft, 2 * math.fsum(q[:, b] * np.sin(k * theta)) / n_dft]
        err = np.abs(sim.coefficients[0, :, b] - ref) / np.max(np.abs(ref))
        worst = max(worst, float(err.max()))
    assert worst < 2e-14  # round-off of O(vS) terms on sums of 1e3 samples (measured 1e-15)
    assert np.max(np.abs(sim.coefficients[0, min(H, 1)])) > 1e-5  # a real response (or mean), not zeros


def test_batch_of_parameters_and_initial_states():
    model = qvsym.load_model("quarter-vehicle")
    c1 = np.array([150.0, 250.0, 600.0])
    sim = integrate(model, 7.0, x0=0.01, params={"c1": c1}, periods=30, steps_per_period=64)
    assert sim.params[1].tolist() == c1.tolist() and sim.omega.shape == (3,)
    one = integrate(model.with_params(c1=600.0), 7.0, x0=0.01, periods=30, steps_per_period=64)
    np.testing.assert_allclose(sim.final_q[:, 2], one.final_q[:, 0], rtol=1e-13)
    assert sim.poincare.shape == (2, 31, 3) and sim.q.shape == (1, 0, 3)


@pytest.mark.parametrize("kwargs,match", [
    ({"omega": -1.0}, "omega must be positive"),
    ({"omega": 1.0, "steps_per_period": 1}, "steps_per_period"),
    ({"omega": 1.0, "periods": 10, "transient": 10}, "transient"),
    ({"omega": 1.0, "beta": 0.0}, "beta"),
    ({"omega": [1.0, 2.0], "x0": [0.1, 0.2, 0.3]}, "incompatible batch"),
    ({"omega": 1.0, "params": {"zz": 1.0}}, "unknown parameter"),
    ({"omega": 1.0, "backend": "fortran"}, "unknown backend"),
    ({"omega": np.ones(1000), "periods": 600, "steps_per_period": 256, "record": "all"}, "raise decimate"),
    ({"omega": 1.0, "record": "everything"}, "unknown record"),
    ({"omega": 1.0, "gamma_": 0.5}, "unknown simulate setting"),
])
def test_bad_input_is_refused(kwargs, match):
    with pytest.raises(InputError, match=match):
        simulate("duffing", periods=kwargs.pop("periods", 4), steps_per_period=kwargs.pop("steps_per_period", 16),
                 **kwargs)


def test_undamped_duffing_conserves_energy_over_1000_periods():
    # m x'' + k x + k3 x^3 = 0 from x0 = 1: E = v^2/2 + x^2/2 + x^4/4 is conserved by the flow.
    # Average acceleration keeps the energy error bounded (it oscillates at O(dt^2), no drift):
    # at S = 128 steps per period the bound is 1e-3 relative over 1000 periods (measured
    # 6.69e-4), and the worst error of the last 100 periods equals that of the first 100.
    model = qvsym.load_model("duffing").with_params(m=1.0, c=0.0, k=1.0, k3=1.0, F=0.0)
    sim = simulate(model, 1.0, record="all", periods=1000, steps_per_period=128, x0=1.0, transient=0)
    x, v = sim.q[0, :, 0], sim.qd[0, :, 0]
    err = np.abs((v**2 / 2 + x**2 / 2 + x**4 / 4) / 0.75 - 1)
    assert err.max() < 1e-3
    first, last = err[: 100 * 128].max(), err[-100 * 128:].max()
    assert abs(last - first) < 1e-6 * first


def test_nonlinear_run_converges_to_dop853_at_second_order():
    from scipy.integrate import solve_ivp

    model = qvsym.load_model("quarter-vehicle")
    p = model.params
    w, periods = 7.5, 4
    T = 2 * np.pi / w

    def rhs(t, y):
        x, v = y
        f = (p["c1"] * v + p["c2"] * v**2 + p["k1"] * x + p["k2"] * x**2 + p["k3"] * x**3
             - p["me"] * w**2 * np.cos(w * t))
        return [v, -f / p["m"]]

    # x0 = 5 cm: the cubic spring force equals the linear one, a strongly nonlinear run
    ref = solve_ivp(rhs, (0, periods * T), [0.05, 0.0], method="DOP853", rtol=1e-12, atol=1e-15,
                    dense_output=True)
    errors = []
    for S in (128, 256, 512):
        sim = simulate(model, w, record="all", periods=periods, steps_per_period=S, x0=0.05, transient=0)
        exact = ref.sol(sim.t[:, 0])
        errors.append(np.max(np.abs(sim.q[0, :, 0] - exact[0])) / np.max(np.abs(exact[0])))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.01)
    assert errors[-1] < 1e-4


@pytest.mark.slow  # compiles a kernel for a new model: 60-90 s under load
def test_non_smooth_model_runs_on_the_kernel(tmp_path, monkeypatch):
    # Max() (and Min, Heaviside, sign, abs) have no closed form; their generated scalar kernel
    # is rewritten for numba (qvsym.time.kernel.numba_source) and runs compiled
    path = tmp_path / "liftoff.toml"
    path.write_text('[model]\nname = "liftoff"\ncoordinates = ["x"]\n[parameters]\nm = 1.0\nc = 0.1\n'
                    'k = 1.0\nkc = 4.0\nF = 0.5\n[energy]\nkinetic = "m*x_dot**2/2"\npotential = "k*x**2/2"\n'
                    'dissipation = "c*x_dot**2/2"\n[forces]\nx = "F*cos(w*t) - Max(0, kc*x)"\n')
    model = qvsym.load_model(str(path))
    sim = simulate(model, 1.0, record="all", periods=30, steps_per_period=128, x0=0.3, transient=0)
    assert sim.backend == "numba" and not any("numpy engine used" in m for m in sim.messages)
    ref_np = simulate(model, 1.0, record="all", periods=30, steps_per_period=128, x0=0.3, transient=0,
                      backend="numpy")
    np.testing.assert_allclose(sim.q, ref_np.q, rtol=0, atol=1e-12 * np.max(np.abs(ref_np.q)))
    # bilinear spring (x < 0 feels k, x > 0 feels k + kc), checked against DOP853; the kink
    # at x = 0 costs accuracy at each crossing, hence the looser 5e-3
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        x, v = y
        return [v, 0.5 * np.cos(t) - 0.1 * v - x - max(0.0, 4.0 * x)]

    ref = solve_ivp(rhs, (0, sim.t[-1, 0]), [0.3, 0.0], method="DOP853", rtol=1e-12, atol=1e-14,
                    t_eval=sim.t[:, 0])
    assert np.max(np.abs(sim.q[0, :, 0] - ref.y[0])) < 5e-3 * np.max(np.abs(ref.y[0]))
    # a kernel that does not compile falls back to numpy with one line saying why
    from qvsym.time import kernel

    def broken(*args):
        raise TypeError("no numba today")

    monkeypatch.setattr(kernel, "_build", broken)
    monkeypatch.setattr(kernel, "_KERNELS", {})
    fallback = simulate(model, 1.0, periods=4, steps_per_period=64, x0=0.3)
    assert fallback.backend == "numpy" and any("does not compile" in m for m in fallback.messages)


@pytest.mark.slow  # compiles a kernel for a new model: 60-90 s under load
def test_min_heaviside_sign_abs_compile_on_the_kernel(tmp_path):
    # the other non-smooth functions of the issue in one continuous restoring force; the
    # compiled kernel against the numpy engine (the same generated expressions evaluated by numpy)
    path = tmp_path / "kinks.toml"
    path.write_text('[model]\nname = "kinks"\ncoordinates = ["x"]\n[parameters]\nm = 1.0\nc = 0.1\n'
                    'k = 1.0\nkc = 2.0\nk2 = 0.5\nk3 = 0.3\nk4 = 0.2\nF = 0.5\n[energy]\nkinetic = "m*x_dot**2/2"\n'
                    'potential = "k*x**2/2"\ndissipation = "c*x_dot**2/2"\n[forces]\n'
                    'x = "F*cos(w*t) - kc*x*Heaviside(x) + k2*Min(0, x) - k3*sign(x)*x**2 - k4*Abs(x)*x"\n')
    model = qvsym.load_model(str(path))
    kw = dict(record="all", periods=20, steps_per_period=128, x0=0.3, transient=0)
    sim = simulate(model, [0.8, 1.3], **kw)
    assert sim.backend == "numba" and not any("numpy engine used" in m for m in sim.messages)
    ref = simulate(model, [0.8, 1.3], backend="numpy", **kw)
    assert not np.any(sim.diverged) and np.max(np.abs(ref.q)) > 0.1
    np.testing.assert_allclose(sim.q, ref.q, rtol=0, atol=1e-12 * np.max(np.abs(ref.q)))


def test_numba_source_rewrites_the_non_smooth_forms():
    from qvsym.time.kernel import numba_source

    src = ("def f(q, qd, t, w, p, f, K, C):\n    x = q[0]\n"
           "    f[0] = functools.reduce(numpy.maximum, [0, x]) + functools.reduce(numpy.minimum, [1, x, 2])\n"
           "    K[0, 0] = numpy.select([numpy.less(x, 0), numpy.equal(x, 0), True], [0, 1/2, 1], default=numpy.nan)\n")
    out = numba_source(src)
    assert "functools" not in out and "select" not in out and "numpy.less" not in out
    assert "_maximum(0, x)" in out and "_minimum(_minimum(1, x), 2)" in out and "math.nan" in out
    # the rewritten text computes what numpy computes (Heaviside at, below and above 0)
    import functools
    import math

    def run(text, x):
        f, K = np.zeros(1), np.zeros((1, 1))
        ns = {"numpy": np, "functools": functools, "math": math, "_maximum": max, "_minimum": min}
        exec(text, ns)
        ns["f"](np.array([x]), None, 0.0, 1.0, None, f, K, None)
        return f[0], K[0, 0]

    for x in (-0.5, 0.0, 0.7, 3.0):
        assert run(out, x) == run(src, x)


@pytest.mark.slow  # compiles a second (threaded) kernel: 6-30 s depending on the load
def test_parallel_kernel_matches_serial():
    model = qvsym.load_model("quarter-vehicle")
    omega = np.linspace(3.0, 20.0, 7)
    serial = integrate(model, omega, x0=0.02, periods=12, steps_per_period=64, max_harmonic=3)
    threads = integrate(model, omega, x0=0.02, periods=12, steps_per_period=64, max_harmonic=3, parallel=True)
    assert serial.backend == threads.backend == "numba"
    np.testing.assert_array_equal(serial.poincare, threads.poincare)
    np.testing.assert_array_equal(serial.harmonics, threads.harmonics)


def test_simulate_and_verify_do_not_import_sympy():
    import subprocess
    import sys

    code = ("import sys, qvsym\nfrom qvsym.studies.verify import verify\n"
            "qvsym.simulate('quarter-vehicle', 9.0, periods=3, steps_per_period=32, backend='numpy')\n"
            "verify('duffing', omega=(0.5, 2.5), harmonics=3, refine=False, backend='numpy', steps_per_period=32,"
            " periods=4, transient=2)\n"
            "print('sympy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
