"""The source emitter of generated modules: SymPy expressions to numpy source text.

:class:`Emitter` runs one joint common-subexpression elimination over all outputs of a module
and emits, for each function, only the lines its outputs need, in dependency order;
:func:`function_source` writes one function that fills result arrays from expressions;
:func:`header_fields` the constants every module header carries. Symbols are visited in a
fixed order (:func:`sym_key`), so the text is byte-identical whatever PYTHONHASHSEED is.
"""

from __future__ import annotations

import re

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from qvsym.codegen.cse import common_subexpressions
from qvsym.codegen.naming import GENERATOR_VERSION
from qvsym.codegen.plain_printer import plain_code

__all__ = ["Emitter", "dag_emitter", "code", "stored_order_code", "sym_key", "tuple_text", "unpack_lines",
           "header_fields", "constants_block", "function_source"]


class _SourcePrinter(NumPyPrinter):
    """NumPy printing with ``Max``/``Min`` written one way whatever the SymPy version.

    SymPy 1.14 prints ``functools.reduce(numpy.maximum, [a, b])``; 1.12 and 1.13 print
    ``numpy.amax((a, b), axis=0)``, which fails when a scalar meets an array. The generated text
    (and its byte-identical regeneration) must not depend on the installed SymPy.
    """

    def _reduce(self, ufunc, expr):
        args = ", ".join(self._print(a) for a in expr.args)
        return f"functools.reduce({self._module_format('numpy.' + ufunc)}, [{args}])"

    def _print_Max(self, expr):
        return self._reduce("maximum", expr)

    def _print_Min(self, expr):
        return self._reduce("minimum", expr)


_PRINTER = _SourcePrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
# Terms in the order SymPy stores them (``Basic.compare``, independent of the hash seed) instead
# of sorted for reading; the nodes the plain printer does not know (qvsym.codegen.plain_printer).
_PRINTER_STORED = _SourcePrinter({"fully_qualified_modules": True, "allow_unknown_functions": False, "order": "none"})


def stored_order_code(expr) -> str:
    """Source of ``expr`` by the plain printer (terms in stored order; several times faster)."""
    return plain_code(expr, _PRINTER_STORED.doprint)


_NUM = re.compile(r"^(_[a-z])(\d+)$")


def sym_key(sym):
    m = _NUM.match(sym.name)
    return (0, m.group(1), int(m.group(2))) if m else (1, sym.name, 0)


def code(expr) -> str:
    return _PRINTER.doprint(expr)


class Emitter:
    """Joint CSE over all outputs, then per-function dependency-ordered emission.

    ``order``: "canonical" (the first-order modules) sorts the arguments of sums and products
    in CSE and prints terms sorted by SymPy's printer; "none" (the second-order modules) keeps
    them in SymPy's stored order, which is also independent of the hash seed, eliminates with
    :func:`qvsym.codegen.cse.common_subexpressions` and prints with :func:`stored_order_code`:
    much faster on large modules."""

    def __init__(self, assignments, outputs, order="canonical"):
        self.code = code if order == "canonical" else stored_order_code
        exprs = [rhs for _, rhs in assignments] + list(outputs)
        symbols = sp.numbered_symbols("_c", real=True)
        if order == "canonical":
            repl, reduced = sp.cse(exprs, symbols=symbols, order=order)
        else:
            repl, reduced = common_subexpressions(exprs, symbols)
        definitions = dict(repl)
        for (sym, _), rhs in zip(assignments, reduced[: len(assignments)]):
            definitions[sym] = rhs
        outputs = reduced[len(assignments):]
        # Intermediates that CSE reduced to a bare symbol (or a number) are aliases: inline them.
        alias = {s: r for s, r in definitions.items() if r.is_Symbol or r.is_Number}
        while alias:
            resolved = {s: r.xreplace(alias) for s, r in alias.items()}
            if resolved == alias:
                break
            alias = resolved
        if alias:
            definitions = {s: r.xreplace(alias) for s, r in definitions.items() if s not in alias}
            outputs = [e.xreplace(alias) for e in outputs]
        self.definitions = definitions
        self.outputs = outputs
        self._deps = {}

    def deps(self, sym):
        d = self._deps.get(sym)
        if d is None:
            d = sorted((u for u in self.definitions[sym].free_symbols if u in self.definitions), key=sym_key)
            self._deps[sym] = d
        return d

    def lines_for(self, exprs, indent="    "):
        """Assignment lines defining every intermediate that ``exprs`` need, in order."""
        done, order = set(), []
        roots = sorted({u for e in exprs for u in e.free_symbols if u in self.definitions}, key=sym_key)
        for root in roots:
            if root in done:
                continue
            stack = [(root, iter(self.deps(root)))]
            while stack:
                node, children = stack[-1]
                for child in children:
                    if child not in done:
                        stack.append((child, iter(self.deps(child))))
                        break
                else:
                    stack.pop()
                    if node not in done:
                        done.add(node)
                        order.append(node)
        return [f"{indent}{s.name} = {self.code(self.definitions[s])}" for s in order]


def dag_emitter(assignments, outputs, order="canonical"):
    """An emitter whose CSE runs over the outputs only: the intermediates of the projection
    DAG are already named and shared, and a joint CSE over them would take 10 times longer
    for a few per cent fewer operations. (No intermediate is a bare symbol, so there are no
    aliases to inline.)"""
    em = Emitter([], outputs, order)
    em.definitions.update(assignments)
    return em


def tuple_text(names):
    names = list(names)
    return "(" + ", ".join(repr(n) for n in names) + ("," if len(names) == 1 else "") + ")"


def unpack_lines(names, source):
    names = list(names)
    if not names:
        return []
    return [f"    {', '.join(names)}{',' if len(names) == 1 else ''} = {source}"]


def header_fields(model, eom, kind, extra):
    eqs = "\n".join(f"    {e.lhs} = 0" for e in eom.equations)
    return eqs, {
        "MODEL": repr(model.name),
        "FINGERPRINT": repr(model.fingerprint),
        "KIND": repr(kind),
        **extra,
        "COORDINATES": tuple_text(model.coordinates),
        "PARAMETERS": tuple_text(model.parameter_names),
        "N_DOF": str(model.n_dof),
        "SYMPY_VERSION": repr(sp.__version__),
        "GENERATOR_VERSION": str(GENERATOR_VERSION),
    }


def constants_block(consts):
    return "\n".join(f"{k} = {v}" for k, v in consts.items())


def function_source(name, signature, doc, prologue, emitter, blocks):
    """Source of one function. ``blocks``: list of (array name, shape text, fill, entries)
    with entries a list of (index text, Expr); fill is 'empty' or 'zeros'."""
    exprs = [e for _, _, _, entries in blocks for _, e in entries]
    lines = [f"def {name}({signature}):", f'    """{doc}"""'] + prologue
    lines += emitter.lines_for(exprs)
    for arr, shape, fill, entries in blocks:
        lines.append(f"    {arr} = numpy.{fill}({shape})")
        for idx, e in entries:
            lines.append(f"    {arr}[{idx}] = {emitter.code(e)}")
    rets = ", ".join(b[0] for b in blocks)
    lines.append(f"    return {rets}")
    return "\n".join(lines) + "\n"
