"""Symbolic analysis of switched (piecewise-polynomial) forces, and their generated module.

A force built from polynomials switched by ``Max``, ``Min``, ``Heaviside``, ``Abs`` and
``sign`` of polynomial switching functions is rewritten with the unit step h_j = H(s_j):

    Max(a, b) = b + (a - b) H(a - b),   Min(a, b) = a - (a - b) H(a - b),
    Abs(u) = u (2 H(u) - 1),            sign(u) = 2 H(u) - 1,

(equal almost everywhere), and, since h_j^2 = h_j, written uniquely as a sum over subsets S
of the switches,

    f(q, q', t, w; p) = sum_S g_S(q, q', t, w; p) prod_{j in S} h_j,     S = () the smooth part,

with every coefficient g_S and every switching function s_j a polynomial in the state and in
the periodic forcing terms cos/sin(r w t). Along a periodic state both are finite Fourier
series, which :mod:`qvsym.piecewise.projection` projects exactly between the switching instants.

The generated ``<stem>_piecewise`` module holds s_j, g_S and their derivatives as numpy
functions (no SymPy when it is loaded), the degrees that fix how many samples give their
Fourier coefficients exactly, and for every (S, j) whether g_S vanishes on s_j = 0 (the force
is then continuous there and the boundary terms of the Jacobian drop).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from qvsym.codegen.naming import GENERATOR_VERSION, PIECEWISE_FORMAT, PIECEWISE_KIND, seal
from qvsym.model.eom import EquationsOfMotion, derive_equations

__all__ = ["SwitchedForce", "NotSwitched", "switched_force", "piecewise_module_source", "PIECEWISE_KIND"]


_SWITCHING = (sp.Max, sp.Min, sp.Heaviside, sp.Abs, sp.sign)
_PRINTER = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})


class NotSwitched(ValueError):
    """The force is not a polynomial switched by polynomial switching functions (the reason
    is the message); such a model is solved by AFT."""


@dataclass(frozen=True)
class SwitchedForce:
    """f = sum_S g_S prod_{j in S} H(s_j) for a model (see the module docstring).

    Attributes
    ----------
    eom : EquationsOfMotion
    switches : tuple of sympy.Expr
        s_j(q, q', t, w; p), m of them.
    terms : tuple of tuple of int
        The subsets S; ``terms[0] == ()`` is the smooth part.
    coefficients : tuple of tuple of sympy.Expr
        g_S, one tuple of n components per term.
    continuous : tuple of tuple of bool
        ``continuous[T][a]``: g_T vanishes on s_j = 0 for j = ``terms[T][a]``.
    switch_degrees, term_degrees : tuple of (int, int)
        (degree in q and q', degree in the forcing terms) of each s_j and each g_S.
    forcing_ratio : sympy.Rational
        Largest r of the forcing terms cos/sin(r w t + phi) (0 without forcing).
    """

    eom: EquationsOfMotion
    switches: tuple
    terms: tuple
    coefficients: tuple
    continuous: tuple
    switch_degrees: tuple
    term_degrees: tuple
    forcing_ratio: object


def _forcing_atoms(expr, t):
    return {a for a in expr.atoms(sp.sin, sp.cos) if t in a.free_symbols}


def _ratio(atom, t, w):
    arg = sp.expand(atom.args[0])
    return sp.nsimplify(sp.simplify(arg.coeff(t) / w))


def _polynomial_degrees(expr, state, trig, what):
    """(state degree, forcing degree) of ``expr``, a polynomial in ``state`` and the forcing
    atoms ``trig``; NotSwitched otherwise."""
    dummies = [sp.Dummy(f"_f{i}") for i in range(len(trig))]
    g = sp.expand(expr.xreplace(dict(zip(trig, dummies))))
    gens = list(state) + dummies
    if g == 0:
        return 0, 0
    if not g.is_polynomial(*gens):
        raise NotSwitched(f"{what} {expr} is not a polynomial in the state and the forcing terms")
    if any(isinstance(a, sp.Symbol) and a.name == "t" for a in g.free_symbols):
        raise NotSwitched(f"{what} {expr} depends on time other than through periodic forcing terms")
    poly = sp.Poly(g, *gens)
    ns = len(state)
    sd = max(sum(m[:ns]) for m in poly.monoms())
    td = max(sum(m[ns:]) for m in poly.monoms())
    return int(sd), int(td)


class _Switches:
    """The distinct switching functions met so far (u and -u are one switch)."""

    def __init__(self):
        self.exprs, self.steps = [], []

    def step(self, u):
        """H(u) in terms of the step symbols: h_j or 1 - h_j."""
        u = sp.expand(u)
        for s, h in zip(self.exprs, self.steps):
            if sp.expand(u - s) == 0:
                return h
            if sp.expand(u + s) == 0:
                return 1 - h
        self.exprs.append(u)
        self.steps.append(sp.Dummy(f"_h{len(self.steps)}"))
        return self.steps[-1]


def _rewrite(atom, switches):
    """``atom`` (Max, Min, Heaviside, Abs, sign) in terms of unit steps of its switching function."""
    args = atom.args
    for a in args:
        if a.has(*_SWITCHING) or a.has(sp.Piecewise):
            raise NotSwitched(f"{atom} switches on a switched expression (nested switches are not supported)")
    if isinstance(atom, (sp.Max, sp.Min)):
        if len(args) != 2:
            raise NotSwitched(f"{atom} has {len(args)} arguments; write it as nested two-argument Max/Min")
        a, b = args
        h = switches.step(a - b)
        return b + (a - b) * h if isinstance(atom, sp.Max) else a - (a - b) * h
    u = args[0]
    h = switches.step(u)
    if isinstance(atom, sp.Heaviside):
        return h
    if isinstance(atom, sp.Abs):
        return u * (2 * h - 1)
    return 2 * h - 1  # sign


def _continuous_on(g, s, state):
    """True when the polynomial ``g`` vanishes wherever ``s`` = 0 (s linear in some state variable)."""
    if all(sp.expand(c) == 0 for c in g):
        return True
    for z in state:
        ps = sp.Poly(sp.expand(s), z) if z in s.free_symbols else None
        if ps is None or ps.degree() != 1:
            continue
        a, b = ps.all_coeffs()
        if a.free_symbols & set(state) and not sp.simplify(a).is_number:
            continue
        root = -b / a
        return all(sp.simplify(sp.expand(c.subs(z, root))) == 0 for c in g)
    return False


def switched_force(eom: EquationsOfMotion) -> SwitchedForce:
    """The decomposition f = sum_S g_S prod H(s_j) of ``eom.force``.

    Raises
    ------
    NotSwitched
        A term outside the class (nested switches, ``tanh``, non-polynomial pieces or
        switching functions, a Piecewise): the message names it.
    """
    s = eom.symbols
    state = list(s.q) + list(s.qd)
    force = [sp.sympify(fi) for fi in eom.force]
    if any(fi.has(sp.Piecewise) for fi in force):
        raise NotSwitched("Piecewise terms are not supported by the exact projection; write them with Max/Min/Heaviside")
    for fi in force:
        for a in sorted(fi.atoms(sp.Function), key=sp.default_sort_key):
            if isinstance(a, _SWITCHING) or not (a.free_symbols & set(state)):
                continue
            raise NotSwitched(f"{a} is neither a polynomial nor a switch (Max, Min, Heaviside, Abs, sign) of one")
    atoms = set().union(*(fi.atoms(*_SWITCHING) for fi in force))
    if not atoms:
        raise NotSwitched("the force has no switched term (it is polynomial or smooth)")
    switches = _Switches()
    replacement = {a: _rewrite(a, switches) for a in sorted(atoms, key=sp.default_sort_key)}
    steps = switches.steps
    by_subset = {}
    for i, fi in enumerate(force):
        g = sp.expand(fi.xreplace(replacement))
        if g == 0:
            continue
        for monom, coeff in sp.Poly(g, *steps).terms():
            S = tuple(j for j, e in enumerate(monom) if e > 0)
            comps = by_subset.setdefault(S, [sp.S.Zero] * len(force))
            comps[i] = comps[i] + coeff
    by_subset.setdefault((), [sp.S.Zero] * len(force))
    order = sorted(by_subset, key=lambda S: (len(S), S))
    coefficients = tuple(tuple(sp.expand(c) for c in by_subset[S]) for S in order)
    order = [S for S, g in zip(order, coefficients) if S == () or any(c != 0 for c in g)]
    coefficients = tuple(tuple(sp.expand(c) for c in by_subset[S]) for S in order)
    trig = sorted(set().union(*(_forcing_atoms(e, s.t) for e in list(switches.exprs) + force)), key=sp.default_sort_key)
    ratios = [abs(_ratio(a, s.t, s.w)) for a in trig]
    if any(not r.is_Rational for r in ratios):
        raise NotSwitched("a forcing term has a frequency that is not a rational multiple of w")
    sdeg = tuple(_polynomial_degrees(e, state, trig, "switching function") for e in switches.exprs)
    tdeg = tuple(max((_polynomial_degrees(c, state, trig, "switched coefficient") for c in g), default=(0, 0))
                 for g in coefficients)
    continuous = tuple(tuple(_continuous_on(g, switches.exprs[j], state) for j in S)
                       for S, g in zip(order, coefficients))
    return SwitchedForce(eom, tuple(switches.exprs), tuple(order), coefficients, continuous, sdeg, tdeg,
                         max(ratios, default=sp.S.Zero))


# ----------------------------------------------------------------------------- the module text

def _diff(expr, var):
    return sp.expand(sp.diff(expr, var))


def _at_fixed_phase_dw(expr, t, w):
    """d expr / d w with w t held fixed (the derivative harmonic balance needs)."""
    tau = sp.Dummy("_tau")
    return sp.expand(sp.diff(expr.subs(t, tau / w), w).subs(tau, w * t))


def _function_text(name, doc, arrays, prologue):
    """One numpy function: ``arrays`` is a list of (array name, shape text, {index text: Expr})."""
    entries = [(arr, idx, e) for arr, _, table in arrays for idx, e in table.items()]
    repl, reduced = sp.cse([e for _, _, e in entries], symbols=sp.numbered_symbols("_c", real=True),
                           order="canonical")
    lines = [f"def {name}(q, qd, t, w, p):", f'    """{doc}"""'] + prologue
    lines += [f"    {sym.name} = {_PRINTER.doprint(rhs)}" for sym, rhs in repl]
    red = iter(reduced)
    for arr, shape, table in arrays:
        lines.append(f"    {arr} = numpy.zeros({shape})")
        for idx in table:
            lines.append(f"    {arr}[{idx}] = {_PRINTER.doprint(next(red))}")
    lines.append("    return " + ", ".join(a for a, _, _ in arrays))
    return "\n".join(lines) + "\n"


def _mass_text(model, eom):
    """The scalar ``mass_into(_p, _M, _Mp)``: the mass matrix (n, n) and dM/dp (n, n, P)."""
    s = eom.symbols
    n, P = model.n_dof, len(s.params)
    lines = ["def mass_into(_p, _M, _Mp):",
             '    """Scalar kernel: the mass matrix _M (n, n) and dM/dp _Mp (n, n, P) at _p (P,), in place."""']
    lines += [f"    {c} = _p[{i}]" for i, c in enumerate(model.parameter_names)]
    for i in range(n):
        for j in range(n):
            lines.append(f"    _M[{i}, {j}] = {_PRINTER.doprint(eom.mass[i, j])}")
            for k, ps in enumerate(s.params):
                lines.append(f"    _Mp[{i}, {j}, {k}] = {_PRINTER.doprint(sp.diff(eom.mass[i, j], ps))}")
    return "\n".join(lines) + "\n"


def _kernel_text(model, tables, sizes):
    """The scalar kernel ``switched_into``: every entry of every table written in place
    (zeros included), plain Python on floats (numba compiles it as it is)."""
    m, n, T, P = sizes
    shapes = {"s": (m,), "sq": (m, n), "sv": (m, n), "sw": (m,), "sp": (m, P), "g": (T, n), "gq": (T, n, n),
              "gv": (T, n, n), "gw": (T, n), "gp": (T, n, P)}
    import itertools

    entries = []
    for arr, table in tables:
        for idx in itertools.product(*(range(d) for d in shapes[arr])):
            key = ", ".join(str(i) for i in idx)
            entries.append((arr, key, table.get(key, sp.S.Zero)))
    nonzero = [(a, k, e) for a, k, e in entries if e != 0]
    repl, reduced = sp.cse([e for _, _, e in nonzero], symbols=sp.numbered_symbols("_c", real=True), order="canonical")
    lines = ["def switched_into(_q, _qd, t, w, _p, _s, _sq, _sv, _sw, _sp, _g, _gq, _gv, _gw, _gp):",
             '    """Scalar kernel: _q, _qd (n,) and _p (P,) float arrays, t (s) and w (rad/s) floats;',
             "    writes s (m,), ds/dq (m, n), ds/dq' (m, n), ds/dw at fixed w t (m,), ds/dp (m, P),",
             "    g (T, n), dg/dq (T, n, n), dg/dq' (T, n, n), dg/dw at fixed w t (T, n) and dg/dp",
             '    (T, n, P) in place, into _s, _sq, _sv, _sw, _sp, _g, _gq, _gv, _gw, _gp."""']
    lines += [f"    {c} = _q[{i}]" for i, c in enumerate(model.coordinates)]
    lines += [f"    {c} = _qd[{i}]" for i, c in enumerate(model.velocities)]
    lines += [f"    {c} = _p[{i}]" for i, c in enumerate(model.parameter_names)]
    lines += [f"    {sym.name} = {_PRINTER.doprint(rhs)}" for sym, rhs in repl]
    red = iter(reduced)
    value = {(a, k): _PRINTER.doprint(next(red)) for a, k, e in nonzero}
    lines += [f"    _{a}[{k}] = {value.get((a, k), '0.0')}" for a, k, _ in entries]
    return "\n".join(lines) + "\n"


_INPUTS = '''
def _inputs(q, qd, t, w, p):
    """Arrays of broadcast shape; p (P,) or (P, *B)."""
    q = numpy.asarray(q, dtype=float)
    qd = numpy.asarray(qd, dtype=float)
    t = numpy.asarray(t, dtype=float)
    w = numpy.asarray(w, dtype=float)
    p = numpy.asarray(p, dtype=float)
    if q.ndim == 0 or q.shape[0] != N_DOF or qd.shape[:1] != (N_DOF,):
        raise ValueError(f"q and qd must have shape ({N_DOF}, *batch), got {q.shape} and {qd.shape}")
    if p.ndim == 0 or p.shape[0] != len(PARAMETERS):
        raise ValueError(f"p must have shape ({len(PARAMETERS)}, *batch) in the order {PARAMETERS}, got {p.shape}")
    shape = numpy.broadcast_shapes(q.shape[1:], qd.shape[1:], t.shape, w.shape, p.shape[1:])
    return q, qd, t, w, p, shape
'''


def _tuple(values):
    values = list(values)
    return "(" + ", ".join(repr(v) for v in values) + ("," if len(values) == 1 else "") + ")"


def _unpack(names, source):
    names = list(names)
    return [f"    {', '.join(names)}{',' if len(names) == 1 else ''} = {source}"] if names else []


def piecewise_module_source(model, eom: EquationsOfMotion | None = None, regenerate: str | None = None) -> str:
    """Text of the switched-force module of ``model`` (NotSwitched when it has none).

    Functions, each taking q, qd (n, *B), t (s), w (rad/s), p (P,) or (P, *B):
    ``switches`` s (m, *B); ``switch_gradients`` (ds/dq (m, n, *B), ds/dq' (m, n, *B),
    ds/dw at fixed w t (m, *B), ds/dp (m, P, *B)); ``terms`` g (T, n, *B);
    ``term_tangents`` (dg/dq, dg/dq'), each (T, n, n, *B); ``term_dw`` (T, n, *B) at fixed
    w t; ``term_params`` (T, n, P, *B).
    """
    eom = eom or derive_equations(model)
    try:
        sw = switched_force(eom)
    except NotSwitched as exc:  # fallback: the reason is the module's REASON, the method choice reports it
        return _not_switched_source(model, str(exc), regenerate)
    s = eom.symbols
    n, P, m, T = model.n_dof, len(s.params), len(sw.switches), len(sw.terms)
    q, qd = list(s.q), list(s.qd)
    sh = "_shape"
    S_tab = {f"{j}": e for j, e in enumerate(sw.switches)}
    Sq = {f"{j}, {i}": _diff(e, q[i]) for j, e in enumerate(sw.switches) for i in range(n)}
    Sv = {f"{j}, {i}": _diff(e, qd[i]) for j, e in enumerate(sw.switches) for i in range(n)}
    Sw = {f"{j}": _at_fixed_phase_dw(e, s.t, s.w) for j, e in enumerate(sw.switches)}
    Sp = {f"{j}, {k}": _diff(e, ps) for j, e in enumerate(sw.switches) for k, ps in enumerate(s.params)}
    G = {f"{a}, {i}": c for a, g in enumerate(sw.coefficients) for i, c in enumerate(g)}
    Gq = {f"{a}, {i}, {j}": _diff(c, q[j]) for a, g in enumerate(sw.coefficients) for i, c in enumerate(g)
          for j in range(n)}
    Gv = {f"{a}, {i}, {j}": _diff(c, qd[j]) for a, g in enumerate(sw.coefficients) for i, c in enumerate(g)
          for j in range(n)}
    Gw = {f"{a}, {i}": _at_fixed_phase_dw(c, s.t, s.w) for a, g in enumerate(sw.coefficients) for i, c in enumerate(g)}
    Gp = {f"{a}, {i}, {k}": _diff(c, ps) for a, g in enumerate(sw.coefficients) for i, c in enumerate(g)
          for k, ps in enumerate(s.params)}

    def nz(table):
        return {k: v for k, v in table.items() if v != 0}

    prologue = ["    q, qd, t, w, p, _shape = _inputs(q, qd, t, w, p)"]
    prologue += _unpack(model.coordinates, "q") + _unpack(model.velocities, "qd")
    prologue += _unpack(model.parameter_names, "p")
    funcs = [
        _function_text("switches", "Switching functions s_j, shape (m, *B).", [("_s", f"({m},) + {sh}", nz(S_tab))],
                       prologue),
        _function_text("switch_gradients", "(ds/dq (m, n, *B), ds/dq' (m, n, *B), ds/dw at fixed w t (m, *B), "
                       "ds/dp (m, P, *B)).", [("_sq", f"({m}, {n}) + {sh}", nz(Sq)), ("_sv", f"({m}, {n}) + {sh}", nz(Sv)),
                                             ("_sw", f"({m},) + {sh}", nz(Sw)), ("_sp", f"({m}, {P}) + {sh}", nz(Sp))],
                       prologue),
        _function_text("terms", "Coefficients g_S of the step products, shape (T, n, *B).",
                       [("_g", f"({T}, {n}) + {sh}", nz(G))], prologue),
        _function_text("term_tangents", "(dg/dq, dg/dq'), each of shape (T, n, n, *B).",
                       [("_gq", f"({T}, {n}, {n}) + {sh}", nz(Gq)), ("_gv", f"({T}, {n}, {n}) + {sh}", nz(Gv))], prologue),
        _function_text("term_dw", "dg/dw at fixed w t, shape (T, n, *B).", [("_gw", f"({T}, {n}) + {sh}", nz(Gw))],
                       prologue),
        _function_text("term_params", "dg/dp, shape (T, n, P, *B).", [("_gp", f"({T}, {n}, {P}) + {sh}", nz(Gp))],
                       prologue),
        _mass_text(model, eom),
        _kernel_text(model, [("s", S_tab), ("sq", Sq), ("sv", Sv), ("sw", Sw), ("sp", Sp), ("g", G), ("gq", Gq),
                              ("gv", Gv), ("gw", Gw), ("gp", Gp)], (m, n, T, P)),
    ]
    consts = {
        "MODEL": repr(model.name), "SWITCHED": "True", "REASON": repr("the force is a switched polynomial"),
        "FINGERPRINT": repr(model.fingerprint), "KIND": repr(PIECEWISE_KIND),
        "COORDINATES": _tuple(model.coordinates), "PARAMETERS": _tuple(model.parameter_names),
        "N_DOF": str(n), "SYMPY_VERSION": repr(sp.__version__), "GENERATOR_VERSION": str(GENERATOR_VERSION),
        "PIECEWISE_FORMAT": str(PIECEWISE_FORMAT), "SWITCHES": _tuple(str(e) for e in sw.switches), "TERMS": _tuple(tuple(S) for S in sw.terms),
        "CONTINUOUS": _tuple(tuple(c) for c in sw.continuous),
        "SWITCH_DEGREES": _tuple(sw.switch_degrees), "TERM_DEGREES": _tuple(sw.term_degrees),
        "FORCING_RATIO": repr((int(sp.fraction(sw.forcing_ratio)[0]), int(sp.fraction(sw.forcing_ratio)[1]))),
    }
    terms_doc = "\n".join(f"    g_{S}: {tuple(str(c) for c in g)}" for S, g in zip(sw.terms, sw.coefficients))
    how = f" Regenerate with ``{regenerate}``." if regenerate else ""
    doc = f'''"""Switched force of model {model.name!r}: f = sum_S g_S prod_(j in S) H(s_j).

Generated by qvsym.codegen.switched; do not edit.{how}

Switching functions s_j:
{chr(10).join(f"    s_{j} = {e}" for j, e in enumerate(sw.switches))}
Coefficients of the step products:
{terms_doc}

FORCING_RATIO (a, b): the forcing terms are cos/sin(r w t + phi) with r <= a/b.
SWITCH_DEGREES, TERM_DEGREES: (degree in q and q', degree in the forcing terms).
CONTINUOUS[T][a]: g_T vanishes on s_j = 0, j = TERMS[T][a] (no jump there).
"""'''
    public = ["switches", "switch_gradients", "terms", "term_tangents", "term_dw", "term_params", "mass_into",
              "switched_into"]
    parts = [doc, "", "\n".join(f"{k} = {v}" for k, v in consts.items()), "",
             "__all__ = [" + ", ".join(repr(x) for x in public) + "]", "", "import numpy", "",
             _INPUTS.strip("\n"), "", "", "\n\n".join(funcs)]
    return seal("\n".join(parts).rstrip("\n") + "\n")


def _not_switched_source(model, reason, regenerate):
    """The module of a model outside the switched class: it records why (so the method
    choice needs no SymPy the next time) and has no functions."""
    how = f" Regenerate with ``{regenerate}``." if regenerate else ""
    consts = {"MODEL": repr(model.name), "SWITCHED": "False", "REASON": repr(reason),
              "FINGERPRINT": repr(model.fingerprint), "KIND": repr(PIECEWISE_KIND),
              "COORDINATES": _tuple(model.coordinates), "PARAMETERS": _tuple(model.parameter_names),
              "N_DOF": str(model.n_dof), "SYMPY_VERSION": repr(sp.__version__),
              "GENERATOR_VERSION": str(GENERATOR_VERSION), "PIECEWISE_FORMAT": str(PIECEWISE_FORMAT)}
    doc = (f'"""Model {model.name!r} has no exact piecewise projection: {reason}.\n\n'
           f'Generated by qvsym.codegen.switched; do not edit.{how}\n"""')
    parts = [doc, "", "\n".join(f"{k} = {v}" for k, v in consts.items()), "", "__all__ = []"]
    return seal("\n".join(parts) + "\n")
