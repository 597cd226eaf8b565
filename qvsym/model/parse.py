"""Safe parsing of model expressions into SymPy, and the symbolic checks of a model.

Expressions are parsed from Python's ``ast`` directly into SymPy objects: nothing is passed
to ``eval``, so a hostile model file cannot run code. Float literals become exact rationals
(``0.5`` -> ``1/2``) so that the closed-form projection stays exact.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

import sympy as sp

from qvsym.errors import ModelError
from qvsym.model.core import Model

__all__ = ["ModelSymbols", "model_symbols", "parse_expression", "check_model", "ParsedModel",
           "NON_POLYNOMIAL_FUNCTIONS"]

MAX_EXPONENT = 64

_FUNCTIONS = {
    "sin": sp.sin, "cos": sp.cos, "tan": sp.tan, "exp": sp.exp, "log": sp.log,
    "sqrt": sp.sqrt, "abs": sp.Abs, "Abs": sp.Abs, "sign": sp.sign, "tanh": sp.tanh,
    "sinh": sp.sinh, "cosh": sp.cosh, "atan": sp.atan, "Heaviside": sp.Heaviside,
    "Min": sp.Min, "Max": sp.Max, "min": sp.Min, "max": sp.Max,
}
_CONSTANTS = {"pi": sp.pi, "E": sp.E}

#: Function classes with no closed-form Fourier projection (AFT handles them).
NON_POLYNOMIAL_FUNCTIONS = (sp.Abs, sp.sign, sp.tanh, sp.sinh, sp.cosh, sp.exp, sp.log,
                            sp.Heaviside, sp.Min, sp.Max, sp.Piecewise, sp.atan, sp.tan)


@dataclass(frozen=True)
class ModelSymbols:
    """The SymPy symbols of a model (all real).

    ``y``, ``yd`` and ``ydd`` are the prescribed inputs, their rates and accelerations
    (``<y>``, ``<y>_dot``, ``<y>_ddot``); empty for a model without inputs.
    """

    q: tuple
    qd: tuple
    qdd: tuple
    params: tuple
    t: sp.Symbol
    w: sp.Symbol
    y: tuple = ()
    yd: tuple = ()
    ydd: tuple = ()

    @property
    def by_name(self) -> dict:
        """Symbols of the energies and forces: coordinates, velocities, parameters, inputs
        and their rates, t and w."""
        d = {s.name: s for s in self.q + self.qd + self.params + self.y + self.yd}
        d["t"] = self.t
        d["w"] = self.w
        return d

    @property
    def output_table(self) -> dict:
        """Symbols an output may use: those of :attr:`by_name`, the accelerations and the
        input accelerations."""
        return self.by_name | {s.name: s for s in self.qdd + self.ydd}


def model_symbols(model: Model) -> ModelSymbols:
    q = tuple(sp.Symbol(c, real=True) for c in model.coordinates)
    qd = tuple(sp.Symbol(c + "_dot", real=True) for c in model.coordinates)
    qdd = tuple(sp.Symbol(c + "_ddot", real=True) for c in model.coordinates)
    params = tuple(sp.Symbol(p, real=True) for p in model.parameter_names)
    names = model.input_names
    y = tuple(sp.Symbol(n, real=True) for n in names)
    yd = tuple(sp.Symbol(n + "_dot", real=True) for n in names)
    ydd = tuple(sp.Symbol(n + "_ddot", real=True) for n in names)
    return ModelSymbols(q, qd, qdd, params, sp.Symbol("t", real=True), sp.Symbol("w", positive=True), y, yd, ydd)


def parse_expression(text: str, symbols: dict, what: str = "expression") -> sp.Expr:
    """Parse ``text`` into a SymPy expression over ``symbols`` (name -> Symbol).

    ``^`` is read as a power. Raises :class:`ModelError` naming the problem.
    """
    try:
        tree = ast.parse(text.replace("^", "**"), mode="eval")
    except SyntaxError as exc:
        raise ModelError(f"{what}: cannot parse {text!r} ({exc.msg} at column {exc.offset})") from None
    except (ValueError, RecursionError, MemoryError):
        raise ModelError(f"{what}: cannot parse {text[:60]!r}") from None
    try:
        return _build(tree.body, symbols, what)
    except RecursionError:
        raise ModelError(f"{what}: expression is nested too deeply") from None


def _build(node, symbols, what):
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ModelError(f"{what}: literal {node.value!r} is not a number")
        if isinstance(node.value, int):
            return sp.Integer(node.value)
        if node.value != node.value or node.value in (float("inf"), float("-inf")):
            raise ModelError(f"{what}: literal {node.value!r} is not finite")
        return sp.Rational(repr(node.value))
    if isinstance(node, ast.Name):
        if node.id in symbols:
            return symbols[node.id]
        if node.id in _CONSTANTS:
            return _CONSTANTS[node.id]
        if node.id in _FUNCTIONS:
            raise ModelError(f"{what}: function {node.id!r} used without arguments")
        known = ", ".join(sorted(symbols))
        raise ModelError(f"{what}: unknown symbol {node.id!r}; known symbols are {known}")
    if isinstance(node, ast.UnaryOp):
        arg = _build(node.operand, symbols, what)
        if isinstance(node.op, ast.USub):
            return -arg
        if isinstance(node.op, ast.UAdd):
            return arg
        raise ModelError(f"{what}: operator {type(node.op).__name__} is not allowed")
    if isinstance(node, ast.BinOp):
        a = _build(node.left, symbols, what)
        b = _build(node.right, symbols, what)
        op = node.op
        if isinstance(op, ast.Add):
            return a + b
        if isinstance(op, ast.Sub):
            return a - b
        if isinstance(op, ast.Mult):
            return a * b
        if isinstance(op, ast.Div):
            if b == 0:
                raise ModelError(f"{what}: division by zero")
            return a / b
        if isinstance(op, ast.Pow):
            if b.is_number and abs(b) > MAX_EXPONENT:
                raise ModelError(f"{what}: exponent {b} is too large (the limit is {MAX_EXPONENT})")
            if a == 0 and b.is_number and b < 0:
                raise ModelError(f"{what}: zero to a negative power")
            return a ** b
        raise ModelError(f"{what}: operator {type(op).__name__} is not allowed (use + - * / **)")
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in _FUNCTIONS:
            name = getattr(node.func, "id", ast.dump(node.func)[:30])
            raise ModelError(
                f"{what}: unknown function {name!r}; allowed are {', '.join(sorted(set(_FUNCTIONS)))}"
            )
        if node.keywords:
            raise ModelError(f"{what}: keyword arguments are not allowed in {node.func.id}()")
        args = [_build(a, symbols, what) for a in node.args]
        fn = _FUNCTIONS[node.func.id]
        if fn in (sp.Min, sp.Max):
            if len(args) < 2:
                raise ModelError(f"{what}: {node.func.id}() needs at least two arguments")
        elif len(args) != 1:
            raise ModelError(f"{what}: {node.func.id}() takes one argument, got {len(args)}")
        return fn(*args)
    raise ModelError(f"{what}: {type(node).__name__} is not allowed in an expression")


@dataclass(frozen=True)
class ParsedModel:
    """A model's expressions as SymPy objects, after all checks."""

    symbols: ModelSymbols
    kinetic: sp.Expr
    potential: sp.Expr
    dissipation: sp.Expr
    forces: tuple  # one expression per coordinate (0 where none is given)
    inputs: tuple = ()   # one expression in t, w and parameters per input
    outputs: tuple = ()  # one expression per output, in the symbols of ModelSymbols.output_table


def check_model(model: Model) -> ParsedModel:
    """Parse and check every expression of ``model``; raise :class:`ModelError` if invalid.

    Checks: syntax and known symbols; which symbols each energy may use (T: velocities and
    parameters; V: coordinates, inputs and parameters; D: coordinates, velocities, inputs,
    input rates and parameters); inputs use parameters, t and w only; forces, inputs and
    outputs periodic in w t (t only inside cos/sin(k w t + phase) with rational k). A
    parameter declared in ``model.frequency_ratios`` (r) may appear only there, as
    cos/sin(a w t + b r w t + phase) with rational a, b: nowhere in the energies, in no
    amplitude, in no phase.
    """
    s = model_symbols(model)
    table = s.by_name
    ratios = tuple(table[r] for r in model.frequency_ratios)
    inputs = []
    for name, text in model.inputs:
        Y = parse_expression(text, table, f"input {name}")
        _check_uses(Y, set(s.params) | {s.t, s.w}, f"input {name}",
                    "an input is a prescribed function of time: it may use parameters, t and w only")
        check_periodic(Y, s.t, s.w, f"input {name}", ratios)
        inputs.append(Y)
    T = parse_expression(model.kinetic, table, "kinetic energy")
    V = parse_expression(model.potential, table, "potential energy")
    D = parse_expression(model.dissipation, table, "dissipation function")
    moving = set(s.y) | set(s.yd)
    if T.free_symbols & moving:
        used = ", ".join(sorted(str(x) for x in T.free_symbols & moving))
        raise ModelError(f"kinetic energy uses the input {used}: inputs (prescribed base motions) may enter "
                         "V, D and the forces only; write T in the velocities of the coordinates")
    allowed_T = set(s.qd) | set(s.params)
    allowed_V = set(s.q) | set(s.params) | set(s.y)
    allowed_D = set(s.q) | set(s.qd) | set(s.params) | moving
    _check_uses(T, allowed_T, "kinetic energy",
                "a configuration- or time-dependent mass matrix is unsupported: T may use velocities and parameters only")
    _check_uses(V, allowed_V, "potential energy",
                "V may use coordinates, inputs and parameters only; put time-dependent loads in [forces], "
                "or declare a base motion in [inputs] and use its name")
    _check_uses(D, allowed_D, "dissipation function",
                "D may use coordinates, velocities, inputs, input rates and parameters only")
    for what, E in (("kinetic energy", T), ("potential energy", V), ("dissipation function", D)):
        _check_uses(E, E.free_symbols - set(ratios) | {s.t}, what,
                    "a frequency ratio may appear only in cos/sin(r*w*t) of the forces and inputs")
    forces = dict(model.forces)
    fexprs = []
    for c in model.coordinates:
        text = forces.get(c, "0")
        F = parse_expression(text, table, f"force on {c}")
        check_periodic(F, s.t, s.w, f"force on {c}", ratios)
        fexprs.append(F)
    outputs = []
    for name, text in model.outputs:
        O = parse_expression(text, s.output_table, f"output {name}")
        check_periodic(O, s.t, s.w, f"output {name}", ratios)
        outputs.append(O)
    return ParsedModel(s, T, V, D, tuple(fexprs), tuple(inputs), tuple(outputs))


def _check_uses(expr, allowed, what, hint):
    extra = sorted((str(x) for x in expr.free_symbols - allowed))
    if extra:
        raise ModelError(f"{what} uses {', '.join(extra)}: {hint}")


def check_periodic(expr, t, w, what, ratios=()):
    """Raise unless ``t`` appears in ``expr`` only inside cos/sin(k*w*t + phase), k rational.

    With frequency-ratio symbols ``ratios`` the argument may be (a + b r) w t + phase with
    a, b rational, and r may appear nowhere else in ``expr``."""
    if ratios:
        stray = set(ratios) & expr.subs(t, 0).free_symbols
        if stray:
            name = ", ".join(sorted(str(r) for r in stray))
            raise ModelError(f"{what}: the frequency ratio {name} appears outside cos/sin({name}*w*t); "
                             "use another parameter for amplitudes and phases")
    if t not in expr.free_symbols:
        return
    if isinstance(expr, (sp.sin, sp.cos)):
        arg = sp.expand(expr.args[0])
        if t in arg.free_symbols:
            coeff = arg.coeff(t)
            rest = sp.simplify(arg - coeff * t)
            ratio = sp.expand(sp.simplify(coeff / w))
            if t in rest.free_symbols or t in coeff.free_symbols or not _is_frequency(ratio, ratios):
                raise ModelError(
                    f"{what}: {expr} is not periodic in w*t; time may appear only as cos(k*w*t) or sin(k*w*t) with rational k"
                )
            return
    if expr.is_Symbol:
        raise ModelError(
            f"{what}: t appears outside cos/sin(k*w*t); forces and inputs must be periodic in w*t"
        )
    if isinstance(expr, sp.Pow) and t in expr.exp.free_symbols:
        raise ModelError(f"{what}: t appears in an exponent; forces and inputs must be periodic in w*t")
    if expr.is_Function and not isinstance(expr, (sp.sin, sp.cos)):
        # tanh(cos(w t)) etc. stay periodic; exp(t) does not: recurse into the argument.
        pass
    for a in expr.args:
        check_periodic(a, t, w, what, ratios)


def _is_frequency(ratio, ratios):
    """True if ``ratio`` (a frequency over w) is a + b r with rational a, b, not zero."""
    if ratio == 0:
        return False
    if ratio.is_Rational:
        return True
    if not ratios or not ratio.free_symbols <= set(ratios):
        return False
    poly = sp.Poly(ratio, *ratios) if ratio.is_polynomial(*ratios) else None
    return poly is not None and poly.total_degree() <= 1 and all(c.is_Rational for c in poly.coeffs())


def forcing_harmonics(expr, t, w):
    """Set of rational frequency ratios r for which cos/sin(r w t + ...) occur in ``expr``."""
    out = set()
    for node in sp.preorder_traversal(expr):
        if isinstance(node, (sp.sin, sp.cos)) and t in node.free_symbols:
            out.add(sp.expand(node.args[0]).coeff(t) / w)
    return out
