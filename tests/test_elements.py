"""Suspension elements (qvsym/model/elements.py) against their hand-written definitions.

References: each element's force law written out here in numpy from its textbook definition
(one-sided spring on the overlap, bilinear damper, blow-off valve, tyre contact force
kt max(0, static deflection + compression)); the force must equal both the element's
``force`` text and the derivative of its energy (dV/ds or dD/dv, by SymPy). A model built
from elements must have the same residual, by the exact piecewise projection, as the same
model written out by hand.
"""

import math

import numpy as np
import pytest
import sympy as sp

import qvsym
from qvsym.errors import ModelError
from qvsym.hb.system import harmonic_system
from qvsym.model.parse import parse_expression

S = sp.Symbol("s")
SAMPLES = np.linspace(-0.05, 0.05, 41)     # compressions (m) or velocities (m/s), across each switch


def _num(text):
    return sp.lambdify(S, parse_expression(text, {"s": S, "kb": sp.Symbol("kb")}), "numpy")


def _check(element, hand, energy, weight=0.0):
    force = np.array([float(_num(element.force)(x)) for x in SAMPLES])
    d_energy = sp.diff(parse_expression(energy, {"s": S}), S)
    from_energy = np.array([float(d_energy.subs(S, x)) for x in SAMPLES])
    expected = np.array([hand(x) for x in SAMPLES])
    assert force == pytest.approx(expected, rel=1e-12, abs=1e-9)
    assert from_energy + weight == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_bump_and_rebound_stops_with_progressive_rubber():
    kb, kb3, g = 1.5e5, 4.0e8, 0.015
    _check(qvsym.bump_stop("s", g, kb, progressive=kb3),
           lambda s: kb * max(0, s - g) + kb3 * max(0, s - g) ** 3,
           qvsym.bump_stop("s", g, kb, progressive=kb3).potential)
    # rebound: pulls back (negative force against compression) once extension -s exceeds the gap
    e = qvsym.rebound_stop("s", 0.02, 9e4)
    _check(e, lambda s: -9e4 * max(0, -s - 0.02), e.potential)
    assert float(_num(e.force)(-0.03)) == pytest.approx(-900.0)


def test_assistant_spring_makes_a_bilinear_suspension():
    e = qvsym.assistant_spring("s", 0.01, 3e4)
    _check(e, lambda s: 3e4 * max(0.0, s - 0.01), e.potential)


def test_asymmetric_damper():
    e = qvsym.asymmetric_damper("s", compression=800.0, rebound=2400.0)
    _check(e, lambda v: (800.0 if v > 0 else 2400.0) * v, e.dissipation)


def test_blow_off_damper_is_piecewise_linear_in_velocity():
    c, vb, c2 = 3000.0, 0.02, 500.0

    def hand(v):
        if abs(v) <= vb:
            return c * v
        return math.copysign(c * vb + c2 * (abs(v) - vb), v)

    e = qvsym.blow_off_damper("s", c, vb, c2)
    _check(e, hand, e.dissipation)


def test_tyre_leaves_the_road_and_its_energy_carries_the_weight():
    kt, load = 2.0e5, 3000.0      # static deflection 15 mm
    e = qvsym.tyre("s", kt, load)
    # dV/ds is the contact force less the weight the static load balances (gravity, in V too)
    _check(e, lambda s: kt * max(0.0, load / kt + s), e.potential, weight=load)
    # off the road (s < -15 mm) the wheel carries nothing; at static equilibrium, the load
    assert float(_num(e.force)(-0.02)) == 0.0 and float(_num(e.force)(0.0)) == pytest.approx(load)


def test_bad_element_settings_are_refused_in_one_line():
    with pytest.raises(ModelError, match="must be a number or an expression"):
        qvsym.bump_stop("s", None, 1.0)
    with pytest.raises(ModelError, match="unknown element kind 'bumpstop'"):
        qvsym.model_from_toml(TOML.replace('"bump_stop"', '"bumpstop"'), check=False)
    with pytest.raises(ModelError, match="missing key 'gap'"):
        qvsym.model_from_toml(TOML.replace('gap = "g"\n', ""), check=False)


BASE = dict(name="stop-elements", coordinates=("x",),
            parameters=(("c", 0.05), ("kb", 20.0), ("g", 0.5), ("F", 0.1), ("cr", 0.3)),
            kinetic="x_dot**2/2", forces=(("x", "F*cos(w*t)"),))

TOML = '''
[model]
name = "stop-elements"
coordinates = ["x"]
[parameters]
c = 0.05
kb = 20.0
g = 0.5
F = 0.1
cr = 0.3
[energy]
kinetic = "x_dot**2/2"
potential = "x**2/2"
[forces]
x = "F*cos(w*t)"
[elements.stop]
kind = "bump_stop"
compression = "x"
gap = "g"
stiffness = "kb"
[elements.damper]
kind = "asymmetric_damper"
velocity = "x_dot"
compression = "c"
rebound = "cr"
'''


def test_model_from_elements_has_the_residual_of_the_hand_written_model():
    built = qvsym.with_elements(qvsym.Model(potential="x**2/2", **BASE),
                                qvsym.bump_stop("x", "g", "kb"), qvsym.asymmetric_damper("x_dot", "c", "cr"))
    hand = qvsym.Model(potential="x**2/2 + kb*Max(0, x - g)**2/2",
                       dissipation="cr*x_dot**2/2 + (c - cr)*Max(0, x_dot)**2/2", **BASE)
    read = qvsym.model_from_toml(TOML)
    assert read == built
    assert qvsym.model_from_toml(qvsym.model_to_toml(read)) == read       # round trip
    a, b = harmonic_system(built, 7), harmonic_system(hand.with_params(), 7)
    assert a.method == b.method == "piecewise"
    rng = np.random.default_rng(3)
    for _ in range(4):
        Q = 0.8 * rng.standard_normal(a.size) / (1 + np.arange(a.size))
        w = rng.uniform(0.5, 2.0)
        ra, rb = a.residual(Q, w), b.residual(Q, w)
        assert np.abs(ra - rb).max() < 1e-12 * (1 + np.abs(rb).max())
        assert np.abs(ra).max() > 1e-3            # a residual that could differ


def test_the_other_elements_build_the_hand_written_model():
    """Assistant spring, progressive rebound stop, blow-off damper and a lift-off tyre on a
    1-DOF body (tyre compression -x, load W): the hand-written energies below are the
    textbook ones (tyre: kt max(0, W/kt - x)^2/2 + W x, the contact spring plus the weight;
    blow-off: slope c2 everywhere plus (c - c2) times the clipped velocity, integrated in v)."""
    base = dict(name="more-elements", coordinates=("x",),
                parameters=(("kt", 1.0), ("W", 0.3), ("ka", 2.0), ("a", 0.2), ("kr", 5.0), ("kr3", 40.0),
                            ("gr", 0.25), ("c", 0.2), ("vb", 0.1), ("c2", 0.05), ("F", 0.2)),
                kinetic="x_dot**2/2", forces=(("x", "F*cos(w*t)"),))
    built = qvsym.with_elements(qvsym.Model(**base), qvsym.assistant_spring("x", "a", "ka"),
                                qvsym.rebound_stop("x", "gr", "kr", progressive="kr3"),
                                qvsym.blow_off_damper("x_dot", "c", "vb", "c2"), qvsym.tyre("-x", "kt", "W"))
    hand = qvsym.Model(potential="kt*Max(0, W/kt - x)**2/2 + W*x + ka*Max(0, x - a)**2/2"
                                 " + kr*Max(0, -x - gr)**2/2 + kr3*Max(0, -x - gr)**4/4",
                       dissipation="c2*x_dot**2/2 + (c - c2)*(x_dot**2 - Max(0, x_dot - vb)**2"
                                   " - Max(-x_dot - vb, 0)**2)/2",
                       **{**base, "name": "more-elements-hand"})
    a, b = harmonic_system(built, 7), harmonic_system(hand, 7)
    assert a.method == b.method == "piecewise"
    rng = np.random.default_rng(5)
    for _ in range(4):
        Q = 0.6 * rng.standard_normal(a.size) / (1 + np.arange(a.size))
        w = rng.uniform(0.5, 2.0)
        ra, rb = a.residual(Q, w), b.residual(Q, w)
        assert np.abs(ra - rb).max() < 1e-11 * (1 + np.abs(rb).max())
        assert np.abs(ra).max() > 1e-3
