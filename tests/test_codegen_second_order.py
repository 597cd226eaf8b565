"""The fast second-order generator against its legacy path, the plain printer and forward-mode
tangents against SymPy.

References: the legacy path (``legacy=True``) is the generator the committed second-order
modules were written with before forward mode (dR/dw and dR/dp by ``sympy.diff`` of every
intermediate, canonical CSE, SymPy's NumPy printer); the plain printer's text is checked
against ``sympy.lambdify`` of the same expression, forward-mode tangents against
``sympy.diff``. Tolerances: the two generators evaluate the same exact expressions in a
different order of floating-point operations, so they agree to a few units in the last
place of the largest entry (1e-13 relative to it leaves a margin of about 100 ulp).
"""

import types

import numpy as np
import pytest
import sympy as sp

from qvsym.codegen.emitter import stored_order_code
from qvsym.codegen.second_order_writer import second_order_module_source
from qvsym.codegen.tangents import Tangents, forward_tangent
from qvsym.model.catalog import load_model
from qvsym.model.eom import derive_equations

ROAD_CAR = """
[model]
name = "road-car-2dof"
coordinates = ["zs", "zu"]
[parameters]
ms = 300.0
mu = 35.0
ks = 18.0e3
ks3 = 5.0e6
cs = 1000.0
cs3 = 40.0
kt = 160.0e3
Y = 0.01
V = 20.0
[inputs]
y = "Y*cos(w*t - w*2.6/V)"
[energy]
kinetic = "ms*zs_dot**2/2 + mu*zu_dot**2/2"
potential = "ks*(zs - zu)**2/2 + ks3*(zs - zu)**4/4 + kt*(zu - y)**2/2"
dissipation = "cs*(zs_dot - zu_dot)**2/2 + cs3*(zs_dot - zu_dot)**4/4"
"""


def _module(text, name):
    mod = types.ModuleType(name)
    exec(compile(text, name, "exec"), mod.__dict__)
    return mod


def _road_car(tmp_path):
    path = tmp_path / "road-car-2dof.toml"
    path.write_text(ROAD_CAR)
    return load_model(path)


@pytest.mark.parametrize("case", [("road-car", 3, 1), ("quarter-vehicle", 4, 2), ("duffing", 3, 1)])
def test_fast_generator_gives_the_legacy_numbers(case, tmp_path):
    """Every output of the three functions, at random points (single and batched), with random
    parameters: a 2-DOF user model with a delayed road input (cos of a phase in w and V) and a
    quartic damper, the quarter vehicle's v = 2 module and Duffing."""
    name, H, v = case
    model = _road_car(tmp_path) if name == "road-car" else load_model(name)
    eom = derive_equations(model)
    old = _module(second_order_module_source(model, H, v, eom, legacy=True), "legacy")
    new = _module(second_order_module_source(model, H, v, eom), "fast")
    assert new.N_UNKNOWNS == old.N_UNKNOWNS and new.PARAMETERS == old.PARAMETERS
    rng = np.random.default_rng(7)
    N, P = old.N_UNKNOWNS, len(old.PARAMETERS)
    compared = 0
    for batch in ((), (4,)):
        Q = rng.normal(size=(N, *batch)) * 0.3
        u = rng.normal(size=(N, *batch))
        w = rng.uniform(0.5, 3.0, size=batch) if batch else 1.7
        p = rng.uniform(0.5, 2.0, size=(P, *batch))
        for fname, args in (("jacobian_directional", (Q, w, p, u)), ("velocity_jacobian_directional", (Q, w, p, u)),
                            ("velocity_jacobian_derivatives", (Q, w, p))):
            a, b = getattr(old, fname)(*args), getattr(new, fname)(*args)
            for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
                x, y = np.asarray(x), np.asarray(y)
                assert x.shape == y.shape
                scale = max(np.max(np.abs(x)), 1e-300)
                assert np.max(np.abs(x - y)) <= 1e-13 * scale, fname
                compared += int(np.count_nonzero(x))
    assert compared > 100  # the outputs are not all zero


X, Y, Z, A = sp.symbols("x y z a", real=True)
PRINTED = [X + Y, X - Y, -X - Y, -2 * X, X / 2, -X / 2, X ** 2, -X ** 2, (X + Y) ** 2, 1 / X, 3 / X ** 2,
           -3 / (X * Y), X / (Y + Z), (X - Y) ** -2, sp.Rational(3, 7) * X * Y ** 2 - sp.Float(0.1) * Z,
           sp.cos(A * Y) + X, 2 * sp.Max(X, Y), sp.sqrt(Z) + 1, -1 - X, sp.Rational(-1, 2) + X, -(X + Y) * Z,
           (1 - X) ** 3, sp.pi * X, -sp.Rational(5, 3) * X / (Y ** 2 * (A + Z)), Y - 2 * X ** 3 / (A * Z),
           sp.Integer(-3), sp.Rational(-1, 2), X ** Y, 2 ** X, 1 + sp.I * X, sp.oo * X]


@pytest.mark.parametrize("expr", PRINTED, ids=str)
def test_plain_printer_text_evaluates_to_the_expression(expr):
    import functools

    values = {"x": 0.7, "y": -1.3, "z": 2.1, "a": 0.4}
    text = stored_order_code(expr)
    got = eval(text, {"numpy": np, "functools": functools}, dict(values))
    ref = sp.lambdify(sp.symbols("x y z a", real=True), expr, "numpy")(*values.values())
    assert got == pytest.approx(ref, rel=1e-15, abs=1e-15), text


def test_forward_tangent_is_the_derivative():
    """The tangent of random polynomial DAGs (sums, products, powers, a cosine) along a
    direction equals sympy.diff of the expanded expressions."""
    rng = np.random.default_rng(3)
    q = sp.symbols("q0:4", real=True)
    du = sp.symbols("d0:4", real=True)
    for _ in range(20):
        pool = list(q) + [A]
        assignments = []
        for k in range(6):
            i, j = rng.integers(len(pool), size=2)
            c = sp.Rational(int(rng.integers(-5, 6)), int(rng.integers(1, 4)))
            kind = k % 3
            rhs = [c * pool[i] * pool[j] + pool[j], (pool[i] - c) ** int(rng.integers(2, 4)),
                   sp.cos(A) * pool[i] + c][kind]
            s = sp.Symbol(f"_s{k}", real=True)
            assignments.append((s, rhs))
            pool.append(s)
        outputs = [pool[-1] * pool[-2] + q[0], pool[-3] ** 2]
        tangents = Tangents(assignments)
        got = tangents.derivative(outputs, dict(zip(q, du)))
        defs = dict(assignments + tangents.new)
        full = lambda e: e.xreplace(defs) if e.free_symbols & set(defs) else e  # noqa: E731
        for expr, d in zip(outputs, got):
            while d.free_symbols & set(defs):
                d = full(d)
            e = expr
            while e.free_symbols & set(defs):
                e = full(e)
            ref = sum(sp.diff(e, qi) * di for qi, di in zip(q, du))
            assert sp.expand(d - ref) == 0
    assert forward_tangent(sp.cos(A * q[0]), {q[0]: du[0]}) == -A * du[0] * sp.sin(A * q[0])
