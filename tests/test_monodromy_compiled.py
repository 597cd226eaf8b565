"""The compiled monodromy (qvsym.hb.monodromy) against closed forms and scipy's DOP853.

References: the monodromy matrix of a linear system with constant coefficients is
expm(A T) (scipy.linalg.expm, a closed form); for nonlinear orbits the reference is the
scipy path of qvsym.hb.stability.monodromy (DOP853, Python right-hand side) at rtol 1e-12.
"""

import numpy as np
import pytest
from scipy.linalg import expm

import qvsym
from qvsym.errors import ConvergenceError
from qvsym.hb.monodromy import TOLERANCE, compiled_monodromy, monodromy_many
from qvsym.hb.stability import floquet_multipliers_batch, monodromy

#: agreement of the compiled multipliers with the scipy reference (issue 29), relative to max(1, |mu|)
AGREEMENT = 1e-8


def set_distance(a, b):
    """Largest distance from a multiplier of either set to the nearest of the other."""
    gap = np.abs(np.asarray(a)[:, None] - np.asarray(b)[None, :])
    return max(float(np.max(np.min(gap, axis=1))), float(np.max(np.min(gap, axis=0))))


def reference(system, Q, w):
    """scipy's DOP853 at rtol 1e-12, or None where it fails (the orbit diverges)."""
    try:
        return monodromy(system, Q, w, rtol=1e-12, method="scipy", full_output=True)
    except ConvergenceError:
        return None


def _linear_A(system):
    """First-order matrix [[0, I], [-M^-1 K, -M^-1 C]] of a model whose K and C are constant."""
    n, p, tm = system.layout.n_dof, system.params, system.time
    _, K, C = tm.force_and_tangents(np.zeros(n), np.zeros(n), 0.0, 1.0, p)
    Minv = np.linalg.inv(np.atleast_2d(tm.mass(p)))
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -Minv @ np.asarray(K)
    A[n:, n:] = -Minv @ np.asarray(C)
    return A


@pytest.mark.parametrize("name, params", [("duffing", {"k3": 0.0}),
                                          ("quarter-car-2dof", {"ks2": 0.0, "ks3": 0.0, "cs2": 0.0})])
def test_linear_monodromy_is_expm_of_A_T(name, params):
    """Constant coefficients: Phi(T) = expm(A T) exactly. The recorded step-doubling estimate
    is below TOLERANCE and bounds the actual error of the kept matrix."""
    model = qvsym.load_model(name).with_params(**params)
    system = qvsym.harmonic_system(model, 1)
    A = _linear_A(system)
    omega = np.array([0.5, 1.7, 6.0]) if name == "duffing" else np.array([5.0, 20.0, 70.0])
    Q = np.zeros((system.size, omega.size))
    Q[system.layout.index(0, 1, "c")] = 0.01          # a harmonic orbit (any: J does not depend on it)
    run = compiled_monodromy(system, Q, omega)
    assert run.status == ["ok"] * omega.size
    for m, w in enumerate(omega):
        exact = expm(A * 2 * np.pi / w)
        err = np.max(np.abs(run.matrices[m] - exact)) / np.max(np.abs(exact))
        assert err <= max(run.error[m], 1e-13), (w, err, run.error[m])
        assert run.error[m] <= TOLERANCE
        assert set_distance(run.multipliers[m], np.linalg.eigvals(exact)) <= 1e-10 * max(1.0, np.max(np.abs(exact)))


def _curve_points(model, harmonics, omega, count, method="auto"):
    system = qvsym.harmonic_system(model, harmonics, method=method)
    curve = qvsym.frc(model, omega=omega, harmonics=harmonics, stability=False, method=method)
    pick = np.unique(np.linspace(0, len(curve) - 1, count).astype(int))
    return system, curve.Q[:, pick], curve.omega[pick]


@pytest.mark.parametrize("name, harmonics, omega", [("quarter-car-2dof", 1, (5.0, 90.0)),
                                                    ("quarter-vehicle", 3, (0.2, 30.0)),
                                                    ("duffing", 5, (0.3, 2.5))])
def test_compiled_equals_scipy_on_the_presets(name, harmonics, omega):
    """Points spread over each curve: the compiled multipliers equal scipy's DOP853 at rtol
    1e-12 to 1e-8, and where scipy fails (an orbit that leaves every bound within a period)
    the compiled path fails too."""
    system, Q, w = _curve_points(qvsym.load_model(name), harmonics, omega, 12)
    assert sum(_agrees_with_scipy(system, Q[:, m], w[m]) for m in range(w.size)) >= 8


def _agrees_with_scipy(system, Q, w):
    """Assert the compiled and scipy monodromy agree at one orbit (or both fail); True if compared."""
    ref = reference(system, Q, w)
    if ref is None:
        with pytest.raises(ConvergenceError):
            monodromy(system, Q, w, method="compiled")
        return False
    out = monodromy(system, Q, w, method="compiled", full_output=True)
    assert out.method == "compiled" and out.error <= TOLERANCE
    assert set_distance(out.multipliers, ref.multipliers) <= AGREEMENT * max(1.0, np.max(np.abs(ref.multipliers)))
    return True


def test_compiled_equals_scipy_on_an_aft_system():
    """An AFT system integrates the same generated time functions: same agreement."""
    system, Q, w = _curve_points(qvsym.load_model("quarter-car-2dof-exciter"), 3, (5.0, 60.0), 6, method="aft")
    assert system.method == "aft"
    assert sum(_agrees_with_scipy(system, Q[:, m], w[m]) for m in range(w.size)) >= 4


@pytest.mark.slow   # a user model generated and traced in a fresh cache (about 30 s)
def test_a_piecewise_model_takes_the_scipy_path_and_says_why():
    """A force switched by Max is not compiled here: "auto" runs scipy and records why, the
    fallback label says "monodromy-scipy", and method="compiled" refuses loudly."""
    bump = qvsym.Model(name="bump-stop", coordinates=("x",), parameters=(("c", 0.05), ("kb", 20.0), ("g", 0.5),
                                                                           ("F", 0.1)),
                       kinetic="x_dot**2/2", potential="x**2/2 + kb*Max(0, x - g)**2/2",
                       dissipation="c*x_dot**2/2", forces=(("x", "F*cos(w*t)"),))
    system, Q, w = _curve_points(bump, 5, (1.2, 1.4), 3)
    assert system.method == "piecewise"
    out = monodromy(system, Q[:, 1], w[1], full_output=True)
    assert out.method == "scipy" and "not polynomial" in out.note
    with pytest.raises(ConvergenceError, match="compiled monodromy"):
        monodromy(system, Q[:, 1], w[1], method="compiled")
    batch = monodromy_many(system, Q, w, np.repeat(system.params[:, None], w.size, axis=1))
    assert [b.method for b in batch] == ["scipy"] * w.size
    assert set_distance(batch[1].multipliers, out.multipliers) <= 1e-9


def test_the_h1_road_curve_fallbacks_are_compiled_and_match_scipy():
    """Issue 29's case: quarter-car-2dof at H = 1, w 5-90 rad/s, where Hill's multipliers
    fail Liouville's check at most points. Every fallback runs compiled (none on scipy), and a
    sample of them equals scipy's DOP853 (rtol 1e-12) to 1e-8; at the points left
    unchecked scipy's integration fails too."""
    model = qvsym.load_model("quarter-car-2dof")
    system = qvsym.harmonic_system(model, 1)
    curve = qvsym.frc(model, omega=(5.0, 90.0), harmonics=1, stability=False)
    count = len(curve)
    params = np.repeat(np.asarray(system.params, dtype=float)[:, None], count, axis=1)
    J = np.array([system.jacobian(curve.Q[:, k], curve.omega[k])[0] for k in range(count)])
    mu, methods = floquet_multipliers_batch(system, curve.Q, curve.omega, params, J)
    compiled = [k for k, m in enumerate(methods) if m == "monodromy"]
    unchecked = [k for k, m in enumerate(methods) if m == "hill-unchecked"]
    assert len(compiled) > count // 3 and "monodromy-scipy" not in methods
    for k in compiled[::len(compiled) // 8]:
        ref = reference(system, curve.Q[:, k], curve.omega[k])
        assert set_distance(mu[k], ref.multipliers) <= AGREEMENT * max(1.0, np.max(np.abs(ref.multipliers)))
    for k in unchecked[::max(1, len(unchecked) // 3)]:
        assert reference(system, curve.Q[:, k], curve.omega[k]) is None


def test_refined_orbit_compiled_equals_scipy():
    """Newton shooting into the exact periodic orbit (refine=True) on both paths: the same
    initial state and multipliers (quarter vehicle at H = 1, where the HB orbit is not exact)."""
    system, Q, w = _curve_points(qvsym.load_model("quarter-vehicle"), 1, (0.2, 30.0), 5)
    moved = 0.0
    for m in (1, 3):
        ref = monodromy(system, Q[:, m], w[m], rtol=1e-12, method="scipy", refine=True, full_output=True)
        out = monodromy(system, Q[:, m], w[m], method="compiled", refine=True, full_output=True)
        hb = monodromy(system, Q[:, m], w[m], method="compiled", full_output=True)
        assert np.max(np.abs(out.x0 - ref.x0)) <= 1e-8 * np.max(np.abs(ref.x0))
        assert set_distance(out.multipliers, ref.multipliers) <= AGREEMENT * max(1.0, np.max(np.abs(ref.multipliers)))
        moved = max(moved, np.max(np.abs(out.x0 - hb.x0)) / np.max(np.abs(ref.x0)))
    assert moved > 1e-4   # shooting moved the start off the truncated orbit
