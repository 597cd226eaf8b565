"""Typeset derivations for notebooks and reports: readable symbol names and factored forms.

SymPy prints the velocity ``zs_dot`` as ``zs_{dot}`` and the harmonic unknown ``x__c1`` as
``x^{c1}`` (a power, to the eye). :func:`latex_names` maps every symbol of a model's
equations and of its harmonic unknowns to the textbook form (``\\dot{z}_{s}``,
``x_{c1}``); pass it to ``sympy.latex(expr, symbol_names=...)``. :func:`lagrange_equations`
gives Lagrange's equations of the model as LaTeX, term by term, and :func:`equations_latex`
the resulting equations of motion, with relative coordinates such as ``zs - zu`` factored.

SymPy is imported lazily: this module is used only where derivations are shown.
"""

from __future__ import annotations

import re

__all__ = ["latex_names", "coordinate_latex", "lagrange_equations", "equations_latex"]

_GREEK = {"th": r"\theta", "theta": r"\theta", "phi": r"\phi", "psi": r"\psi", "alpha": r"\alpha"}


def coordinate_latex(name: str) -> str:
    """``zs`` -> ``z_{s}``, ``x`` -> ``x``, ``th`` -> ``\\theta``, ``z_f`` -> ``z_{f}``."""
    if name in _GREEK:
        return _GREEK[name]
    m = re.match(r"^([A-Za-z])_?([A-Za-z0-9]+)$", name)
    return f"{m.group(1)}_{{{m.group(2)}}}" if m and len(name) > 1 else name


def _accent(accent, base):
    """``\\dot{z}_{s}``: the accent on the letter, not on the subscript."""
    letter, sep, rest = base.partition("_")
    return rf"\{accent}{{{letter}}}{sep}{rest}"


def _tidy(expr):
    """Each term with its common numeric factors pulled out: ks (2 zs - 2 zu) / 2 -> ks (zs - zu)."""
    import sympy as sp

    return sp.Add(*[sp.factor_terms(a) for a in sp.Add.make_args(expr)])


def latex_names(model, unknowns=()) -> dict:
    """Symbol -> LaTeX for the coordinates, velocities (``\\dot``), accelerations (``\\ddot``)
    of ``model`` and the harmonic unknowns ``<q>__0``, ``<q>__c<k>``, ``<q>__s<k>`` given in
    ``unknowns`` (written ``q_{0}``, ``q_{c k}``, ``q_{s k}``, subscripts, never powers)."""
    import sympy as sp

    out = {}
    for q in model.coordinates:
        base = coordinate_latex(q)
        out[sp.Symbol(q, real=True)] = base
        out[sp.Symbol(f"{q}_dot", real=True)] = _accent("dot", base)
        out[sp.Symbol(f"{q}_ddot", real=True)] = _accent("ddot", base)
    for u in unknowns:
        q, _, part = u.name.partition("__")
        base = coordinate_latex(q)
        sub = part if part == "0" else f"{part[0]}{part[1:]}"
        if "_{" in base:   # z_{s} -> z_{s,c1}
            out[u] = base[:-1] + f",{sub}}}"
        else:
            out[u] = f"{base}_{{{sub}}}"
    return out


def lagrange_equations(model) -> list:
    """Lagrange's equations of ``model`` as LaTeX strings, one per coordinate q_i:
    d/dt dT/dq_i' - dT/dq_i + dV/dq_i + dD/dq_i' = Q_i, each term evaluated as the model
    declares it (relative coordinates such as z_s - z_u stay factored)."""
    import sympy as sp

    from qvsym.model.parse import check_model

    names = latex_names(model)
    parsed = check_model(model)
    s = parsed.symbols
    lines = []
    for i, q in enumerate(model.coordinates):
        qi, vi = s.q[i], s.qd[i]
        dTdv = sp.diff(parsed.kinetic, vi)
        ddt = sum(sp.diff(dTdv, v) * a for v, a in zip(s.qd, s.qdd))
        b = coordinate_latex(q)
        terms = [_tidy(t) for t in (ddt, -sp.diff(parsed.kinetic, qi), sp.diff(parsed.potential, qi),
                                     sp.diff(parsed.dissipation, vi))]
        lhs = " + ".join(f"\\left({sp.latex(t, symbol_names=names)}\\right)" for t in terms if t != 0)
        lines.append(rf"\frac{{d}}{{dt}}\frac{{\partial T}}{{\partial {_accent('dot', b)}}} - \frac{{\partial T}}{{\partial {b}}}"
                     rf" + \frac{{\partial V}}{{\partial {b}}} + \frac{{\partial D}}{{\partial {_accent('dot', b)}}}"
                     rf" = Q_{{{b}}}"
                     rf":\quad {lhs} = {sp.latex(parsed.forces[i], symbol_names=names)}")
    return lines


def equations_latex(eom) -> list:
    """The equations of motion M q'' + f = 0 of ``eom`` (:func:`qvsym.model.eom.derive_equations`)
    as LaTeX, one per coordinate, f as derived (not expanded: relative coordinates stay factored)."""
    import sympy as sp

    names = latex_names(eom.model)
    qdd = sp.Matrix(eom.symbols.qdd)
    lhs = eom.mass * qdd + eom.force
    return [f"{sp.latex(_tidy(e), symbol_names=names)} = 0" for e in lhs]
