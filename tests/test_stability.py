"""Floquet multipliers: Hill's method against the monodromy matrix (DOP853), Liouville."""

import numpy as np
import pytest

import qvsym
from qvsym.hb.frc import point_at
from qvsym.hb.stability import hill_multipliers, is_stable, monodromy


def _gap(a, b):
    return float(np.max(np.abs(np.sort_complex(a) - np.sort_complex(b))))


@pytest.fixture(scope="module")
def pyharm7():
    return qvsym.frc("duffing", omega=(0.01, 2.5), harmonics=7)


def test_liouville_quarter_vehicle():
    # product of the multipliers = exp(-c1 T / m) whatever the orbit (damping c1 x' + c2 x'^2)
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    curve = qvsym.frc(model, omega=(6.0, 12.0), harmonics=7)
    system = qvsym.harmonic_system(model, 7)
    m, c1 = model.params["m"], model.params["c1"]
    checked = {True: 0, False: 0}
    for j in range(0, len(curve), max(1, len(curve) // 12)):
        w = curve.omega[j]
        mu, _, _ = monodromy(system, curve.Q[:, j], w, refine=True)
        exact = np.exp(-c1 * 2 * np.pi / w / m)
        assert abs(np.prod(mu).real / exact - 1) < 1e-8 and abs(np.prod(mu).imag) < 1e-12
        # Hill's product obeys it as well (the HB orbit is periodic by construction)
        assert abs(np.prod(curve.multipliers[j]).real / exact - 1) < 1e-8
        checked[bool(curve.stable[j])] += 1
    assert checked[True] and checked[False]


def test_hill_equals_monodromy_at_h7_on_the_pyharm_case(pyharm7):
    system = qvsym.harmonic_system("duffing", 7)
    seen = {True: 0, False: 0}
    for j in range(0, len(pyharm7), 4):
        w = pyharm7.omega[j]
        if w < 1.5:  # below, the super-harmonic content needs more harmonics (gap 2e-6 at 1.35)
            continue
        mu, _, _ = monodromy(system, pyharm7.Q[:, j], w, refine=True)
        assert _gap(mu, pyharm7.multipliers[j]) < 1e-6
        assert is_stable(mu) == pyharm7.stable[j]
        seen[bool(pyharm7.stable[j])] += 1
    assert seen[True] >= 5 and seen[False] >= 3


@pytest.mark.parametrize("stable", [True, False])
def test_hill_gap_falls_with_harmonics(stable):
    gaps = []
    for H in (3, 5, 7, 10):
        curve = qvsym.frc("duffing", omega=(1.0, 2.5), harmonics=H, stability=True)
        Q = point_at(curve, 1.75, stable=stable)
        system = qvsym.harmonic_system("duffing", H)
        mu, _, _ = monodromy(system, Q, 1.75, refine=True)
        gaps.append(_gap(mu, hill_multipliers(system, Q, 1.75)))
    assert all(b < a for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[2] < 1e-6 and gaps[0] / gaps[2] > 100


def test_stable_labels_agree_along_quarter_vehicle():
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    curve = qvsym.frc(model, omega=(2.0, 14.0), harmonics=5)
    system = qvsym.harmonic_system(model, 5)
    folds = [b.omega for b in curve.bifurcations]
    compared = 0
    for j in range(0, len(curve), 6):
        if min(abs(curve.omega[j] - f) for f in folds) < 1e-2:
            continue
        mu, _, _ = monodromy(system, curve.Q[:, j], curve.omega[j], refine=True)
        assert is_stable(mu) == curve.stable[j]
        compared += 1
    assert compared > 20 and not np.all(curve.stable)


def test_selection_criteria_agree_on_a_converged_point(pyharm7):
    system = qvsym.harmonic_system("duffing", 7)
    j = int(np.argmax(pyharm7.omega))
    a = hill_multipliers(system, pyharm7.Q[:, j], pyharm7.omega[j], select="symmetry")
    b = hill_multipliers(system, pyharm7.Q[:, j], pyharm7.omega[j], select="imaginary")
    assert _gap(a, b) < 1e-8


@pytest.mark.parametrize("harmonics", [1, 3, 5])
def test_middle_branch_between_folds_is_unstable_at_every_h(harmonics):
    # saddle-node theory: a real multiplier passes +1 at each fold, so the middle branch
    # is unstable and the outer ones stable (at H = 1 a DC-centred artefact pair of the
    # truncated Hill matrix must not be taken for the exponents)
    curve = qvsym.frc("duffing", omega=(1.0, 2.5), harmonics=harmonics)
    i0, i1 = sorted(b.index for b in curve.bifurcations if b.kind == "fold")
    assert not curve.stable[i0 + 1:i1 + 1].any()
    assert curve.stable[:i0 + 1].all() and curve.stable[i1 + 1:].all()
    mid = curve.multipliers[(i0 + i1) // 2]
    assert np.all(np.abs(mid.imag) < 1e-12) and mid.real.max() > 1


def test_liouville_formula_from_the_hb_orbit():
    from qvsym.hb.stability import liouville_log_product

    model = qvsym.load_model("quarter-vehicle")
    system = qvsym.harmonic_system(model, 5)
    curve = qvsym.frc(model, omega=(8.0, 30.0), harmonics=5, direction=-1)
    for j in range(0, len(curve), 10):
        w = curve.omega[j]
        # c2 x'^2 contributes 2 c2 x' / m, whose mean over a period is zero
        assert liouville_log_product(system, curve.Q[:, j], w) == pytest.approx(-250 / 365 * 2 * np.pi / w,
                                                                                rel=1e-12)


def test_low_h_falls_back_instead_of_inventing_neimark_sacker():
    # at H = 1 the truncated Hill matrix turns the period doubling of the SDOF model into a
    # complex pair crossing the unit circle; the Liouville check catches it (product 1.23
    # instead of exp(-c1 T / m) = 0.76) and the monodromy matrix gives the -1 multiplier
    curve = qvsym.frc("quarter-vehicle", omega=(8.0, 30.0), harmonics=1, direction=-1)
    kinds = sorted(b.kind for b in curve.bifurcations)
    assert kinds == ["fold", "period-doubling", "period-doubling"]
    assert curve.stability_fallbacks > 0
    pds = sorted(b.omega for b in curve.bifurcations if b.kind == "period-doubling")
    assert pds == pytest.approx([14.375, 16.141], abs=0.01)  # H = 5 values, to H = 1 accuracy
