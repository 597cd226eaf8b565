"""Classification truth near a Neimark-Sacker point: a stable period-1 orbit whose multipliers
sit within 1e-4 of the unit circle is reached too slowly for the settling test; Newton shooting
from the samples decides before any 'unsettled' or 'quasi-periodic' label (qvsym.dynamics.classify)."""

import numpy as np
import pytest

import qvsym
from qvsym.hb.frc import point_at
from qvsym.hb.stability import monodromy
from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS


def test_slowly_attracting_orbit_just_below_the_neimark_sacker_point_is_period_1():
    model = qvsym.load_model(NS["model"]).with_params(**NS["params"])
    w = 75.44   # 0.029 rad/s below the lower NS point: |mu| = 0.99991
    c = qvsym.classify(model, w)
    assert c.motion == "period-1"
    assert any("too slowly to settle" in note for note in c.evidence["notes"])
    # the orbit's multipliers against the monodromy matrix (DOP853) of the harmonic-balance orbit
    curve = qvsym.frc(model, omega=(75.0, 75.6), harmonics=NS["harmonics"])
    system = qvsym.harmonic_system(model, NS["harmonics"])
    mu, _, _ = monodromy(system, point_at(curve, w), w, refine=True)
    top = np.max(np.abs(mu))
    assert 0.9995 < top < 1.0
    # RK4 at 128 steps per period against DOP853: the exponents differ by ~1e-6 1/s (64 vs 128
    # steps: 8e-7), i.e. 1e-7 in |mu|
    assert c.evidence["floquet"]["multiplier_abs"][0] == pytest.approx(top, abs=1e-5)
