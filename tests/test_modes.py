"""Modes: linear modal analysis, backbone curves, damped nonlinear modes (qvsym.modal.linear,
qvsym.modal.backbone, qvsym.modal.nonlinear) and their command line.

Every reference is independent of the harmonic-balance code: hand-written eigenproblems and
characteristic polynomials, the exact elliptic-integral period of the Duffing oscillator,
periodic orbits by Newton shooting on scipy's DOP853, energy balances in closed form, and the
forced response traced by the frequency-response continuation.
"""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, root
from scipy.special import ellipk

import qvsym
from qvsym.cli import main
from qvsym.errors import InputError
from qvsym.modal.autonomous import free_parameters
from qvsym.modal.backbone import backbone, participation
from qvsym.hb.curve import max_abs
from qvsym.modal.linear import modes
from qvsym.modal.nonlinear import nonlinear_mode

RTOL = dict(method="DOP853", rtol=1e-12, atol=1e-14)


def _sagging():
    """A hardening oscillator hanging under gravity: equilibrium below zero, asymmetric motion."""
    return qvsym.Model("sagging", ("x",), (("m", 2.0), ("c", 0.1), ("k", 3.0), ("k3", 5.0), ("g", 9.81), ("F", 0.5)),
                       kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4 + m*g*x",
                       dissipation="c*x_dot**2/2", forces=(("x", "F*cos(w*t)"),))


def _one_to_three():
    """Two oscillators near 1:3 (w1 = 1.0246, w2 = 3.2788 rad/s), the slow one hardening,
    weakly coupled: built for the 3:1 internal resonance of the first mode's backbone."""
    return qvsym.Model("one-to-three", ("x1", "x2"),
                       (("m1", 1.0), ("m2", 1.0), ("k1", 1.0), ("k2", 10.7), ("kc", 0.05), ("k3", 1.0),
                        ("c1", 0.01), ("F", 1.0)),
                       kinetic="m1*x1_dot**2/2 + m2*x2_dot**2/2",
                       potential="k1*x1**2/2 + k2*x2**2/2 + kc*(x1 - x2)**2/2 + k3*x1**4/4",
                       dissipation="c1*x1_dot**2/2", forces=(("x1", "F*cos(w*t)"),))


# ------------------------------------------------------------------ linear modes
def _quarter_car_matrices(p):
    M = np.diag([p["ms"], p["mu"]])
    K = np.array([[p["ks"], -p["ks"]], [-p["ks"], p["ks"] + p["kt"]]])
    C = np.array([[p["cs"], -p["cs"]], [-p["cs"], p["cs"] + p["ct"]]])
    return M, K, C


def test_linear_modes_of_the_quarter_car_match_the_hand_eigenproblem():
    model = qvsym.load_model("quarter-car-2dof")
    p = model.params
    ms, mu, ks, kt, cs, ct = (p[k] for k in ("ms", "mu", "ks", "kt", "cs", "ct"))
    lm = modes(model)
    # det(K - w^2 M) = ms mu w^4 - (ms (ks + kt) + mu ks) w^2 + ks kt = 0
    b, c = ms * (ks + kt) + mu * ks, ks * kt
    w2 = np.sort([(b - np.sqrt(b * b - 4 * ms * mu * c)) / (2 * ms * mu),
                  (b + np.sqrt(b * b - 4 * ms * mu * c)) / (2 * ms * mu)])
    assert lm.omega == pytest.approx(np.sqrt(w2), rel=1e-12)
    assert lm.frequency_hz == pytest.approx(np.sqrt(w2) / (2 * np.pi), rel=1e-12)
    # first row of (K - w^2 M) phi = 0: zu / zs = (ks - ms w^2) / ks
    ratio = lm.shapes[1] / lm.shapes[0]
    assert ratio == pytest.approx((ks - ms * w2) / ks, rel=1e-10)
    M, _, _ = _quarter_car_matrices(p)
    assert lm.shapes.T @ M @ lm.shapes == pytest.approx(np.eye(2), abs=1e-12)
    assert np.all(lm.equilibrium == 0.0) and lm.switched_off == ("Y",)   # the road amplitude of the road-driven car
    # damping ratios from the roots of det(lambda^2 M + lambda C + K), written out by hand
    P = np.polysub(np.polymul([ms, cs, ks], [mu, cs + ct, ks + kt]), np.polymul([cs, ks], [cs, ks]))
    lam = np.roots(P)
    lam = lam[lam.imag > 0]
    lam = lam[np.argsort(np.abs(lam))]
    assert lm.damping_ratio == pytest.approx(-lam.real / np.abs(lam), rel=1e-9)
    assert lm.damped_omega == pytest.approx(lam.imag, rel=1e-9)
    assert not lm.proportional     # cs/ks != ct/kt: complex modes
    assert np.max(np.abs(lm.complex_shapes.imag)) > 1e-4


def test_stiffness_proportional_damping_gives_classical_modes():
    model = qvsym.load_model("quarter-car-2dof")
    p = model.params
    beta = p["cs"] / p["ks"]
    lm = modes(model.with_params(ct=beta * p["kt"]))          # C = beta K
    assert lm.proportional
    assert lm.damping_ratio == pytest.approx(beta * lm.omega / 2, rel=1e-10)   # zeta_j = beta w_j / 2
    assert np.max(np.abs(lm.complex_shapes.imag)) < 1e-12
    assert np.abs(lm.complex_shapes.real) == pytest.approx(np.abs(lm.shapes), rel=1e-9)


def test_quarter_vehicle_and_the_presets_linear_modes():
    p = qvsym.load_model("quarter-vehicle").params
    lm = qvsym.modes("quarter-vehicle")
    assert lm.omega[0] == pytest.approx(np.sqrt(p["k1"] / p["m"]), rel=1e-13)            # 7.002935 (E14)
    assert lm.damping_ratio[0] == pytest.approx(p["c1"] / (2 * np.sqrt(p["k1"] * p["m"])), rel=1e-12)
    assert lm.shapes[0, 0] == pytest.approx(1 / np.sqrt(p["m"]), rel=1e-13)
    half = modes("half-car-4dof")
    assert half.n_modes == 4 and np.all(np.diff(half.omega) > 0)
    assert [half.model.coordinates[half.dominant_dof(j)] for j in (1, 2)] == ["z", "th"]
    assert set(half.model.coordinates[half.dominant_dof(j)] for j in (3, 4)) == {"zf", "zr"}
    assert "w (rad/s)" in lm.summary() and lm.success and lm.status == 0
    data = json.loads(qvsym.results.dumps(half.to_json()))
    assert len(data["shapes"]) == 4 and len(data["complex_shapes"][0]) == 4


def test_static_equilibrium_is_found_by_newton_not_assumed_zero():
    model = _sagging()
    p = model.params
    lm = modes(model)
    # k x + k3 x^3 + m g = 0 has one real root
    roots = np.roots([p["k3"], 0.0, p["k"], p["m"] * p["g"]])
    x_eq = float(roots[np.abs(roots.imag) < 1e-9].real[0])
    assert lm.equilibrium[0] == pytest.approx(x_eq, rel=1e-12) and x_eq < -0.5
    assert lm.omega[0] == pytest.approx(np.sqrt((p["k"] + 3 * p["k3"] * x_eq**2) / p["m"]), rel=1e-11)
    assert lm.switched_off == ("F",)


def test_a_twin_well_finds_its_stable_equilibrium():
    lm = modes(qvsym.load_model("duffing").with_params(k=-1.0))   # V = -x^2/2 + x^4/4: minima at +-1
    assert abs(lm.equilibrium[0]) == pytest.approx(1.0, rel=1e-12)
    assert lm.omega[0] == pytest.approx(np.sqrt(2.0), rel=1e-12)   # V'' = -1 + 3 x^2 = 2
    assert "descent" in lm.message


@pytest.mark.parametrize("params, words", [({"k": -1.0, "k3": -1.0}, "no stable static equilibrium"),
                                            ({"k": 0.0}, "singular stiffness")])
def test_no_stable_equilibrium_and_singular_stiffness_are_one_line_errors(params, words, capsys):
    model = qvsym.load_model("duffing").with_params(**params)
    for call in (lambda: modes(model), lambda: backbone(model, amplitude=(0, 1.0))):
        with pytest.raises(InputError, match=words) as err:
            call()
        assert "\n" not in str(err.value)
    code = main(["modes", "duffing"] + [f"--set={k}={v}" for k, v in params.items()])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err


# ------------------------------------------------------------------ switching off
def test_the_tool_switches_off_excitation_and_damping_by_parameters():
    expected = {"quarter-vehicle": (("me",), ("c1", "c2")), "duffing": (("F",), ("c",)),
                "quarter-car-2dof": (("Y",), ("cs", "cs2", "ct")),
                "quarter-car-2dof-exciter": (("me",), ("cs", "cs2", "ct")),
                # the road delay L/V makes V look like an excitation parameter; only Y is switched off
                "half-car-4dof": (("Y",), ("csf", "csr", "cs2", "ctf", "ctr"))}
    for name, (forcing, damping) in expected.items():
        model = qvsym.load_model(name)
        time = qvsym.time_domain(model)
        free = free_parameters(time, model.parameter_vector(), model.parameter_names, conservative=True)
        assert (free.forcing, free.damping) == (forcing, damping), name
        assert np.all(free.params[[model.parameter_names.index(n) for n in free.switched_off]] == 0.0)
        assert free_parameters(time, model.parameter_vector(), model.parameter_names).damping == ()


def test_damping_or_forcing_without_a_parameter_is_refused():
    literal_damping = qvsym.Model("literal-damping", ("x",), (("m", 1.0), ("k", 1.0), ("F", 1.0)),
                                  kinetic="m*x_dot**2/2", potential="k*x**2/2", dissipation="0.1*x_dot**2/2",
                                  forces=(("x", "F*cos(w*t)"),))
    with pytest.raises(InputError, match="velocity-dependent force") as err:
        backbone(literal_damping, amplitude=(0, 0.1), harmonics=1)
    assert "\n" not in str(err.value)
    assert modes(literal_damping).damping_ratio[0] == pytest.approx(0.05, rel=1e-12)   # c / (2 sqrt(k m))
    literal_force = qvsym.Model("literal-force", ("x",), (("m", 1.0), ("k", 1.0)), kinetic="m*x_dot**2/2",
                                potential="k*x**2/2", forces=(("x", "cos(w*t)"),))
    with pytest.raises(InputError, match="time-dependent force"):
        modes(literal_force)


# ------------------------------------------------------------------ backbones
def _crest(branch, amplitude):
    """max |x(t)| of the orbit of first-harmonic amplitude ``amplitude`` on ``branch``."""
    return float(max_abs(branch.layout, branch.at(amplitude)[2], 0))


def _exact_duffing_period(A, w0=1.0, eps=1.0):
    """E6: x'' + w0^2 x + eps x^3 = 0, x(0) = A: T = 4 K(m) / W, W^2 = w0^2 + eps A^2, m = eps A^2 / (2 W^2)."""
    W = np.sqrt(w0**2 + eps * A**2)
    return 4 * ellipk(eps * A**2 / (2 * W**2)) / W


def test_duffing_backbone_converges_to_the_elliptic_period():
    errors = []
    for H in (1, 3, 5, 7):
        b = qvsym.backbone("duffing", 1, amplitude=(0.0, 1.2), harmonics=H)
        assert b.status == 0 and b.conservative and b.switched_off == ("F", "c")
        assert np.max(np.abs(b.xi)) <= 1e-12 * b.omega.max()        # no artificial damping on a backbone
        assert b.omega[0] == pytest.approx(1.0, rel=1e-13) and np.all(np.diff(b.omega) > 0)
        # the point with x(0) = max |x| = 1 (E6 case (1, 1, 1))
        a = brentq(lambda s: _crest(b, s) - 1.0, 0.5, 1.2, xtol=1e-15)
        w, xi, Q = b.at(a)
        T = 2 * np.pi / w
        errors.append(abs(T - 4.7680220291))
        if H == 1:
            assert T == pytest.approx(4.7496416469, abs=1e-10)        # 2 pi / sqrt(1 + 3/4 A^2)
        # every point against the exact period at its own amplitude
        exact = 2 * np.pi / _exact_duffing_period(b.max_abs())
        worst = np.max(np.abs(b.omega / exact - 1))
        assert worst < {1: 1.2e-2, 3: 1e-3, 5: 3e-5, 7: 1e-6}[H]
    assert _exact_duffing_period(1.0) == pytest.approx(4.7680220291, abs=1e-10)
    assert all(e1 > 10 * e2 for e1, e2 in zip(errors, errors[1:])), errors
    assert errors[-1] < 3e-6 * 4.768


def test_energy_continuation_agrees_with_amplitude_continuation():
    by_energy = backbone("duffing", 1, energy=(0.0, 0.9), harmonics=7)
    assert by_energy.parameter == "energy" and by_energy.energy[-1] == pytest.approx(0.9, rel=1e-10)
    assert by_energy.energy[0] == 0.0 and np.all(np.diff(by_energy.energy) > 0)
    by_amplitude = backbone("duffing", 1, amplitude=(0.0, by_energy.amplitude[-1] * 1.01), harmonics=7)
    for i in (5, len(by_energy) // 2, len(by_energy) - 1):
        w, _, Q = by_amplitude.at(by_energy.amplitude[i])
        assert w == pytest.approx(by_energy.omega[i], rel=1e-11)
        assert Q == pytest.approx(by_energy.Q[:, i], rel=1e-9, abs=1e-12)
    # E13: x0 = 1 has E = 1/2 + 1/4 = 0.75 (x0 = max |x| of the orbit)
    e = brentq(lambda s: _crest(by_amplitude, s) - 1.0, 0.5, 1.2, xtol=1e-15)
    w, _, Q = by_amplitude.at(e)
    assert by_amplitude.problem.measure.energy(Q, w) == pytest.approx(0.75, rel=1e-5)


def _shoot(rhs, q0, fixed, half_period):
    """Newton shooting of a reversible conservative orbit: q(0) with coordinate ``fixed`` given,
    velocities zero at t = 0 and at T/2 (2 DOF)."""
    other = 1 - fixed

    def residual(x):
        y0 = np.zeros(4)
        y0[fixed], y0[other] = q0[fixed], x[0]
        return solve_ivp(rhs, (0.0, x[1]), y0, **RTOL).y[2:, -1]

    r = root(residual, [q0[other], half_period], tol=1e-12)
    assert np.max(np.abs(residual(r.x))) < 1e-9
    y0 = np.zeros(4)
    y0[fixed], y0[other] = q0[fixed], r.x[0]
    return y0, 2 * r.x[1]


@pytest.mark.parametrize("mode, amplitude", [(1, 0.03), (2, 0.01)])
def test_two_dof_backbone_matches_newton_shooting(mode, amplitude):
    model = qvsym.load_model("quarter-car-2dof")
    p = model.params
    ms, mu, ks, ks2, ks3, kt = (p[k] for k in ("ms", "mu", "ks", "ks2", "ks3", "kt"))

    def rhs(t, y):   # the conservative quarter car, written out (docs/design.md section 2.2)
        zs, zu, vs, vu = y
        s = zs - zu
        Fs = ks * s + ks2 * s**2 + ks3 * s**3
        return [vs, vu, -Fs / ms, (Fs - kt * zu) / mu]

    b = backbone(model, mode, amplitude=(0.0, amplitude), harmonics=7)
    w, Q = b.omega[-1], b.Q[:, -1]
    q0 = b.layout.synthesize(Q, np.array([0.0]))[:, 0]
    assert b.layout.synthesize(Q, np.array([0.0]), 1)[:, 0] == pytest.approx(0.0, abs=1e-14)
    y0, T = _shoot(rhs, q0, b.dof, np.pi / w)
    assert T == pytest.approx(2 * np.pi / w, rel=1e-8)
    assert y0[:2] == pytest.approx(q0, rel=1e-6, abs=1e-9)
    t = np.linspace(0.0, T, 41)
    orbit = solve_ivp(rhs, (0.0, T), y0, t_eval=t, **RTOL).y[:2]
    assert np.max(np.abs(orbit - b.layout.synthesize(Q, 2 * np.pi * t / T))) < 1e-6 * np.max(np.abs(orbit))
    if mode == 1:
        assert w / b.linear.omega[0] > 1.05      # well inside the nonlinear range


def test_backbone_about_a_static_load_matches_shooting():
    model = _sagging()
    p = model.params
    b = backbone(model, 1, amplitude=(0.0, 0.6), harmonics=7)
    x_eq = b.equilibrium[0]
    assert b.Q[0, 0] == pytest.approx(x_eq, rel=1e-12)       # the first point is the equilibrium itself

    def rhs(t, y):
        x, v = y
        return [v, -(p["k"] * x + p["k3"] * x**3 + p["m"] * p["g"]) / p["m"]]

    x0 = float(b.layout.synthesize(b.Q[:, -1], np.array([0.0]))[0, 0])
    turn = solve_ivp(rhs, (0.0, 10.0), [x0, 0.0], events=lambda t, y: y[1], **RTOL)
    half = [t for t in turn.t_events[0] if t > 1e-6][0]     # velocity zero again after half a period
    assert 2 * half == pytest.approx(2 * np.pi / b.omega[-1], rel=1e-7)
    assert b.deflection()[-1] != pytest.approx(b.max_abs()[-1])   # about q_eq, not about 0


def test_internal_resonance_is_found_and_crossed():
    model = _one_to_three()
    lm = modes(model)
    assert lm.omega[1] / lm.omega[0] == pytest.approx(3.2, rel=2e-3)
    coarse = backbone(model, 1, amplitude=(0.0, 0.6), harmonics=5)
    fine = backbone(model, 1, amplitude=(0.0, 0.6), harmonics=5, max_step=0.008)
    for b in (coarse, fine):
        assert b.status == 0 and b.amplitude[-1] == pytest.approx(0.6, rel=1e-12)   # continued through
        found = [r for r in b.internal_resonances if r.order == 3 and r.mode == 2]
        assert len(found) == 1, b.internal_resonances
        ir = found[0]
        # where 3 w meets the second natural frequency (x2 is linear, the coupling weak)
        assert ir.omega == pytest.approx(lm.omega[1] / 3, rel=3e-3)
        p = participation(b)[2, 1]
        assert ir.participation == pytest.approx(p[ir.index]) and ir.participation > 20 * p[len(b) // 3]
        assert "3:1 internal resonance with mode 2" in b.message
    # the fine steps follow the tongue away from the mode, the tracer jumps across it
    assert fine.internal_resonances[0].jumped and not coarse.internal_resonances[0].jumped
    # beyond the resonance both are the same backbone
    assert fine.omega[-1] == pytest.approx(coarse.omega[-1], rel=1e-10)


def test_heave_backbone_of_the_half_car_meets_the_pitch_mode():
    """Heave (6.744 rad/s) hardens into pitch (7.283 rad/s): a gradual 1:1 coupling."""
    b = backbone("half-car-4dof", 1, amplitude=(0.0, 0.03), harmonics=3)
    found = [r for r in b.internal_resonances if r.label == "1:1" and r.mode == 2]
    assert b.status == 0 and len(found) == 1
    assert b.linear.omega[0] < found[0].omega < b.linear.omega[1]
    assert participation(b)[0, 1, -1] > 0.5          # the motion ends up mixed heave and pitch


# ------------------------------------------------------------------ damped nonlinear modes
def test_damped_mode_starts_at_the_linear_modal_damping():
    p = qvsym.load_model("quarter-vehicle").params
    d = qvsym.nonlinear_mode("quarter-vehicle", 1, amplitude=(0.0, 0.04), harmonics=5)
    assert not d.conservative and d.switched_off == ("me",)
    assert d.damping_ratio[0] == pytest.approx(p["c1"] / (2 * np.sqrt(p["k1"] * p["m"])), rel=1e-11)
    assert d.omega[0] == pytest.approx(np.sqrt(p["k1"] / p["m"]), rel=1e-12)
    # energy balance over a cycle: int (c1 x'^2 + c2 x'^3 - xi m x'^2) dt = 0, and x'^3 integrates to
    # zero on an orbit symmetric in time, so xi = c1 / m exactly at every amplitude
    assert d.xi == pytest.approx(p["c1"] / p["m"], rel=1e-11)
    assert d.damping_ratio[-1] < 0.9 * d.damping_ratio[0]       # the frequency rises, zeta = xi / (2 w) falls
    model = qvsym.load_model("quarter-car-2dof")
    q = model.params
    proportional = model.with_params(ct=q["cs"] * q["kt"] / q["ks"])
    lm = modes(proportional)
    for j in (1, 2):
        dj = nonlinear_mode(proportional, j, amplitude=(0.0, 0.002), harmonics=3)
        assert dj.damping_ratio[0] == pytest.approx(lm.damping_ratio[j - 1], rel=1e-10)
        assert dj.omega[0] == pytest.approx(lm.omega[j - 1], rel=1e-12)
    # non-proportional damping: the EPMC's linear limit is close to, not equal to, the complex mode
    lm = modes(model)
    for j in (1, 2):
        dj = nonlinear_mode(model, j, amplitude=(0.0, 0.002), harmonics=3)
        assert dj.damping_ratio[0] == pytest.approx(lm.damping_ratio[j - 1], rel=1e-2)


def test_damped_mode_is_a_periodic_orbit_of_the_extended_equation():
    """The EPMC orbit, integrated by DOP853 with its own xi, returns to its start after 2 pi / w."""
    p = qvsym.load_model("quarter-vehicle").params
    gaps = []
    for H in (5, 7):
        d = nonlinear_mode("quarter-vehicle", 1, amplitude=(0.0, 0.04), harmonics=H)
        w, xi, Q = d.omega[-1], d.xi[-1], d.Q[:, -1]

        def rhs(t, y):
            x, v = y
            f = p["c1"] * v + p["c2"] * v**2 + p["k1"] * x + p["k2"] * x**2 + p["k3"] * x**3
            return [v, -(f - xi * p["m"] * v) / p["m"]]

        x0 = d.layout.synthesize(Q, np.array([0.0]))[0, 0]
        v0 = d.layout.synthesize(Q, np.array([0.0]), 1)[0, 0] * w
        end = solve_ivp(rhs, (0.0, 2 * np.pi / w), [x0, v0], **RTOL).y[:, -1]
        gaps.append(max(abs(end[0] - x0), abs(end[1] - v0) / w) / abs(x0))
    assert gaps[1] < 1e-5 and gaps[1] < gaps[0] / 10, gaps


def test_cubic_damper_matches_the_single_harmonic_energy_balance():
    model = qvsym.Model("cubic-damper", ("x",), (("m", 2.0), ("c", 0.1), ("c3", 0.4), ("k", 3.0), ("k3", 1.5),
                                                 ("F", 1.0)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4",
                        dissipation="c*x_dot**2/2 + c3*x_dot**4/4", forces=(("x", "F*cos(w*t)"),))
    d = nonlinear_mode(model, 1, amplitude=(0.0, 1.0), harmonics=1)
    a, w = d.amplitude, d.omega
    # x = a cos(w t): cos balance (k - m w^2) + 3/4 k3 a^2 = 0, sin balance xi m = c + 3/4 c3 a^2 w^2
    assert w == pytest.approx(np.sqrt((3.0 + 0.75 * 1.5 * a**2) / 2.0), rel=1e-12)
    assert d.xi == pytest.approx((0.1 + 0.75 * 0.4 * a**2 * w**2) / 2.0, rel=1e-12)
    assert d.damping_ratio[-1] > 5 * d.damping_ratio[0]


@pytest.mark.parametrize("name, params, a_max", [
    ("quarter-vehicle", {"c1": 100.0, "me": 0.5}, 0.08),      # damping ratio 0.020, measured 0.69 % / 0.23 %
    ("quarter-car-2dof-exciter", {"cs": 200.0, "me": 1.0}, 0.15),     # body mode 0.032, measured 0.60 % / 0.13 %
])
def test_forced_peak_from_the_damped_mode_matches_the_frequency_response(name, params, a_max):
    model = qvsym.load_model(name).with_params(**params)
    d = nonlinear_mode(model, 1, amplitude=(0.0, a_max), harmonics=5)
    predicted = d.forced_peak()
    peak = qvsym.frc(model, omega=(3.0, 14.0), harmonics=5, stability=False).peak(1)
    assert predicted.amplitude == pytest.approx(peak.amplitude, rel=0.02)
    assert predicted.omega == pytest.approx(peak.omega, rel=0.01)
    W, xi, _ = d.at(predicted.amplitude)
    assert predicted.damping_ratio == pytest.approx(xi / (2 * W), rel=1e-12) and W == predicted.omega


# ------------------------------------------------------------------ command line and figures
def test_cli_modes_json_and_plots(tmp_path, capsys):
    out = tmp_path / "modes.json"
    assert main(["modes", "quarter-car-2dof", "--json", str(out), "--plot", str(tmp_path / "m.png")]) == 0
    data = json.loads(out.read_text())
    assert data["omega"] == pytest.approx(modes("quarter-car-2dof").omega.tolist(), rel=1e-14)
    assert data["success"] and data["proportional"] is False and (tmp_path / "m.png").stat().st_size > 5000
    assert "dominant" in capsys.readouterr().out
    out = tmp_path / "bb.json"
    assert main(["modes", "quarter-vehicle", "--backbone", "--amplitude", "0.05", "--json", str(out),
                 "--plot", str(tmp_path / "bb.png"), "--quiet"]) == 0
    data = json.loads(out.read_text())
    bb = data["modes"][0]
    assert bb["conservative"] and bb["dof"] == "x" and bb["amplitude"][-1] == pytest.approx(0.05)
    assert bb["switched_off"] == ["me", "c1", "c2"] and bb["omega"][0] == pytest.approx(7.002935, rel=1e-6)
    assert main(["modes", "quarter-vehicle", "--damped", "--energy", "5", "--plot", str(tmp_path / "d.png"),
                 "--quiet"]) == 0
    assert (tmp_path / "d.png").stat().st_size > 5000
    assert main(["modes", "quarter-vehicle", "--backbone"]) == 2
    assert "need a range" in capsys.readouterr().err


def test_cli_frc_overlays_the_backbone(tmp_path):
    out = tmp_path / "frc.json"
    assert main(["frc", "duffing", "--omega", "0.5:2.5", "-H", "3", "--backbone", "--json", str(out),
                 "--plot", str(tmp_path / "frc.png"), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert len(data["backbones"]) == 1 and data["backbones"][0]["omega"][0] == pytest.approx(1.0, rel=1e-12)
    # the backbone reaches the curve's largest first harmonic (the resonance peak)
    assert data["backbones"][0]["amplitude"][-1] >= max(row[1] for row in data["harmonics"])
    assert (tmp_path / "frc.png").stat().st_size > 5000


def test_plots_draw_on_the_given_axes_and_keep_its_labels():
    import matplotlib.pyplot as plt

    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3)
    b = backbone("duffing", 1, amplitude=(0.0, 1.5), harmonics=3)
    ax = curve.plot()
    assert b.plot(ax=ax) is ax and ax.get_ylabel().startswith("max |x(t)|")
    assert len(ax.get_lines()[-1].get_xdata()) == len(b)
    assert "backbone 1" in [t.get_text() for t in ax.get_legend().get_texts()][-1]
    energy = b.plot_energy()
    assert energy.get_xscale() == "log" and "energy" in energy.get_xlabel() and "(J)" in energy.get_xlabel()
    shapes = modes("half-car-4dof").plot()
    assert len(shapes.patches) == 16 and "(rad)" in " ".join(t.get_text() for t in shapes.get_xticklabels())
    damping = nonlinear_mode("duffing", 1, amplitude=(0.0, 1.0), harmonics=3).plot_damping()
    assert "damping ratio" in damping.get_ylabel()
    plt.close("all")


def test_bad_input_is_refused_clearly():
    for kwargs, words in [({"amplitude": (0, 1.0), "mode": 2}, "modes 1..1"),
                          ({"amplitude": (1.0, 0.5)}, "0 <= lo < hi"),
                          ({}, "exactly one range"),
                          ({"amplitude": (0, 1.0), "energy": (0, 1.0)}, "exactly one range"),
                          ({"amplitude": (0, 1.0), "dof": "y"}, "unknown coordinate")]:
        mode = kwargs.pop("mode", 1)
        with pytest.raises(InputError, match=words):
            backbone("duffing", mode, harmonics=1, **kwargs)


def test_backbones_for_curve_names_a_failed_mode(monkeypatch):
    """A mode whose backbone fails is named in the result's messages (issue 28: it was dropped
    without a word), with its partial branch kept when there is one; a clean run is COMPLETE."""
    import qvsym.modal.backbone as bb
    from qvsym.errors import ConvergenceError
    from qvsym.results import COMPLETE, PARTIAL

    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, stability=False)
    clean = bb.backbones_for_curve(curve)
    assert clean.status == COMPLETE and len(clean) == 1 and clean[0].mode == 1 and clean.messages == ()
    real = bb.backbone

    def fails(*args, **kwargs):
        raise ConvergenceError("corrector failed at a = 0.3")

    monkeypatch.setattr(bb, "backbone", fails)
    lost = bb.backbones_for_curve(curve)
    assert len(lost) == 0 and lost.status == PARTIAL and lost.success   # the curve itself stands
    assert lost.messages == ("mode 1: no backbone (corrector failed at a = 0.3)",)

    def stops(*args, **kwargs):
        raise ConvergenceError("corrector failed at a = 0.3", partial=real(*args, **kwargs))

    monkeypatch.setattr(bb, "backbone", stops)
    kept = bb.backbones_for_curve(curve)
    assert len(kept) == 1 and kept.status == PARTIAL and "mode 1: backbone stopped early" in kept.message
