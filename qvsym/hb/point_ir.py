"""LLVM IR text of one generated harmonic function at one point (used by :mod:`qvsym.hb.compiled`).

The text is written directly rather than through ``llvmlite.ir`` objects: on functions of
several thousand statements building and printing those objects took most of the compile
time once no IR optimization runs. The instructions are those the object builder wrote
(``getelementptr``/``load`` of the inputs, ``fadd``/``fsub``/``fmul``/``fdiv``/``fneg``,
``llvm.pow``/``llvm.sqrt``/... intrinsics, libm calls, ``store`` of every output element),
in the order of the generated text, with Python floats folded exactly as before.
"""

from __future__ import annotations

import ast
import struct

import numpy as np

__all__ = ["Unsupported", "point_function_ir", "POINT_ARGUMENTS"]

#: the C signature of the point function: (double *Q, double w, double *p, double *out0..2)
POINT_ARGUMENTS = ("%Q", "%w", "%p", "%o0", "%o1", "%o2")

_INTRINSICS = {"sqrt": "llvm.sqrt.f64", "exp": "llvm.exp.f64", "log": "llvm.log.f64", "sin": "llvm.sin.f64",
               "cos": "llvm.cos.f64", "abs": "llvm.fabs.f64", "absolute": "llvm.fabs.f64"}
_LIBM = {"tan": "tan", "arctan": "atan", "arcsin": "asin", "arccos": "acos", "sinh": "sinh", "cosh": "cosh",
         "tanh": "tanh", "log10": "log10", "arctan2": "atan2", "hypot": "hypot"}
_FOLD = {ast.Add: lambda x, y: x + y, ast.Sub: lambda x, y: x - y, ast.Mult: lambda x, y: x * y,
         ast.Div: lambda x, y: x / y, ast.Pow: lambda x, y: x ** y}
_OPS = {ast.Add: "fadd", ast.Sub: "fsub", ast.Mult: "fmul", ast.Div: "fdiv"}


class Unsupported(Exception):
    """A construct of the generated text that the translator does not handle."""


def _constant(v):
    """A double constant as LLVM writes it exactly: the 64 bits in hex."""
    return "0x%016x" % struct.unpack("<Q", struct.pack("<d", float(v)))[0]


class _Writer:
    def __init__(self):
        self.lines = []
        self.count = 0
        self.declared = {}  # symbol -> number of arguments

    def new(self, rhs):
        self.count += 1
        name = f"%v{self.count}"
        self.lines.append(f"  {name} = {rhs}")
        return name

    def load(self, ptr, i):
        at = self.new(f"getelementptr double, double* {ptr}, i64 {i}")
        return self.new(f"load double, double* {at}")

    def store(self, ptr, i, value):
        at = self.new(f"getelementptr double, double* {ptr}, i64 {i}")
        self.lines.append(f"  store double {value}, double* {at}")

    def call(self, symbol, args):
        self.declared[symbol] = len(args)
        return self.new(f'call double @"{symbol}"(' + ", ".join(f"double {a}" for a in args) + ")")


def _operand(v):
    return _constant(v) if isinstance(v, float) else v


def _expr(w, env, node):
    """The value of ``node``: a Python float (folded) or the name of an LLVM value."""
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise Unsupported(f"constant {node.value!r}")
        return float(node.value)
    if isinstance(node, ast.Name):
        try:
            return env[node.id]
        except KeyError:
            raise Unsupported(f"unknown name {node.id}") from None
    if isinstance(node, ast.UnaryOp):
        x = _expr(w, env, node.operand)
        if isinstance(node.op, ast.USub):
            return -x if isinstance(x, float) else w.new(f"fneg double {x}")
        if isinstance(node.op, ast.UAdd):
            return x
        raise Unsupported("unary operator")
    if isinstance(node, ast.BinOp):
        x, y = _expr(w, env, node.left), _expr(w, env, node.right)
        op = type(node.op)
        if op not in _FOLD:
            raise Unsupported("binary operator")
        if isinstance(x, float) and isinstance(y, float):
            return float(_FOLD[op](x, y))
        if op is ast.Pow:
            return w.call("llvm.pow.f64", [_operand(x), _operand(y)])
        return w.new(f"{_OPS[op]} double {_operand(x)}, {_operand(y)}")
    if isinstance(node, ast.Call):
        f = node.func
        if not (isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "numpy"):
            raise Unsupported("call")
        args = [_operand(_expr(w, env, a)) for a in node.args]
        if f.attr in _INTRINSICS and len(args) == 1:
            return w.call(_INTRINSICS[f.attr], args)
        if f.attr in _LIBM:
            return w.call(_LIBM[f.attr], args)
        raise Unsupported(f"numpy.{f.attr}")
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "numpy":
        if node.attr == "pi":
            return float(np.pi)
        if node.attr == "e":
            return float(np.e)
    raise Unsupported(f"expression {type(node).__name__}")


def point_function_ir(parsed, symbol, triple):
    """IR module text defining ``void symbol(double *Q, double w, double *p, double *out0,
    double *out1, double *out2)`` for a parsed generated function (``qvsym.hb.compiled``'s
    parsed form: ``inputs``, ``arrays``, ``outputs``, ``body``); every output element is
    written (zeros included)."""
    w = _Writer()
    Q, omega, p = POINT_ARGUMENTS[:3]
    env = {}
    for name, (kind, i) in parsed.inputs.items():
        env[name] = omega if kind == "w" else w.load(Q if kind == "Q" else p, i)
    out = {arr: POINT_ARGUMENTS[3 + k] for k, arr in enumerate(parsed.outputs)}
    written = {arr: set() for arr in parsed.outputs}
    for op in parsed.body:
        if op[0] == "let":
            env[op[1]] = _expr(w, env, op[2])
        else:
            _, arr, flat, node = op
            w.store(out[arr], flat, _operand(_expr(w, env, node)))
            written[arr].add(flat)
    for arr in parsed.outputs:
        for flat in range(int(np.prod(parsed.arrays[arr][0]))):
            if flat not in written[arr]:
                w.store(out[arr], flat, _constant(0.0))
    head = (f'target triple = "{triple}"\n\n'
            f'define void @"{symbol}"(double* noalias %Q, double %w, double* noalias %p, double* noalias %o0, '
            f"double* noalias %o1, double* noalias %o2)\n{{\nentry:\n")
    decls = "".join(f'declare double @"{s}"(' + ", ".join(["double"] * n) + ")\n" for s, n in w.declared.items())
    return head + "\n".join(w.lines) + "\n  ret void\n}\n\n" + decls
