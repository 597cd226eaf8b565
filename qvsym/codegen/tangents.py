"""Forward-mode differentiation through the named intermediates of a projection DAG.

The closed-form projection (:mod:`qvsym.codegen.projection`) is a list of named intermediates
``s_k = rhs_k(s_0 .. s_{k-1}, Q, w, p)``. The derivative of its outputs along seed tangents
(``{Q_j: u_j}`` for a direction u, ``{w: 1}``, ``{p_i: 1}``) is taken by one pass over the
list in order: each intermediate on a path from a seed to an output gets its tangent, itself
named, and the outputs' tangents refer to those names. Sums, products and integer powers are
differentiated by their rules in one walk (no ``sympy.diff`` per symbol, no expansion);
any other node (cos of a phase, Max) by ``sympy.diff``. A subexpression shared by many
intermediates is differentiated once per pass (memo): the tangent of a symbol never changes
once set, because an intermediate refers only to earlier ones.
"""

from __future__ import annotations

import sympy as sp
from sympy.core.mul import _unevaluated_Mul

__all__ = ["Tangents", "forward_tangent"]


def forward_tangent(expr, tangent, memo=None):
    """sum_u d expr / d u * tangent[u] over the symbols u that have a tangent.

    ``tangent``: {Symbol: Expr}; ``memo``: an optional dict shared by calls with the same
    ``tangent`` (it grows as they go)."""
    if expr.is_Symbol:
        return tangent.get(expr, sp.S.Zero)
    if expr.is_Number:
        return sp.S.Zero
    if memo is None:
        memo = {}
    got = memo.get(expr)
    if got is not None:
        return got
    if not any(u in tangent for u in expr.free_symbols):
        d = sp.S.Zero
    elif expr.is_Add:
        d = sp.Add(*[forward_tangent(a, tangent, memo) for a in expr.args])
    elif expr.is_Mul:
        args = expr.args
        terms = []
        for i, a in enumerate(args):
            da = forward_tangent(a, tangent, memo)
            if da is not sp.S.Zero:
                terms.append(_product(args[:i] + args[i + 1:], da))
        d = sp.Add(*terms)
    elif expr.is_Pow and expr.exp.is_Integer:
        db = forward_tangent(expr.base, tangent, memo)
        d = sp.S.Zero if db is sp.S.Zero else _product((expr.exp, expr.base ** (expr.exp - 1)), db)
    else:
        d = sp.Add(*[sp.diff(expr, u) * tangent[u] for u in sorted(expr.free_symbols, key=sp.default_sort_key)
                     if u in tangent])
    memo[expr] = d
    return d


def _product(factors, d):
    """``Mul(*factors, d)`` for the factors of a canonical product (distinct bases, at most a
    number first) and a tangent ``d``. When ``d`` is a number or a symbol none of the factors
    is a power of (a tangent symbol is new, so nearly always), the canonical product is the
    factors and ``d`` sorted, which is built directly (``_unevaluated_Mul`` sorts exactly as
    ``Mul`` does); otherwise, or when the result would be a number times a sum (which ``Mul``
    distributes), ``Mul`` builds it."""
    if (d.is_Number and not any(f.is_Pow and f.base.is_Number for f in factors)) or \
            (d.is_Symbol and all((f.base if f.is_Pow else f) != d for f in factors)):
        out = _unevaluated_Mul(*factors, d)
        args = out.args
        if out.is_Mul and not (len(args) == 2 and args[0].is_Number and args[1].is_Add) and \
                not (args[0].is_Number and (args[0] is sp.S.Zero or args[0] is sp.S.One)):
            return out
    return sp.Mul(*factors, d)


class Tangents:
    """Forward-mode tangents through a list of intermediates ``assignments`` [(Symbol, Expr)].

    ``define(expr)`` names a new tangent intermediate and returns its symbol (or ``expr``
    itself when it is too small to name); by default they are named ``<prefix><k>`` and
    collected in ``new`` in dependency order."""

    def __init__(self, assignments, prefix="_e", define=None):
        self.assignments = list(assignments)
        self.definition = dict(self.assignments)
        self.new = []
        self.counter = 0
        self.prefix = prefix
        self._define = define or self._name
        self._free = {sym: rhs.free_symbols for sym, rhs in self.assignments}
        self._base = None   # {intermediate: the base symbols it depends on}, built on first use
        self._output_free = {}

    def _name(self, expr):
        if expr.is_Atom:
            return expr
        sym = sp.Symbol(f"{self.prefix}{self.counter}", real=True)
        self.counter += 1
        self.new.append((sym, expr))
        return sym

    def _base_symbols(self):
        if self._base is None:
            base = {}
            for sym, _ in self.assignments:
                deps = set()
                for u in self._free[sym]:
                    got = base.get(u)
                    if got is None:
                        deps.add(u)
                    else:
                        deps |= got
                base[sym] = frozenset(deps)
            self._base = base
        return self._base

    def _free_of(self, expr):
        got = self._output_free.get(expr)
        if got is None:
            got = self._output_free[expr] = expr.free_symbols
        return got

    def _needed(self, outputs, seeds):
        """Intermediates on a path from a seed to an output (the only ones with a tangent)."""
        base = self._base_symbols()
        seeds = set(seeds)
        depends = {sym: not deps.isdisjoint(seeds) for sym, deps in base.items()}
        wanted, stack = set(), [u for e in outputs for u in self._free_of(e) if depends.get(u)]
        while stack:
            s = stack.pop()
            if s in wanted:
                continue
            wanted.add(s)
            stack += [u for u in self._free[s] if depends.get(u)]
        return wanted

    def derivative(self, outputs, seeds):
        """Tangents of ``outputs`` (list of Expr) for seed tangents ``seeds`` {base symbol: tangent}."""
        wanted = self._needed(outputs, seeds)
        tangent, memo = dict(seeds), {}
        for sym, rhs in self.assignments:
            if sym not in wanted:
                continue
            d = forward_tangent(rhs, tangent, memo)
            if d != 0:
                tangent[sym] = self._define(d)
        return [forward_tangent(expr, tangent, memo) for expr in outputs]
