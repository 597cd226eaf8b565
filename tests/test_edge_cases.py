"""Numerical edge cases, each with a clear outcome (issue 9)."""

import numpy as np
import pytest

import qvsym
from qvsym.errors import InputError
from qvsym.results import COMPLETE
from qvsym.time.newmark import MIN_STEPS_PER_HARMONIC, step_warning

DUFFING = qvsym.load_model("duffing")


def test_zero_damping_frc_satisfies_the_undamped_relation_and_sits_on_the_unit_circle():
    m = DUFFING.with_params(c=0.0)
    c = qvsym.frc(m, omega=(0.6, 2.5), harmonics=1)
    assert c.status == COMPLETE and c.success
    Q = c.Q
    A = np.hypot(Q[1], Q[2])
    # single-harmonic undamped Duffing: (k - m w^2 + 3/4 k3 A^2) A = +-F
    resid = np.abs((1 - c.omega**2 + 0.75 * A**2) * A) - 1.0
    assert np.max(np.abs(resid)) < 1e-9
    # conservative: |det monodromy| = 1, the multipliers of stable points lie on the unit circle
    mu = c.multipliers[c.stable]
    assert mu.size and np.allclose(np.abs(mu), 1.0, atol=1e-8)


def test_zero_damping_start_on_a_harmonic_resonance_is_refused_clearly():
    # H = 3, c = 0: harmonic 2 of w = 0.5 meets w_n = 1, the linear start is singular
    with pytest.raises(InputError, match="singular"):
        qvsym.frc(DUFFING.with_params(c=0.0), omega=(0.5, 2.5), harmonics=3)


def test_negative_linear_stiffness_gives_the_unstable_branch_about_the_saddle():
    c = qvsym.frc(DUFFING.with_params(k=-1.0, c=0.2, F=0.3), omega=(0.5, 2.5), harmonics=3)
    assert c.status == COMPLETE and c.success and not c.stable.any()
    assert np.all(np.abs(c.multipliers[:, 0]) > 1.0)


def test_frequency_near_zero_is_the_quasi_static_response():
    # quasi-static: k x + k3 x^3 = F at the crest, the real root of x^3 + x - 1 = 0; the HB
    # value of x(theta = 0) converges to it as H grows (the waveform is smooth, not a sine)
    errors = []
    for H in (3, 5, 7):
        c = qvsym.frc(DUFFING, omega=(1e-4, 0.3), harmonics=H)
        assert c.stable[0]
        x0 = float(np.sum(c.Q[[0] + [2 * k - 1 for k in range(1, H + 1)], 0]))
        errors.append(abs(x0 - 0.6823278038))
    assert errors[0] > errors[1] > errors[2] and errors[2] < 1e-3


def test_very_large_frequency_is_the_mass_line():
    c = qvsym.frc(DUFFING, omega=(10.0, 1e4), harmonics=3)
    a1 = c.amplitudes()[-1, 1]
    assert a1 == pytest.approx(1.0 / (1e8 - 1.0), rel=1e-6)


def test_newmark_warns_when_the_step_is_too_large_for_the_response():
    ok = qvsym.simulate("quarter-vehicle", 15.5, periods=200, steps_per_period=128)
    assert not any("accuracy lost" in m for m in ok.messages)
    coarse = qvsym.simulate("quarter-vehicle", 15.5, periods=200, steps_per_period=32)
    warn = [m for m in coarse.messages if "accuracy lost" in m]
    assert len(warn) == 1 and "steps_per_period >=" in warn[0]


def test_step_warning_threshold():
    amp = np.zeros((1, 6, 1))
    amp[0, 1, 0], amp[0, 3, 0] = 1.0, 2e-3          # harmonic 3 matters
    assert step_warning(amp, 3 * MIN_STEPS_PER_HARMONIC) is None
    assert "harmonic 3" in step_warning(amp, 3 * MIN_STEPS_PER_HARMONIC - 1)
    amp[0, 3, 0] = 5e-4                              # below the significance level
    assert step_warning(amp, 30) is None


def test_sign_and_heaviside_terms_generate_time_functions_and_run_by_aft():
    """d sign/dx and d Heaviside/dx are DiracDelta: the tangents use the derivative almost
    everywhere (zero), closed form refuses the terms, AFT evaluates them."""
    m = qvsym.Model("coulomb", ("x",), (("m", 1.0), ("c", 0.1), ("k", 1.0), ("mu", 0.05), ("F", 0.5)),
                    kinetic="m*x_dot**2/2", potential="k*x**2/2", dissipation="c*x_dot**2/2",
                    forces=(("x", "F*cos(w*t) - mu*sign(x_dot) - 0.01*Heaviside(x)"),))
    td = qvsym.time_domain(m)
    f, K, C = td.force_and_tangents(np.array([0.1]), np.array([0.2]), 0.0, 1.2, np.array(m.parameter_vector()))
    assert f[0] == pytest.approx(0.1 * 0.2 + 0.1 - 0.5 + 0.05 + 0.01) and K[0, 0] == 1.0 and C[0, 0] == 0.1
    with pytest.raises(qvsym.GenerationError, match="aft"):
        qvsym.harmonic_system(m, 3, method="closed-form")
    af = qvsym.harmonic_system(m, 3, method="aft", samples=1024)
    assert np.all(np.isfinite(af.residual(np.full(7, 0.1), 1.2)))


def test_zero_damping_reports_no_spurious_neimark_sacker_points():
    c = qvsym.frc(DUFFING.with_params(c=0.0), omega=(0.6, 2.5), harmonics=3)
    assert not [b for b in c.bifurcations if b.kind == "neimark-sacker"]
    # while the damped 2-DOF example keeps its genuine pair of NS points
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as ns

    m = qvsym.load_model(ns["model"]).with_params(**ns["params"])
    d = qvsym.frc(m, omega=ns["omega"], harmonics=ns["harmonics"])
    got = sorted(b.omega for b in d.bifurcations if b.kind == "neimark-sacker")
    assert np.allclose(got, ns["neimark_sacker"], atol=1e-5)


def test_too_few_harmonics_is_flagged_with_an_estimate(caplog):
    import logging

    with caplog.at_level(logging.WARNING, logger="qvsym"):
        c1 = qvsym.frc(DUFFING, omega=(0.5, 2.5), harmonics=1)
    assert any("may be too small" in r.getMessage() for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="qvsym"):
        c7 = qvsym.frc(DUFFING, omega=(0.5, 2.5), harmonics=7)
    assert not any("may be too small" in r.getMessage() for r in caplog.records)
    # the estimate of the neglected harmonics falls geometrically with H
    assert c1.truncation() > 0.1 > 1e-3 > c7.truncation()
    # and it predicts the harmonics the truncated solution misses: compare with the H = 7 curve
    A = c7.amplitudes().T   # (H + 1, points)
    true_above_1 = np.max(A[2:] / A[1:].max(axis=0))
    true_above_3 = np.max(A[4:] / A[1:].max(axis=0))
    c3 = qvsym.frc(DUFFING, omega=(0.5, 2.5), harmonics=3)
    assert c1.truncation() == pytest.approx(true_above_1, rel=0.25)
    assert c3.truncation() == pytest.approx(true_above_3, rel=0.1)


def test_continuation_through_the_cusp_where_the_two_folds_merge():
    """Near the cusp of the fold curve (me ~ 0.84 kg m) the jump interval shrinks to a point;
    the continuation neither fails nor invents folds, and below the cusp there are none."""
    base = qvsym.load_model("quarter-vehicle")
    gaps = []
    for me in (1.0, 0.95, 0.9, 0.85):
        c = qvsym.frc(base.with_params(me=me), omega=(5.0, 12.0), harmonics=3)
        folds = sorted(b.omega for b in c.bifurcations if b.kind == "fold")
        assert c.status == COMPLETE and c.success and len(folds) == 2
        gaps.append(folds[1] - folds[0])
    assert all(a > b for a, b in zip(gaps, gaps[1:])) and gaps[-1] < 0.01
    below = qvsym.frc(base.with_params(me=0.8), omega=(5.0, 12.0), harmonics=3)
    assert below.status == COMPLETE and below.success and not [b for b in below.bifurcations if b.kind == "fold"]
    assert below.stable.all()
