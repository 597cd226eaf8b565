"""The bump-stop curve of issue 27, traced with the exact piecewise projection.

x'' + 0.05 x' + x + 20 max(0, x - 0.5) = 0.1 cos(w t), w in (0.5, 2.0).

References: time integration (tests/nonsmooth_reference.py: DOP853 restarted at every
contact, Newton shooting, monodromy by central differences) for each of the three solutions
at w = 1.3 and for the multiplier at +1 at each fold; plain AFT with a plain corrector,
converging to the exact solutions as its samples grow; the issue's own report of the curve
(peak a1 about 1.2465 near w = 1.440, from its 40-line AFT solver).
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.hb.frc import solve_at
from qvsym.hb.system import harmonic_system
from qvsym.hb.stability import floquet_multipliers

sys.path.insert(0, str(Path(__file__).parent))
from nonsmooth_reference import bump_stop, integrate, monodromy_at, periodic_orbit, plain_aft_solve  # noqa: E402

H = 15
W = 1.3


def bump_model():
    return qvsym.Model(name="bump-stop", coordinates=("x",),
                       parameters=(("c", 0.05), ("kb", 20.0), ("g", 0.5), ("F", 0.1)),
                       kinetic="x_dot**2/2", potential="x**2/2 + kb*Max(0, x - g)**2/2",
                       dissipation="c*x_dot**2/2", forces=(("x", "F*cos(w*t)"),))


@pytest.fixture(scope="module")
def traced(_session_cache):
    with pytest.MonkeyPatch.context() as mp:   # the session's own cache (conftest)
        mp.setenv("QVSYM_CACHE_DIR", str(_session_cache))
        mp.delenv("QVSYM_GENERATED", raising=False)
        curve = qvsym.frc(bump_model(), omega=(0.5, 2.0), harmonics=H)     # the call, no method named
        system = harmonic_system(bump_model(), H)
    return system, curve


def _solutions_at(system, curve, w):
    out = []
    for j in range(len(curve) - 1):
        a, b = curve.omega[j], curve.omega[j + 1]
        if (a - w) * (b - w) <= 0 and a != b:
            f = (w - a) / (b - a)
            out.append((solve_at(system, curve.Q[:, j] + f * (curve.Q[:, j + 1] - curve.Q[:, j]), w),
                        bool(curve.stable[j] and curve.stable[j + 1])))
    return out


def _initial_state(layout, Q, w):
    x0 = Q[layout.index(0, 0)] + sum(Q[layout.index(0, k, "c")] for k in range(1, H + 1))
    v0 = w * sum(k * Q[layout.index(0, k, "s")] for k in range(1, H + 1))
    return np.array([x0, v0])


def test_the_curve_is_complete_with_exactly_two_folds(traced):
    system, curve = traced
    assert system.method == curve.method == "piecewise"
    assert curve.success and curve.status == 0
    assert curve.omega[0] == 0.5 and curve.omega[-1] == 2.0
    folds = [b for b in curve.bifurcations if b.kind == "fold"]
    assert len(folds) == 2 and len(curve.bifurcations) == 2
    # regression values of this method (H = 15), checked by time integration below
    assert sorted(b.omega for b in folds) == pytest.approx([1.09197, 1.44177], abs=2e-5)
    # the AFT solver: peak a1 about 1.2465 near w = 1.440
    a1 = np.hypot(curve.Q[system.layout.index(0, 1, "c")], curve.Q[system.layout.index(0, 1, "s")])
    i = int(np.argmax(a1))
    assert a1[i] == pytest.approx(1.2465, abs=1e-3) and curve.omega[i] == pytest.approx(1.440, abs=2e-3)


def test_three_solutions_at_1_3_each_checked_by_time_integration(traced):
    system, curve = traced
    sols = _solutions_at(system, curve, W)
    assert [s for _, s in sols] == [True, False, True]          # high stable, middle unstable, low stable
    rhs, switches = bump_stop()
    th = np.linspace(0, 2 * math.pi, 64, endpoint=False)
    for Q, stable in sols:
        y0 = _initial_state(system.layout, Q, W)
        y, mu_ref = periodic_orbit(rhs, switches, y0, W)
        # the periodic orbit of the time integration and the harmonic-balance orbit: x(t) over
        # a period agree to the truncation of H = 15, measured by the last harmonics kept
        # (the stop's kink makes them fall slowly, about as k^-2.3 here)
        x_ref, yy, t = [], y, 0.0
        for tk in th / W:
            yy = integrate(rhs, yy, t, tk, W, switches) if tk > t else yy
            t = tk
            x_ref.append(yy[0])
        x_hb = system.layout.synthesize(Q, th)[0]
        last = np.max(system.layout.amplitudes(Q, 0)[H - 2:])
        assert np.max(np.abs(np.array(x_ref) - x_hb)) < 3 * last + 1e-9
        mu, how = floquet_multipliers(system, Q, W)
        assert how == "hill"
        # Hill's multipliers with the exact Jacobian against the monodromy of the integration
        assert np.sort(np.abs(mu)) == pytest.approx(np.sort(np.abs(mu_ref)), rel=2e-4)
        assert (np.max(np.abs(mu_ref)) < 1) == stable


def test_each_fold_has_a_multiplier_at_one_in_the_time_integration(traced):
    # the monodromy matrix of the integration at the harmonic-balance state of each fold: a
    # multiplier at +1 (near a fold it moves like the square root of the distance, so the
    # H = 15 truncation of about 1e-4 allows about 1e-2), the other one equal to Hill's
    system, curve = traced
    rhs, switches = bump_stop()
    for b in curve.bifurcations:
        mu_ref = np.linalg.eigvals(monodromy_at(rhs, switches, _initial_state(system.layout, b.Q, b.omega), b.omega))
        at_one = int(np.argmin(np.abs(mu_ref - 1.0)))
        assert abs(mu_ref[at_one] - 1.0) < 2e-2
        other_hill = b.multipliers[np.argmax(np.abs(b.multipliers - 1.0))]
        assert abs(mu_ref[1 - at_one] - other_hill) < 1e-2


def test_plain_aft_converges_to_the_exact_solutions(traced):
    system, curve = traced
    force = lambda x, v, t: 0.05 * v + x + 20 * np.maximum(0, x - 0.5) - 0.1 * np.cos(W * t)  # noqa: E731
    for Q, _ in _solutions_at(system, curve, W)[:2]:   # the two solutions that touch the stop
        errors = [np.max(np.abs(plain_aft_solve(Q, W, force, H, N) - Q)) for N in (64, 512, 4096)]
        assert errors[-1] < 1e-5 and errors[-1] < errors[0] / 100


@pytest.mark.slow   # about a minute of Newmark on a loaded machine
def test_verify_agrees_with_newmark_on_the_piecewise_curve(traced):
    # reference: Newmark integration (qvsym.verify re-solves the curve's points by the curve's
    # own method, "piecewise", and integrates them; no contact location, 512 steps per period)
    _, curve = traced
    v = qvsym.verify(curve.model, curve=curve, per_branch=2, refine=False, peaks=False)
    assert len(v.omega) >= 4 and not v.diverged.any()
    assert np.all(v.harmonic_error < v.tolerance)
