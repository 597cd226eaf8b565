"""Common-subexpression elimination of the second-order modules: SymPy's algorithm with a
cheaper sign rule.

``sympy.cse`` first looks for optimisation opportunities (``opt_cse``: a sum or product that
is better written as minus its negative, so that ``x`` and ``-x`` share one name, and the
common argument subsets of sums and products), then eliminates repeated subtrees
(``tree_cse``). Deciding the sign of a sum with as many negative as positive terms costs
SymPy two sort keys of the sum and of its negative, which is most of its time on the large
sums of a second-order module. Here that tie is broken by the sign of the term whose
coefficient-free part comes first in ``Basic.compare`` order: exactly one of a sum and its
negative is rewritten, the choice is independent of the hash seed, and the rest is SymPy's
own (``match_common_args``, ``tree_cse``). On the presets' companions it is 1.5 to 2 times
faster than ``sympy.cse`` and leaves the same or fewer operations.
"""

from __future__ import annotations

from functools import cmp_to_key

import sympy as sp
from sympy.core.containers import OrderedSet
from sympy.simplify.cse_main import Unevaluated, match_common_args, tree_cse

__all__ = ["common_subexpressions"]

_ORDER = cmp_to_key(sp.Basic.compare)


def _negate_sum(expr) -> bool:
    """True when the sum ``expr`` is to be written as -(-expr): more negative terms than
    positive ones, or as many and the first term (by its coefficient-free part) negative."""
    negative = sum(1 for a in expr.args if a.could_extract_minus_sign())
    positive = len(expr.args) - negative
    if negative != positive:
        return negative > positive
    coeff, _ = min((a.as_coeff_Mul() for a in expr.args), key=lambda cm: _ORDER(cm[1]))
    return coeff.is_extended_negative is True


def _optimizations(exprs):
    """The substitutions ``opt_cse`` would find, with the sign rule of :func:`_negate_sum`."""
    subs, adds, muls, seen = {}, OrderedSet(), OrderedSet(), set()

    def visit(expr):
        if expr.is_Atom or expr in seen:
            return
        seen.add(expr)
        for arg in expr.args:
            visit(arg)
        if (expr.is_Add and _negate_sum(expr)) or (expr.is_Mul and expr.could_extract_minus_sign()):
            negated = sp.Add(*[-a for a in expr.args]) if expr.is_Add else -expr
            if not negated.is_Atom:
                subs[expr] = Unevaluated(sp.Mul, (sp.S.NegativeOne, negated))
                seen.add(negated)
                expr = negated
        if expr.is_Mul and len(expr.args) > 1:
            muls.add(expr)
        elif expr.is_Add and len(expr.args) > 1:
            adds.add(expr)
        elif expr.is_Pow and expr.exp.could_extract_minus_sign():
            subs[expr] = Unevaluated(sp.Pow, (sp.Pow(expr.base, -expr.exp), -1))

    for e in exprs:
        visit(e)
    match_common_args(sp.Add, adds, subs)
    match_common_args(sp.Mul, muls, subs)
    return subs


def common_subexpressions(exprs, symbols):
    """(replacements [(Symbol, Expr)], reduced expressions) of ``exprs`` (commutative SymPy
    expressions), like ``sympy.cse(exprs, symbols, order="none")``."""
    exprs = [sp.sympify(e) for e in exprs]
    return tree_cse(exprs, iter(symbols), _optimizations(exprs), "none")
