"""A direct printer of the arithmetic of generated modules (second-order modules).

SymPy's printers spend most of their time ordering terms and dispatching per node; the
generated expressions are sums, products and integer powers of symbols and rational
numbers, which this printer writes in one recursive walk, in the order SymPy stores the
arguments (``Basic.compare``, independent of the hash seed), so the text is deterministic.
Any other node (cos of a phase, Max, sqrt, pi, ...) is written by the NumPy printer of
:mod:`qvsym.codegen.emitter` and parenthesised. The numbers are those of the expression: the
only differences to SymPy's text are the order of terms and ``x**(-k)`` written ``1/x**k``
inside products, as SymPy does.
"""

from __future__ import annotations

import keyword

import sympy as sp

__all__ = ["plain_code"]

# precedences: a sum (or a negated term) < a product < a power < an atom
_ADD, _MUL, _POW, _ATOM = 1, 2, 3, 4


def _number(x):
    """(text, precedence) of a SymPy number; None if it is not a finite rational or float."""
    if x.is_Integer:
        v = int(x)
        return str(v), (_ATOM if v >= 0 else _ADD)
    if x.is_Rational:
        return f"({x.p}/{x.q})", (_ATOM if x.p > 0 else _ADD)
    if x.is_Float:
        v = float(x)
        if v == v and abs(v) != float("inf"):
            return repr(v), (_ATOM if v >= 0 else _ADD)
    return None


def _wrap(text, prec, least):
    return f"({text})" if prec < least else text


def _mul(coeff, factors, fallback):
    """(text, precedence) of coeff * prod(factors): coeff a finite SymPy number, factors not
    numbers; factors with a negative integer exponent go into a denominator."""
    if _number(coeff) is None:  # an infinite or complex coefficient: SymPy's printer writes it
        return f"({fallback(sp.Mul(coeff, *factors))})", _ATOM
    num, den = [], []
    for f in factors:
        if f.is_Pow and f.exp.is_Integer and f.exp.is_negative:
            den.append(f.base if f.exp == -1 else f.base ** (-f.exp))
        else:
            num.append(f)
    negative = coeff.is_negative
    c = -coeff if negative else coeff
    parts = [_print(f, fallback) for f in num]
    if c != 1:
        parts.insert(0, _number(c))
    if len(parts) == 1 and not den:
        text, prec = parts[0]
    else:
        text, prec = "*".join(_wrap(t, p, _MUL) for t, p in parts) or "1", _MUL
    if den:
        dparts = [_print(f, fallback) for f in den]
        if len(dparts) == 1:
            d = _wrap(*dparts[0], _POW)
        else:
            d = "(" + "*".join(_wrap(t, p, _MUL) for t, p in dparts) + ")"
        text, prec = f"{_wrap(text, prec, _MUL)}/{d}", _MUL
    return ("-" + _wrap(text, prec, _MUL), _ADD) if negative else (text, prec)


def _split(expr):
    """(coefficient, factors) of a product, a power or an atom."""
    if expr.is_Mul:
        args = expr.args
        if args[0].is_Number:
            return args[0], args[1:]
        return sp.S.One, args
    return sp.S.One, (expr,)


def _print(expr, fallback):
    """(text, precedence) of ``expr``."""
    if expr.is_Symbol:
        name = expr.name
        if name.isidentifier() and not keyword.iskeyword(name):
            return name, _ATOM
    elif expr.is_Number:
        got = _number(expr)
        if got is not None:
            return got
    elif expr.is_Add:
        out = []
        for i, term in enumerate(expr.args):
            coeff, factors = _split(term)
            if term.is_Number:
                text, _ = _number(term) or (f"({fallback(term)})", _ATOM)
                negative = term.is_negative
                if negative and i:
                    text, _ = _number(-term) or (f"({fallback(-term)})", _ATOM)
            else:
                negative = coeff.is_negative
                text, _ = _mul(-coeff if negative and i else coeff, factors, fallback)
            out.append(text if i == 0 else (" - " if negative else " + ") + text)
        return "".join(out), _ADD
    elif expr.is_Mul:
        return _mul(*_split(expr), fallback)
    elif expr.is_Pow and expr.exp.is_Integer:
        if expr.exp.is_negative:
            return _mul(sp.S.One, (expr,), fallback)
        base, prec = _print(expr.base, fallback)
        return f"{_wrap(base, prec, _ATOM if prec == _POW else _POW)}**{int(expr.exp)}", _POW
    return f"({fallback(expr)})", _ATOM


def plain_code(expr, fallback) -> str:
    """Python/numpy source of ``expr``; ``fallback(expr) -> str`` prints the nodes this printer
    does not know (SymPy's NumPy printer)."""
    return _print(expr, fallback)[0]
