"""The nondimensional form: the groups of docs/design.md section 1.5, and responses that scale exactly."""

import numpy as np
import pytest
import sympy as sp

import qvsym
from qvsym.errors import ModelError
from qvsym.model.nondimensional import nondimensionalize, reference_scales


def test_quarter_vehicle_nondimensional_equation_has_the_design_groups():
    m = qvsym.load_model("quarter-vehicle")
    L = 0.05
    nd = nondimensionalize(m, L)
    mref, wn = reference_scales(m)
    assert mref == 365.0 and wn == pytest.approx(np.sqrt(17.9e3 / 365.0))
    eom = qvsym.derive_equations(nd)
    s = eom.symbols
    values = dict(zip(s.params, nd.parameter_vector()))
    lhs = sp.expand(eom.equations[0].lhs.subs(values))
    x, v, a = s.q[0], s.qd[0], s.qdd[0]
    p = m.params
    zeta = p["c1"] / (2 * p["m"] * wn)
    expected = {a: 1.0, v: 2 * zeta, v**2: p["c2"] * L / p["m"], x: 1.0, x**2: p["k2"] * L / p["k1"],
                x**3: p["k3"] * L**2 / p["k1"]}
    for term, coeff in expected.items():
        assert float(lhs.coeff(term).subs({x: 0, v: 0, a: 0})) == pytest.approx(coeff, rel=1e-12)
    # docs/design.md section 1: zeta 0.049, eta 0.041, alpha2 0.5, alpha3 1.0, f 0.30
    assert (round(zeta, 3), round(p["c2"] * L / p["m"], 3), round(p["k2"] * L / p["k1"], 2),
            round(p["k3"] * L**2 / p["k1"], 1), round(p["me"] / (p["m"] * L), 2)) == (0.049, 0.041, 0.5, 1.0, 0.3)


def test_nondimensional_response_is_the_scaled_dimensional_one():
    m = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    L = 0.05
    nd = nondimensionalize(m, L)
    _, wn = reference_scales(m)
    c0 = qvsym.frc(m, omega=(0.5, 25.0), harmonics=3)
    c1 = qvsym.frc(nd, omega=(0.5 / wn, 25.0 / wn), harmonics=3)
    f0 = sorted(b.omega for b in c0.bifurcations if b.kind == "fold")
    f1 = sorted(b.omega * wn for b in c1.bifurcations if b.kind == "fold")
    assert np.allclose(f0, f1, rtol=1e-8)
    assert c1.max_abs().max() * L == pytest.approx(c0.max_abs().max(), rel=1e-8)


def test_bad_length_scale():
    with pytest.raises(ModelError, match="positive"):
        nondimensionalize("duffing", -1.0)
