"""Two-frequency excitation written in the model language (frequency_ratios = ["r"],
forces in cos(r*w*t)): accepted by the checks, solved by two_tone_response against exact
superposition, by Newmark against the two-tone harmonic balance, refused by the periodic
harmonic balance with one line naming the fix."""

import dataclasses

import numpy as np
import pytest

import qvsym
from qvsym.errors import ModelError
from qvsym.model.toml_format import model_from_toml, model_to_toml

R2 = np.sqrt(2.0)


def two_tone_model(c1=0.1, c2=0.05, ratio=R2, force2="F2*cos(r*w*t)"):
    """Two masses, springs and dampers; x1 forced at w, x2 at r w, both written as they are."""
    return qvsym.Model(
        name="two-tone-ratio", coordinates=("x1", "x2"),
        parameters=(("m1", 1.0), ("m2", 0.5), ("k1", 4.0), ("k2", 2.0), ("c1", c1), ("c2", c2),
                    ("F1", 1.0), ("F2", 0.5), ("r", ratio)),
        kinetic="m1*x1_dot**2/2 + m2*x2_dot**2/2", potential="k1*x1**2/2 + k2*(x2 - x1)**2/2",
        dissipation="c1*x1_dot**2/2 + c2*(x2_dot - x1_dot)**2/2",
        forces=(("x1", "F1*cos(w*t)"), ("x2", force2)), frequency_ratios=("r",))


def superposition(tr, w, r, c1=0.1, c2=0.05):
    """Exact steady state (linear system): H(w) F1 e^(i w t) + H(r w) F2 e^(i r w t), with
    M, K, C written out from the energies of two_tone_model."""
    M, K = np.diag([1.0, 0.5]), np.array([[6.0, -2.0], [-2.0, 2.0]])
    C = np.array([[c1 + c2, -c2], [-c2, c2]])
    X1 = np.linalg.solve(K - w ** 2 * M + 1j * w * C, [1.0, 0.0])
    X2 = np.linalg.solve(K - (r * w) ** 2 * M + 1j * r * w * C, [0.0, 0.5])
    ref = np.zeros((tr.width, 2))
    for (k1, k2), X in (((1, 0), X1), ((0, 1), X2)):
        ref[tr.row(k1, k2, "c")], ref[tr.row(k1, k2, "s")] = X.real, -X.imag
    return ref


def test_model_language_accepts_a_declared_ratio_and_refuses_the_rest():
    from qvsym.model.parse import check_model

    check_model(two_tone_model(force2="F2*cos(r*w*t) + F1*sin((1 + 2*r)*w*t - 0.3)"))
    undeclared = qvsym.Model("no-ratio", ("x",), (("r", 1.4),), "x_dot**2/2", "x**2/2", forces=(("x", "cos(r*w*t)"),))
    with pytest.raises(ModelError, match="not periodic in w\\*t"):
        check_model(undeclared)
    for bad, what in (("r*F2*cos(r*w*t)", "outside cos/sin"), ("F2*cos(r*w*t + r)", "outside cos/sin"),
                      ("F2*cos(r**2*w*t)", "not periodic")):
        with pytest.raises(ModelError, match=what):
            check_model(two_tone_model(force2=bad))
    with pytest.raises(ModelError, match="is not a parameter"):
        qvsym.Model("x", ("x",), (("k", 1.0),), "x_dot**2/2", frequency_ratios=("r",))
    m = two_tone_model()
    back = model_from_toml(model_to_toml(m))
    assert back == m and back.frequency_ratios == ("r",)
    assert m.fingerprint != dataclasses.replace(m, frequency_ratios=(), forces=m.forces[:1]).fingerprint
    with pytest.raises(ModelError, match="only in cos/sin"):
        check_model(dataclasses.replace(m, potential="r*x1**2/2"))


def test_periodic_harmonic_balance_refuses_with_the_fix():
    m = two_tone_model()
    for call in (lambda: qvsym.harmonic_system(m, 3), lambda: qvsym.harmonic_system(m, 3, method="aft"),
                 lambda: qvsym.frc(m, omega=(1.0, 2.0), harmonics=3)):
        with pytest.raises(ModelError, match="two_tone_response") as info:
            call()
        assert "\n" not in str(info.value)
    # so do classify and the period maps it, the bifurcation diagrams and the basins use
    # (measured before this refusal: classify called the quasi-periodic response "period-1")
    from qvsym.dynamics.shooting import NewmarkMap, RK4Map

    for call in (lambda: qvsym.classify(m, 1.3), lambda: RK4Map(m, 1.3), lambda: NewmarkMap(m, 1.3)):
        with pytest.raises(ModelError, match="frequency_ratios = \\[r\\]"):
            call()


def test_two_tone_response_on_cos_r_w_t_against_exact_superposition():
    branch = qvsym.two_tone_response(two_tone_model(), omega=(0.5, 2.0), harmonics=(2, 2))
    assert branch.success and branch.omega[-1] >= 2.0
    assert np.all(branch.omega2 == R2 * branch.omega)
    scale = np.max(np.abs(branch.coefficients))
    worst = max(np.max(np.abs(C - superposition(branch.truncation, w, R2)))
                for w, C in zip(branch.omega, branch.coefficients))
    assert worst < 1e-10 * scale
    # ratio= overrides the model's value of r
    other = qvsym.two_tone_response(two_tone_model(), ratio=0.618034, omega=(1.0, 1.1), harmonics=(2, 2))
    np.testing.assert_allclose(other.coefficients[0], superposition(other.truncation, 1.0, 0.618034),
                               atol=1e-10 * np.max(np.abs(other.coefficients[0])))


def test_newmark_on_cos_r_w_t_against_the_two_tone_balance():
    # damped enough that 200 periods of transient leave e^-60 of the start; Newmark's period
    # error (w dt)^2 / 12 at 512 steps per period is 1.3e-5 (2e-5 at the r w tone)
    c1, c2, w = 1.0, 0.5, 1.3
    model = two_tone_model(c1, c2)
    tor = qvsym.two_tone_response(model, omega=(w, w + 0.01), harmonics=(2, 2)).torus(0)
    sim = qvsym.simulate(model, w, periods=260, transient=200, steps_per_period=512)
    T = 2 * np.pi / w
    k = np.arange(sim.poincare.shape[1])
    P = sim.poincare[:, :, 0]
    keep = np.isfinite(P[0])
    theta2 = np.mod(R2 * w * T * (k[keep] + 200), 2 * np.pi)
    ref = tor.state(np.zeros_like(theta2), theta2)
    spread = np.ptp(tor.section(256), axis=0)[:, None]
    err = np.max(np.abs(P[:, keep] - ref) / spread)
    # measured 1.1e-4 (Newmark's phase error over 260 periods); the distance to the curve is
    # limited by its 2048-point sampling (half a spacing, 1.5e-3 of the spread)
    assert keep.sum() >= 50 and err < 5e-4
    assert np.max(tor.distance(P[:, keep])) < 2e-3


def test_verify_a_two_tone_torus_of_the_linear_pair():
    model = two_tone_model(1.0, 0.5)
    branch = qvsym.two_tone_response(model, omega=(1.3, 1.4), harmonics=(2, 2))
    check = qvsym.verify_torus(branch, omega=[1.3, 1.35], periods=1300, skip=100, steps_per_period=256,
                               lyapunov_periods=400)
    assert check.success and check.forced and check.passed.all(), check.table()
    # the simulated rotation number is sqrt(2) mod 1 (1.2e3 section points: the projection's
    # angle distortion is bounded, so the mean step is within 0.5 / 600 turns of it per half)
    assert np.all(check.rotation_error < 1e-3)
    assert np.all(check.distance < 2e-3)        # the 2048-point sampling of the curve
    # linear system: the Lyapunov exponents are the real parts of the state matrix's eigenvalues
    M, K = np.diag([1.0, 0.5]), np.array([[6.0, -2.0], [-2.0, 2.0]])
    C = np.array([[1.5, -0.5], [-0.5, 0.5]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    exact = np.sort(np.linalg.eigvals(A).real)[::-1]          # -0.25 twice, -1 twice
    lam = check.exponents[0]
    # QR separates the two exponents of a complex pair only slowly (measured -0.250, -0.269,
    # -0.981, -1.000 over 400 periods): check the largest and the total, which is tr A by
    # Liouville's formula
    assert lam[0] == pytest.approx(exact[0], abs=5e-3)
    assert lam.sum() == pytest.approx(np.trace(A), abs=1e-3)
    assert np.all(check.attracting)
    assert "2 of 2 tori agree" in check.table()
    # a torus far off the true one fails the distance check
    wrong = qvsym.Torus(model, branch.truncation, 1.5 * branch.torus(0).coefficients, 1.3, R2 * 1.3)
    bad = qvsym.verify_torus(wrong, periods=300, skip=100)
    assert not bad.passed[0] and bad.distance[0] > 0.1


def test_the_readme_example_file_is_the_two_tone_pair():
    from pathlib import Path

    model = qvsym.load_model(str(Path(__file__).parents[1] / "examples" / "two-tone-2dof.toml"))
    assert model.frequency_ratios == ("r",) and model.params["r"] == 0.618034
    tor = qvsym.two_tone_response(model, omega=(1.3, 1.31), harmonics=(2, 2)).torus(0)
    ref = superposition(tor.truncation, 1.3, 0.618034)
    assert np.max(np.abs(tor.coefficients - ref)) < 1e-10 * np.max(np.abs(ref))
