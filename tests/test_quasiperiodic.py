"""Two-frequency harmonic balance (qvsym.quasiperiodic): the engine, two-tone forced
responses and the autonomous torus of an uncoupled pair, each against an independent answer."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import qvsym
from qvsym.errors import InputError
from qvsym.quasiperiodic.basis import Truncation
from qvsym.quasiperiodic.forced import solve_two_tone, two_tone_response
from qvsym.quasiperiodic.neimark_sacker import torus_at
from qvsym.quasiperiodic.solution import Torus, locked_ratio
from qvsym.quasiperiodic.system import two_frequency_system

R2 = np.sqrt(2.0)


def linear_two_tone():
    """Two masses, springs and dampers; the first forced at w, the second at r w (phase phi)."""
    return qvsym.Model(
        name="two-tone-linear", coordinates=("x1", "x2"),
        parameters=(("m1", 1.0), ("m2", 0.5), ("k1", 4.0), ("k2", 2.0), ("c1", 0.1), ("c2", 0.05),
                    ("F1", 1.0), ("F2", 0.5), ("phi", 0.0)),
        kinetic="m1*x1_dot**2/2 + m2*x2_dot**2/2", potential="k1*x1**2/2 + k2*(x2 - x1)**2/2",
        dissipation="c1*x1_dot**2/2 + c2*(x2_dot - x1_dot)**2/2",
        forces=(("x1", "F1*cos(w*t)"), ("x2", "F2*cos(phi)")))


def superposition(tr, w, r):
    """Exact steady state of linear_two_tone: H(w) F1 e^(i w t) + H(r w) F2 e^(i r w t)."""
    M, K = np.diag([1.0, 0.5]), np.array([[6.0, -2.0], [-2.0, 2.0]])
    C = np.array([[0.15, -0.05], [-0.05, 0.05]])
    X1 = np.linalg.solve(K - w ** 2 * M + 1j * w * C, [1.0, 0.0])
    X2 = np.linalg.solve(K - (r * w) ** 2 * M + 1j * r * w * C, [0.0, 0.5])
    ref = np.zeros((tr.width, 2))
    for (k1, k2), X in (((1, 0), X1), ((0, 1), X2)):
        ref[tr.row(k1, k2, "c")], ref[tr.row(k1, k2, "s")] = X.real, -X.imag
    return ref


def test_truncation_layout_and_exact_projection():
    tr = Truncation((3, 2), 2, (15, 9))
    assert len(tr.pairs) == ((2 * 3 + 1) * (2 * 2 + 1) - 1) // 2 == 17
    assert tr.row(-1, 2, "s") == tr.row(1, -2, "s")   # -k is the same pair
    np.testing.assert_allclose(tr.P @ tr.E, np.eye(tr.width), atol=1e-13)
    with pytest.raises(InputError, match="outside the truncation"):
        tr.row(4, 0)
    with pytest.raises(InputError, match="exceed 2 H"):
        Truncation((3, 2), 2, (6, 9))


def test_jacobians_match_central_differences():
    model = qvsym.load_model("quarter-car-2dof-exciter").with_params(cs=200.0, me=2.0)
    system = two_frequency_system(model, (3, 2))
    x = np.random.default_rng(1).normal(size=system.size) * 0.01
    w, w2 = 75.8, 6.9
    R, J, Jw, Jw2 = system.residual_jacobian(x, w, w2)
    h = 1e-7
    Jn = np.column_stack([(system.residual(x + h * e, w, w2) - system.residual(x - h * e, w, w2)) / (2 * h)
                          for e in np.eye(system.size)])
    # central differences carry O(h^2) truncation and O(eps/h) round-off: about 1e-9 relative
    assert np.max(np.abs(J - Jn)) < 1e-8 * np.max(np.abs(J))
    for d, (a, b) in ((Jw, ((w + 1e-5, w2), (w - 1e-5, w2))), (Jw2, ((w, w2 + 1e-5), (w, w2 - 1e-5)))):
        fd = (system.residual(x, *a) - system.residual(x, *b)) / 2e-5
        assert np.max(np.abs(d - fd)) < 1e-7 * np.max(np.abs(d))


def test_default_grid_is_exact_for_a_polynomial_model():
    # N = (d + 1) H + 2 F + 1 samples per direction: more samples must not change the residual
    model = qvsym.load_model("quarter-car-2dof-exciter")
    base = two_frequency_system(model, (4, 3))
    fine = two_frequency_system(model, (4, 3), samples=(base.truncation.samples[0] + 9,
                                                        base.truncation.samples[1] + 7))
    x = np.random.default_rng(2).normal(size=base.size) * 0.02
    a, b = base.residual(x, 70.0, 6.5), fine.residual(x, 70.0, 6.5)
    assert np.max(np.abs(a - b)) < 1e-11 * np.max(np.abs(a))
    coarse = two_frequency_system(model, (4, 3), samples=(base.truncation.samples[0] - 4, 9))
    assert np.max(np.abs(coarse.residual(x, 70.0, 6.5) - a)) > 1e-6 * np.max(np.abs(a))  # aliasing


def test_two_tone_linear_against_exact_superposition():
    model = linear_two_tone()
    system = two_frequency_system(model, (2, 2), "phase", "phi")
    tor = solve_two_tone(system, 1.3, R2)
    ref = superposition(system.truncation, 1.3, R2)
    assert np.max(np.abs(tor.coefficients - ref)) < 1e-10 * np.max(np.abs(ref))
    branch = two_tone_response(model, "phi", R2, omega=(0.5, 2.0), harmonics=(2, 2))
    assert branch.success and branch.omega[-1] >= 2.0 and branch.kind == "two-tone"
    assert np.all(branch.omega2 == R2 * branch.omega)
    worst = max(np.max(np.abs(C - superposition(branch.truncation, w, R2)))
                for w, C in zip(branch.omega, branch.coefficients))
    assert worst < 1e-10 * np.max(np.abs(branch.coefficients))
    # the corrector of .at() lands on the exact answer between continuation points
    np.testing.assert_allclose(branch.at(1.234).coefficients, superposition(branch.truncation, 1.234, R2),
                               atol=1e-10 * np.max(np.abs(branch.coefficients)))


def duffing_two_tone():
    return qvsym.Model(
        name="duffing-two-tone", coordinates=("x",),
        parameters=(("m", 1.0), ("c", 0.2), ("k", 1.0), ("k3", 0.5), ("F1", 0.3), ("F2", 0.2), ("phi", 0.0)),
        kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4", dissipation="c*x_dot**2/2",
        forces=(("x", "F1*cos(w*t) + F2*cos(phi)"),))


def test_two_tone_duffing_against_dop853():
    model = duffing_two_tone()
    w, r = 1.2, (np.sqrt(5.0) - 1.0) / 2.0
    tori = {H: solve_two_tone(two_frequency_system(model, (H, H), "phase", "phi"), w, r) for H in (7, 11)}
    system = two_frequency_system(model, (2, 2), "phase", "phi")
    tm, p = system.time, system.params.copy()
    iphi = list(model.parameter_names).index("phi")

    def rhs(t, y):
        pp = p.copy()
        pp[iphi] = r * w * t
        f = tm.force(np.array([y[0]]), np.array([y[1]]), t, w, pp)
        return [y[1], -float(np.asarray(f)[0])]

    # from the torus state at t = 0 (theta1 = theta2 = 0); damping c / 2m = 0.1 1/s, so any
    # error of the start has decayed by e^-20 after 200 s
    t = np.linspace(200.0, 260.0, 1201)
    sol = solve_ivp(rhs, (0.0, 260.0), tori[11].at_time(0.0), method="DOP853", rtol=1e-12, atol=1e-13, t_eval=t)
    err = {H: np.max(np.abs(sol.y[0] - tor.at_time(t)[0])) for H, tor in tori.items()}
    size = np.max(np.abs(sol.y[0]))
    # spectral convergence in the box (measured: 2.8e-6 at H = 7, 2.0e-9 at H = 11)
    assert err[11] < 1e-8 * size
    assert err[7] > 100 * err[11]


def uncoupled_pair(mu=0.2):
    """A forced linear oscillator x and an autonomous van der Pol oscillator y, not coupled."""
    return qvsym.Model(
        name="forced-and-van-der-pol", coordinates=("x", "y"),
        parameters=(("k", 4.0), ("c", 0.1), ("F", 1.0), ("mu", mu)),
        kinetic="x_dot**2/2 + y_dot**2/2", potential="k*x**2/2 + y**2/2",
        dissipation="c*x_dot**2/2 - mu*(1 - y**2)*y_dot**2/2",
        forces=(("x", "F*cos(w*t)"),))


def test_autonomous_torus_of_an_uncoupled_pair():
    mu, w = 0.2, 1.7
    system = two_frequency_system(uncoupled_pair(mu), (2, 7))
    tr = system.truncation
    guess = np.zeros((tr.width, 2))
    guess[tr.row(1, 0, "c"), 0] = 1.0 / (4.0 - w ** 2)
    guess[tr.row(0, 1, "c"), 1] = 2.0          # van der Pol's limit cycle, about 2 cos(theta2)
    tor = torus_at(system, Torus(system.model, tr, guess, w, 1.0))
    # van der Pol's frequency to O(mu^6) (Lindstedt-Poincare; e.g. Nayfeh & Mook, Nonlinear
    # Oscillations, 1979): 1 - mu^2/16 + 17 mu^4/3072 + 35 mu^6/884736, the next term ~1e-11
    w_vdp = 1 - mu ** 2 / 16 + 17 * mu ** 4 / 3072 + 35 * mu ** 6 / 884736
    assert tor.omega2 == pytest.approx(w_vdp, abs=1e-9)
    # the forced part is the linear response, the van der Pol part has no theta1 content
    C = tor.coefficients
    X = 1.0 / (4.0 - w ** 2 + 1j * 0.1 * w)
    assert C[tr.row(1, 0, "c"), 0] == pytest.approx(X.real, abs=1e-12)
    assert C[tr.row(1, 0, "s"), 0] == pytest.approx(-X.imag, abs=1e-12)
    mixed = [tr.row(k1, k2, kind) for k1, k2 in tr.pairs if k1 and k2 for kind in "cs"]
    assert np.max(np.abs(C[mixed])) < 1e-12
    assert np.max(tor.section(64)[:, 1]) == pytest.approx(2.0, abs=0.01)   # amplitude about 2


def test_locked_ratio_flags_small_denominators():
    assert str(locked_ratio(0.33340)) == "1/3"
    assert locked_ratio(0.0919337) is None
    assert str(locked_ratio(1.0 + 0.25 + 1e-5)) == "1/4"


def test_phase_excitation_needs_a_parameter():
    with pytest.raises(InputError, match="phase=<parameter name>"):
        two_frequency_system(linear_two_tone(), (2, 2), "phase", "nope")
    with pytest.raises(InputError, match="unknown excitation"):
        two_frequency_system(linear_two_tone(), (2, 2), "ratio")
