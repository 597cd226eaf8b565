"""Bifurcation detection and exact location (qvsym.bifurcations)."""

import numpy as np
import pytest

import qvsym
from qvsym.continuation import NEIMARK_SACKER_EXAMPLE as NS
from qvsym.stability import monodromy


def test_neimark_sacker_of_the_two_dof_quarter_car():
    model = qvsym.load_model(NS["model"]).with_params(**NS["params"])
    found = {}
    for H in (3, NS["harmonics"]):
        curve = qvsym.frc(model, omega=NS["omega"], harmonics=H)
        found[H] = sorted(b.omega for b in curve.bifurcations if b.kind == "neimark-sacker")
        assert len(found[H]) == 2
    assert found[3] == pytest.approx(found[NS["harmonics"]], abs=1e-6)
    assert found[NS["harmonics"]] == pytest.approx(NS["neimark_sacker"], abs=1e-6)
    system = qvsym.harmonic_system(model, NS["harmonics"])
    for b in curve.bifurcations:
        # independent check: the monodromy matrix of the exact orbit has a complex pair on
        # the unit circle there
        mu, _, _ = monodromy(system, b.Q, b.omega, refine=True)
        pair = mu[np.abs(mu.imag) > 1e-3]
        assert len(pair) >= 2 and np.max(np.abs(np.abs(pair[:2]) - 1)) < 1e-6
    # the window between them is unstable through the complex pair only
    inside = (curve.omega > found[5][0] + 1e-3) & (curve.omega < found[5][1] - 1e-3)
    assert inside.any() and not curve.stable[inside].any()
    top = curve.multipliers[inside][:, 0]
    assert np.all(np.abs(top.imag) > 1e-3)


def test_sdof_model_has_no_neimark_sacker():
    # Liouville: the two multipliers multiply to exp(-c1 T / m) < 1, so a complex pair can
    # never reach the unit circle
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    curve = qvsym.frc(model, omega=(0.5, 30.0), harmonics=5)
    assert not [b for b in curve.bifurcations if b.kind == "neimark-sacker"]
    cplx = np.abs(curve.multipliers.imag).max(axis=1) > 1e-9
    assert np.all(np.abs(curve.multipliers[cplx]) < 1)
