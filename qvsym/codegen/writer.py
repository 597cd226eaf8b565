"""Deterministic writer of generated numpy modules (the only writer of generated/).

Two kinds of module are written for a model:

- ``<stem>_h<H>[_nu<v>].py``: the closed-form IHBM residual R(Q, w; p), dR/dQ, dR/dw,
  dR/dp and the velocity Jacobian (for Hill's method) from :mod:`qvsym.codegen.projection`;
- ``<stem>_time.py``: the time-domain functions M(p), f(q, q', t, w; p), df/dq, df/dq',
  df/dw and df/dp, used by Newmark, the variational equations and AFT.

One joint common-subexpression elimination runs over all outputs of a module; each
function then emits only the lines its outputs need. The text depends only on the model,
H and v (and the SymPy and generator versions, which the header records): symbols are
visited in a fixed order, so the file is byte-identical whatever PYTHONHASHSEED is.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import sympy as sp
from sympy.printing.numpy import NumPyPrinter

from qvsym.atomic import write_text_atomic
from qvsym.codegen.naming import (
    GENERATOR_VERSION,
    model_file_path,
    module_name,
    seal,
    user_dir,
    user_module_path,
)
from qvsym.codegen.projection import degrees as _degrees
from qvsym.codegen.projection import output_degree, project, project_responses
from qvsym.errors import GenerationError
from qvsym.model.core import Model
from qvsym.model.eom import EquationsOfMotion, derive_equations

__all__ = ["harmonic_module_source", "time_module_source", "generate", "generate_committed", "write_user_module",
           "regenerate_command", "write_atomic", "second_order_module_source", "generate_second_order",
           "COMMITTED_SECOND_ORDER"]

_PRINTER = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
_NUM = re.compile(r"^(_[a-z])(\d+)$")


def _sym_key(sym):
    m = _NUM.match(sym.name)
    return (0, m.group(1), int(m.group(2))) if m else (1, sym.name, 0)


def _code(expr) -> str:
    return _PRINTER.doprint(expr)


class _Emitter:
    """Joint CSE over all outputs, then per-function dependency-ordered emission."""

    def __init__(self, assignments, outputs):
        exprs = [rhs for _, rhs in assignments] + list(outputs)
        repl, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_c", real=True), order="canonical")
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
            d = sorted((u for u in self.definitions[sym].free_symbols if u in self.definitions), key=_sym_key)
            self._deps[sym] = d
        return d

    def lines_for(self, exprs, indent="    "):
        """Assignment lines defining every intermediate that ``exprs`` need, in order."""
        done, order = set(), []
        roots = sorted({u for e in exprs for u in e.free_symbols if u in self.definitions}, key=_sym_key)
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
        return [f"{indent}{s.name} = {_code(self.definitions[s])}" for s in order]


def _tuple_text(names):
    names = list(names)
    return "(" + ", ".join(repr(n) for n in names) + ("," if len(names) == 1 else "") + ")"


def _unpack(names, source):
    names = list(names)
    if not names:
        return []
    return [f"    {', '.join(names)}{',' if len(names) == 1 else ''} = {source}"]


def _header(model, eom, kind, extra):
    eqs = "\n".join(f"    {e.lhs} = 0" for e in eom.equations)
    return eqs, {
        "MODEL": repr(model.name),
        "FINGERPRINT": repr(model.fingerprint),
        "KIND": repr(kind),
        **extra,
        "COORDINATES": _tuple_text(model.coordinates),
        "PARAMETERS": _tuple_text(model.parameter_names),
        "N_DOF": str(model.n_dof),
        "SYMPY_VERSION": repr(sp.__version__),
        "GENERATOR_VERSION": str(GENERATOR_VERSION),
    }


def regenerate_command(model, harmonics=None, subharmonic=1, folder=None) -> str:
    """The shell command that writes this module again, exactly where it is.

    A committed module (``folder`` None) names its preset; a user module names the model
    file saved beside it (:func:`qvsym.codegen.naming.model_file_path`) and its folder."""
    parts = ["qvsym", "generate"]
    parts.append(model.name if folder is None else str(model_file_path(model, folder)))
    if harmonics is not None:
        parts += ["--harmonics", str(int(harmonics))]
        if int(subharmonic) != 1:
            parts += ["--subharmonic", str(int(subharmonic))]
    if folder is not None:
        parts += ["--generated", str(folder)]
    return " ".join(shlex.quote(x) for x in parts)


def _constants_block(consts):
    return "\n".join(f"{k} = {v}" for k, v in consts.items())


_HARMONIC_INPUTS = '''
def _inputs(Q, w, p):
    """Check shapes; scalars go through Python floats (fast for one point)."""
    Q = numpy.asarray(Q, dtype=float)
    w = numpy.asarray(w, dtype=float)
    p = numpy.asarray(p, dtype=float)
    if Q.ndim == 0 or Q.shape[0] != N_UNKNOWNS:
        raise ValueError(f"Q must have shape ({N_UNKNOWNS}, *batch), got {Q.shape}")
    if p.ndim == 0 or p.shape[0] != len(PARAMETERS):
        raise ValueError(f"p must have shape ({len(PARAMETERS)}, *batch) in the order {PARAMETERS}, got {p.shape}")
    shape = numpy.broadcast_shapes(Q.shape[1:], w.shape, p.shape[1:])
    if shape == ():
        return Q.tolist(), float(w), p.tolist(), shape
    return Q, w, p, shape
'''

_TIME_INPUTS = '''
def _inputs(q, qd, t, w, p):
    """Check shapes; scalars go through Python floats (fast for one point)."""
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
    if shape == ():
        return q.tolist(), qd.tolist(), float(t), float(w), p.tolist(), shape
    return q, qd, t, w, p, shape
'''


def _function(name, signature, doc, prologue, emitter, blocks):
    """Source of one function. ``blocks``: list of (array name, shape text, fill, entries)
    with entries a list of (index text, Expr); fill is 'empty' or 'zeros'."""
    exprs = [e for _, _, _, entries in blocks for _, e in entries]
    lines = [f"def {name}({signature}):", f'    """{doc}"""'] + prologue
    lines += emitter.lines_for(exprs)
    for arr, shape, fill, entries in blocks:
        lines.append(f"    {arr} = numpy.{fill}({shape})")
        for idx, e in entries:
            lines.append(f"    {arr}[{idx}] = {_code(e)}")
    rets = ", ".join(b[0] for b in blocks)
    lines.append(f"    return {rets}")
    return "\n".join(lines) + "\n"


def harmonic_module_source(model: Model, harmonics: int, subharmonic: int = 1,
                           eom: EquationsOfMotion | None = None, folder=None) -> str:
    """Text of the closed-form harmonic module of ``model`` at H = ``harmonics``, v = ``subharmonic``.

    ``folder``: the user module folder the text is written to (None for a committed module);
    it enters only the regeneration command of the header."""
    eom = eom or derive_equations(model)
    hx = project(eom, harmonics, subharmonic)
    n, H = model.n_dof, harmonics
    N = n * (2 * H + 1)
    P = len(model.parameters)
    jq = sorted(hx.jacobian_q.items())
    jp = sorted(hx.jacobian_p.items())
    vj = sorted(hx.velocity_jacobian.items())
    outputs = list(hx.residual) + [e for _, e in jq] + list(hx.jacobian_w) + [e for _, e in jp] + [e for _, e in vj]
    em = _Emitter(hx.assignments, outputs)
    red = em.outputs
    i0 = 0
    R = red[i0:i0 + N]; i0 += N
    JQ = [(k, e) for (k, _), e in zip(jq, red[i0:i0 + len(jq)])]; i0 += len(jq)
    JW = red[i0:i0 + N]; i0 += N
    JP = [(k, e) for (k, _), e in zip(jp, red[i0:i0 + len(jp)])]; i0 += len(jp)
    VJ = [(k, e) for (k, _), e in zip(vj, red[i0:i0 + len(vj)])]

    names = [u.name for u in hx.unknowns]
    eqs, consts = _header(model, eom, "harmonic", {
        "HARMONICS": str(H), "SUBHARMONIC": str(subharmonic), "N_UNKNOWNS": str(N),
    })
    consts["UNKNOWNS"] = _tuple_text(names)
    layout = "\n".join(f"    {i:3d}  {nm}" for i, nm in enumerate(names))
    doc = f'''"""Closed-form IHBM residual and Jacobians: model {model.name!r}, H = {H}, v = {subharmonic}.

Generated by qvsym.codegen; do not edit. Regenerate with
``{regenerate_command(model, H, subharmonic, folder)}``.

Equations of motion, E(t) = M q'' + f(q, q', t, w; p) = 0:
{eqs}

Harmonic ansatz, theta = w t / v (v = {subharmonic}):
    q_i(theta) = Q0_i + sum_(k=1..{H}) Qc_k,i cos(k theta) + Qs_k,i sin(k theta)
Unknowns Q, in per-harmonic blocks of n = {n} DOF ("<q>__0" constant, "<q>__c<k>",
"<q>__s<k>" cosine and sine of harmonic k; units of the coordinate):
{layout}

Residual (Galerkin projection of E on 1, cos k theta, sin k theta):
    R[(0, i)]  = 1/(2 pi) int_0^(2 pi) E_i dtheta
    R[(ck, i)] = 1/pi     int_0^(2 pi) E_i cos(k theta) dtheta
    R[(sk, i)] = 1/pi     int_0^(2 pi) E_i sin(k theta) dtheta
so that for a linear oscillator R = (K - (k w/v)^2 M) Qc_k + (k w/v) C Qs_k - Fc_k, the usual
HB matrix equation. Every polynomial term is projected exactly (rational coefficients).

Arguments of every function: Q, shape (N, *B); w (rad/s), scalar or shape (*B);
p, shape (P,) or (P, *B), in the order PARAMETERS. Results carry the trailing batch shape.
"""'''
    pro = _unpack(names, "_Q") + _unpack(model.parameter_names, "_p")
    prologue = ["    _Q, w, _p, _shape = _inputs(Q, w, p)"] + pro
    R_block = ("_R", f"({N},) + _shape", "empty", [(str(i), e) for i, e in enumerate(R)])
    J_block = ("_J", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in JQ])
    W_block = ("_Jw", f"({N},) + _shape", "empty", [(str(i), e) for i, e in enumerate(JW)])
    P_block = ("_Jp", f"({N}, {P}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in JP])
    V_block = ("_D", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in VJ])
    sig = "Q, w, p"
    funcs = [
        _function("residual", sig, "Residual R(Q, w; p), shape (N, *B).", prologue, em, [R_block]),
        _function("jacobian", sig, "(dR/dQ of shape (N, N, *B), dR/dw of shape (N, *B)).", prologue, em,
                  [J_block, W_block]),
        _function("residual_jacobian", sig, "(R, dR/dQ, dR/dw) in one pass, for Newton iterations.",
                  prologue, em, [R_block, J_block, W_block]),
        _function("jacobian_params", sig, "dR/dp, shape (N, P, *B), columns in PARAMETERS order.",
                  prologue, em, [P_block]),
        _function("velocity_jacobian", sig,
                  "Projection of df/dq' times each basis function, shape (N, N, *B) (Hill's method).",
                  prologue, em, [V_block]),
    ]
    public = ['residual', 'jacobian', 'residual_jacobian', 'jacobian_params', 'velocity_jacobian']
    extra = _harmonic_responses(model, eom, H, subharmonic, pro)
    if extra is not None:
        doc = doc[:-3] + extra["doc"] + '"""'
        consts.update(extra["constants"])
        funcs += extra["functions"]
        public += extra["names"]
    parts = [doc, "", _constants_block(consts), "",
             "__all__ = [" + ", ".join(repr(n) for n in public) + "]",
             "", "import functools  # noqa: F401  (used by Max/Min terms)", "import numpy", "",
             _HARMONIC_INPUTS.strip("\n"), "", ""]
    if extra is not None:
        parts += [_KNOWN_INPUTS.strip("\n"), "", ""]
    parts.append("\n\n".join(funcs))
    return seal("\n".join(parts).rstrip("\n") + "\n")


def time_module_source(model: Model, eom: EquationsOfMotion | None = None, folder=None) -> str:
    """Text of the time-domain module of ``model`` (``folder`` as for :func:`harmonic_module_source`)."""
    eom = eom or derive_equations(model)
    s = eom.symbols
    n, P = model.n_dof, len(model.parameters)
    f = list(eom.force)
    K = {(i, j): _ae_diff(f[i], s.q[j]) for i in range(n) for j in range(n)}
    C = {(i, j): _ae_diff(f[i], s.qd[j]) for i in range(n) for j in range(n)}
    tau = sp.Symbol("_tau", real=True)
    fw = [_ae_diff(fi.subs(s.t, tau / s.w), s.w).subs(tau, s.w * s.t) for fi in f]
    fp = {(i, k): _ae_diff(f[i], ps) for i in range(n) for k, ps in enumerate(s.params)}
    Mm = {(i, j): eom.mass[i, j] for i in range(n) for j in range(n)}
    Mp = {(i, j, k): sp.diff(eom.mass[i, j], ps) for i in range(n) for j in range(n)
          for k, ps in enumerate(s.params)}
    K = {k: v for k, v in K.items() if v != 0}
    C = {k: v for k, v in C.items() if v != 0}
    fp = {k: v for k, v in fp.items() if v != 0}
    Mm = {k: v for k, v in Mm.items() if v != 0}
    Mp = {k: v for k, v in Mp.items() if v != 0}
    groups = [f, list(K.values()), list(C.values()), fw, list(fp.values()), list(Mm.values()), list(Mp.values())]
    outputs = [e for g in groups for e in g]
    em = _Emitter([], outputs)
    red = iter(em.outputs)
    fr = [next(red) for _ in f]
    Kr = [(k, next(red)) for k in K]
    Cr = [(k, next(red)) for k in C]
    fwr = [next(red) for _ in fw]
    fpr = [(k, next(red)) for k in fp]
    Mr = [(k, next(red)) for k in Mm]
    Mpr = [(k, next(red)) for k in Mp]

    degree, forcing = _degrees(eom)
    eqs, consts = _header(model, eom, "time", {"STATE_DEGREE": repr(degree), "FORCING_HARMONIC": repr(forcing)})
    doc = f'''"""Time-domain functions of model {model.name!r}: M q'' + f(q, q', t, w; p) = 0.

Generated by qvsym.codegen; do not edit. Regenerate with ``{regenerate_command(model, folder=folder)}``.

Equations of motion:
{eqs}

Arguments: q and qd (coordinates and velocities, SI), shape (n, *B); t (s) and w (rad/s),
scalars or shape (*B); p, shape (P,) or (P, *B), in the order PARAMETERS.
force_dw is df/dw at fixed phase w t (the derivative harmonic balance needs).
"""'''
    qn = list(model.coordinates)
    qdn = list(model.velocities)
    prologue = ["    _q, _qd, t, w, _p, _shape = _inputs(q, qd, t, w, p)"]
    prologue += _unpack(qn, "_q") + _unpack(qdn, "_qd") + _unpack(model.parameter_names, "_p")
    sig = "q, qd, t, w, p"
    f_block = ("_f", f"({n},) + _shape", "empty", [(str(i), e) for i, e in enumerate(fr)])
    K_block = ("_K", f"({n}, {n}) + _shape", "zeros", [(f"{i}, {j}", e) for (i, j), e in Kr])
    C_block = ("_C", f"({n}, {n}) + _shape", "zeros", [(f"{i}, {j}", e) for (i, j), e in Cr])
    W_block = ("_fw", f"({n},) + _shape", "empty", [(str(i), e) for i, e in enumerate(fwr)])
    P_block = ("_fp", f"({n}, {P}) + _shape", "zeros", [(f"{i}, {k}", e) for (i, k), e in fpr])
    mass_pro = ["    _p = numpy.asarray(p, dtype=float)",
                "    if _p.ndim == 0 or _p.shape[0] != len(PARAMETERS):",
                "        raise ValueError(f'p must have shape ({len(PARAMETERS)}, *batch) in the order {PARAMETERS}')",
                "    _shape = _p.shape[1:]",
                "    if _shape == ():",
                "        _p = _p.tolist()"] + _unpack(model.parameter_names, "_p")
    M_block = ("_M", f"({n}, {n}) + _shape", "zeros", [(f"{i}, {j}", e) for (i, j), e in Mr])
    Mp_block = ("_Mp", f"({n}, {n}, {P}) + _shape", "zeros", [(f"{i}, {j}, {k}", e) for (i, j, k), e in Mpr])
    funcs = [
        _function("mass", "p", "Mass matrix M(p), shape (n, n, *B) (kg, kg m^2).", mass_pro, em, [M_block]),
        _function("mass_params", "p", "dM/dp, shape (n, n, P, *B).", mass_pro, em, [Mp_block]),
        _function("force", sig, "f(q, q', t, w; p), shape (n, *B).", prologue, em, [f_block]),
        _function("force_tangents", sig, "(df/dq, df/dq'), each of shape (n, n, *B).", prologue, em,
                  [K_block, C_block]),
        _function("force_and_tangents", sig, "(f, df/dq, df/dq') in one pass (Newmark, variational equations).",
                  prologue, em, [f_block, K_block, C_block]),
        _function("force_dw", sig, "df/dw at fixed phase w t, shape (n, *B).", prologue, em, [W_block]),
        _function("force_params", sig, "df/dp, shape (n, P, *B), columns in PARAMETERS order.", prologue, em,
                  [P_block]),
        _kernel_function(model, em, fr, dict(Kr), dict(Cr)),
    ]
    public = ['mass', 'mass_params', 'force', 'force_tangents', 'force_and_tangents', 'force_dw',
              'force_params', 'force_and_tangents_into']
    extra = _time_responses(model, eom, prologue)
    if extra is not None:
        doc = doc[:-3] + extra["doc"] + '"""'
        consts.update(extra["constants"])
        funcs += extra["functions"]
        public += extra["names"]
    parts = [doc, "", _constants_block(consts), "",
             "__all__ = [" + ", ".join(repr(n) for n in public) + "]",
             "", "import functools  # noqa: F401  (used by Max/Min terms)", "import numpy", "",
             _TIME_INPUTS.strip("\n"), "", ""]
    if extra is not None:
        parts += [_KNOWN_INPUTS.strip("\n"), "", ""]
    parts.append("\n\n".join(funcs))
    return seal("\n".join(parts).rstrip("\n") + "\n")


def _ae_diff(expr, var):
    """Derivative almost everywhere: the DiracDelta terms of d sign / d x or d Heaviside / d x
    vanish except on a set of measure zero, and have no numeric value; drop them (this is
    the tangent a Newton iteration or AFT can use)."""
    d = sp.diff(expr, var)
    if d.has(sp.DiracDelta):
        d = d.replace(sp.DiracDelta, lambda *args: sp.S.Zero)
    return d


def _kernel_function(model, em, fr, Kr, Cr):
    """Scalar in-place kernel for compiled time integrators (numba can compile it as is)."""
    n = model.n_dof
    lines = ["def force_and_tangents_into(q, qd, t, w, p, f, K, C):",
             '    """Scalar kernel: q, qd (n,) and p (P,) float arrays, t (s) and w (rad/s) floats;',
             "    writes f (n,), df/dq K (n, n) and df/dq' C (n, n) in place. Plain Python on scalars,",
             '    so numba.njit(force_and_tangents_into) compiles it for polynomial models."""']
    lines += [f"    {c} = q[{i}]" for i, c in enumerate(model.coordinates)]
    lines += [f"    {c} = qd[{i}]" for i, c in enumerate(model.velocities)]
    lines += [f"    {c} = p[{i}]" for i, c in enumerate(model.parameter_names)]
    exprs = list(fr) + list(Kr.values()) + list(Cr.values())
    lines += em.lines_for(exprs)
    lines += [f"    f[{i}] = {_code(e)}" for i, e in enumerate(fr)]
    for arr, entries in (("K", Kr), ("C", Cr)):
        for i in range(n):
            for j in range(n):
                e = entries.get((i, j))
                lines.append(f"    {arr}[{i}, {j}] = {_code(e) if e is not None else '0.0'}")
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- outputs and inputs
# Functions added to the modules of a model that declares inputs or outputs (models without
# them get byte-identical modules): output_harmonics / input_harmonics next to the residual,
# output_values / input_values next to the force. Each has its own joint CSE, so the
# functions above are unchanged by them.

_KNOWN_INPUTS = '''
def _known_inputs(t, w, p):
    """Check shapes of (t, w, p); scalars go through Python floats."""
    t = numpy.asarray(t, dtype=float)
    w = numpy.asarray(w, dtype=float)
    p = numpy.asarray(p, dtype=float)
    if p.ndim == 0 or p.shape[0] != len(PARAMETERS):
        raise ValueError(f"p must have shape ({len(PARAMETERS)}, *batch) in the order {PARAMETERS}, got {p.shape}")
    shape = numpy.broadcast_shapes(t.shape, w.shape, p.shape[1:])
    if shape == ():
        return float(t), float(w), p.tolist(), shape
    return t, w, p, shape
'''


def _response_doc(model, eom):
    lines = ["", "Prescribed inputs (known functions of time):"]
    lines += [f"    {n} = {Y}" for n, Y in zip(model.input_names, eom.inputs)] or ["    (none)"]
    lines += ["Outputs (accelerations replaced through the equations of motion):"]
    lines += [f"    {n} = {O}" for n, O in zip(model.output_names, eom.outputs)] or ["    (none)"]
    return "\n".join(lines) + "\n"


def _harmonic_responses(model, eom, harmonics, subharmonic, unpack):
    """Constants and functions ``output_harmonics(Q, w, p)`` and ``input_harmonics(w, p)``
    of a harmonic module, or None for a model without inputs and outputs. Outputs with no
    closed form (non-polynomial) are left to AFT: the functions are then not written."""
    if not model.inputs and not model.outputs:
        return None
    try:
        rx = project_responses(eom, harmonics, subharmonic) if output_degree(eom) is not None else None
    except GenerationError:
        rx = None
    if rx is None:
        return {"doc": _response_doc(model, eom) + "Outputs have no closed form here: qvsym evaluates them by AFT.\n",
                "constants": {"OUTPUTS": _tuple_text(model.output_names), "INPUTS": _tuple_text(model.input_names)},
                "functions": [], "names": []}
    K = 2 * harmonics + 1
    flat_o = [e for row in rx.outputs for e in row]
    flat_i = [e for row in rx.inputs for e in row]
    em = _Emitter(rx.assignments, flat_o + flat_i)
    red = em.outputs
    O = [(f"{j // K}, {j % K}", e) for j, e in enumerate(red[:len(flat_o)]) if e != 0]
    Y = [(f"{j // K}, {j % K}", e) for j, e in enumerate(red[len(flat_o):]) if e != 0]
    nO, nY = len(model.outputs), len(model.inputs)
    o_pro = ["    _Q, w, _p, _shape = _inputs(Q, w, p)"] + unpack
    y_pro = ["    _t, w, _p, _shape = _known_inputs(0.0, w, p)"] + _unpack(model.parameter_names, "_p")
    doc_o = ("Harmonics of the outputs, shape (N_OUTPUTS, 2H + 1, *B): per output [O0, Oc1, Os1, ..., "
             "OcH, OsH], exact Fourier coefficients k = 0..H of the output on the ansatz.")
    doc_y = "Harmonics of the inputs, shape (N_INPUTS, 2H + 1, *B), layout of output_harmonics."
    funcs = [
        _function("output_harmonics", "Q, w, p", doc_o, o_pro, em, [("_O", f"({nO}, {K}) + _shape", "zeros", O)]),
        _function("input_harmonics", "w, p", doc_y, y_pro, em, [("_Y", f"({nY}, {K}) + _shape", "zeros", Y)]),
    ]
    consts = {"OUTPUTS": _tuple_text(model.output_names), "INPUTS": _tuple_text(model.input_names),
              "N_OUTPUTS": str(nO), "N_INPUTS": str(nY)}
    return {"doc": _response_doc(model, eom), "constants": consts, "functions": funcs,
            "names": ["output_harmonics", "input_harmonics"]}


def _time_responses(model, eom, prologue):
    """Constants and functions ``output_values(q, qd, t, w, p)`` and ``input_values(t, w, p)``
    of a time-domain module, or None for a model without inputs and outputs."""
    if not model.inputs and not model.outputs:
        return None
    em = _Emitter([], list(eom.outputs) + list(eom.inputs))
    red = em.outputs
    nO, nY = len(model.outputs), len(model.inputs)
    O = [(str(j), e) for j, e in enumerate(red[:nO]) if e != 0]
    Y = [(str(j), e) for j, e in enumerate(red[nO:]) if e != 0]
    y_pro = ["    t, w, _p, _shape = _known_inputs(t, w, p)"] + _unpack(model.parameter_names, "_p")
    funcs = [
        _function("output_values", "q, qd, t, w, p", "Outputs at (q, q', t), shape (N_OUTPUTS, *B).", prologue, em,
                  [("_y", f"({nO},) + _shape", "zeros", O)]),
        _function("input_values", "t, w, p", "Inputs y(t), shape (N_INPUTS, *B).", y_pro, em,
                  [("_u", f"({nY},) + _shape", "zeros", Y)]),
    ]
    consts = {"OUTPUTS": _tuple_text(model.output_names), "INPUTS": _tuple_text(model.input_names),
              "N_OUTPUTS": str(nO), "N_INPUTS": str(nY), "OUTPUT_DEGREE": repr(output_degree(eom))}
    return {"doc": _response_doc(model, eom), "constants": consts, "functions": funcs,
            "names": ["output_values", "input_values"]}


def write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename (no torn files)."""
    return write_text_atomic(path, text)


def _harmonic_list(harmonics):
    if harmonics is None:
        return []
    return [int(harmonics)] if isinstance(harmonics, int) else [int(h) for h in harmonics]


def generate(model: Model, harmonics=None, subharmonic: int = 1, out_dir=None) -> list:
    """Write a model's time-domain module and, if ``harmonics`` is given, its harmonic
    module(s) into the user module folder (``out_dir``, default
    :func:`qvsym.codegen.naming.user_dir`), the folder the solvers then load them from
    (pass the same folder as ``--generated DIR`` or ``$QVSYM_GENERATED`` if it is not the
    default). The model file the modules were generated from is written beside them.

    ``harmonics`` may be an int or an iterable of ints. Every text is built before the first
    file is written, so a model that cannot be generated leaves no file behind. Returns the
    written module paths.
    """
    folder = Path(out_dir).expanduser().resolve() if out_dir is not None else user_dir()
    eom = derive_equations(model)
    texts = [(user_module_path(model, folder=folder), time_module_source(model, eom, folder))]
    for H in _harmonic_list(harmonics):
        texts.append((user_module_path(model, H, subharmonic, folder),
                      harmonic_module_source(model, H, subharmonic, eom, folder)))
    return _write_all(folder, texts, model)


def write_user_module(model: Model, harmonics=None, subharmonic: int = 1, folder=None) -> Path:
    """Generate and write one user module (time-domain if ``harmonics`` is None) into
    ``folder`` (default the user module folder), with the model file beside it."""
    folder = Path(folder) if folder is not None else user_dir()
    if harmonics is None:
        text = time_module_source(model, folder=folder)
    else:
        text = harmonic_module_source(model, harmonics, subharmonic, folder=folder)
    return _write_all(folder, [(user_module_path(model, harmonics, subharmonic, folder), text)], model)[0]


def _write_all(folder, texts, model):
    from qvsym.model.toml_format import model_to_toml

    try:
        write_atomic(model_file_path(model, folder), model_to_toml(model))
        return [write_atomic(path, text) for path, text in texts]
    except OSError as exc:
        raise GenerationError(
            f"cannot write generated modules to {folder} ({exc.strerror}); name a writable folder with "
            "QVSYM_GENERATED (--generated DIR)"
        ) from None


def generate_committed(model: Model, harmonics=None, subharmonic: int = 1, out_dir=None) -> list:
    """Write committed-style modules (plain names, preset regeneration command) of a preset
    into ``out_dir`` (default the checkout's generated/), as ``qvsym generate --all`` does.
    Every text is built before the first file is written."""
    from qvsym.codegen.naming import source_generated_dir

    out = Path(out_dir) if out_dir is not None else source_generated_dir()
    eom = derive_equations(model)
    texts = [(out / (module_name(model) + ".py"), time_module_source(model, eom))]
    for H in _harmonic_list(harmonics):
        texts.append((out / (module_name(model, H, subharmonic) + ".py"),
                      harmonic_module_source(model, H, subharmonic, eom)))
    init = out / "__init__.py"
    if not init.exists():
        write_atomic(init, PACKAGE_INIT)
    return [write_atomic(path, text) for path, text in texts]


PACKAGE_INIT = (
    '"""Generated numpy modules of the qvsym presets (written by qvsym.codegen; do not edit).\n\n'
    'Installed as the package qvsym.generated. Regenerate with `qvsym generate --all`;\n'
    '`qvsym generate --check` proves the files match the generator."""\n'
)

#: The modules committed in generated/: preset -> {subharmonic v: [H, ...]}.
COMMITTED = {
    "quarter-vehicle": {1: [1, 3, 5, 7, 10], 2: [2, 6, 10]},
    "duffing": {1: [1, 3, 5, 7, 10]},
    "quarter-car-2dof": {1: [1, 3, 5, 7]},
    "quarter-car-2dof-exciter": {1: [3, 5]},  # what the Neimark-Sacker example and its tests use
    "half-car-4dof": {1: [1, 3, 5]},
}


def committed_sources():
    """Yield (file name, expected text) of every committed module, regenerated in memory."""
    from qvsym.model.catalog import load_model

    for name, by_v in COMMITTED.items():
        model = load_model(name)
        eom = derive_equations(model)
        yield module_name(model) + ".py", time_module_source(model, eom)
        for v, hs in by_v.items():
            for H in hs:
                yield module_name(model, H, v) + ".py", harmonic_module_source(model, H, v, eom)
    yield from committed_second_order_sources()


def check_committed(directory=None):
    """Names of committed modules that are missing or differ from a fresh generation, and
    of files in ``directory`` that the generator would not write."""
    from qvsym.codegen.naming import source_generated_dir

    d = Path(directory) if directory is not None else source_generated_dir()
    stale, expected = [], set()
    for fname, text in committed_sources():
        expected.add(fname)
        path = d / fname
        if not path.is_file() or path.read_bytes() != text.encode("utf-8"):
            stale.append(fname)
    init = d / "__init__.py"
    if not init.is_file() or init.read_text(encoding="utf-8") != PACKAGE_INIT:
        stale.append("__init__.py")
    extra = sorted(p.name for p in d.glob("*.py") if p.name not in expected and p.name != "__init__.py")
    return stale, extra


# ---------------------------------------------------------------------------- second order
_SECOND_ORDER_INPUTS = """
def _inputs(Q, w, p, u=None):
    \"\"\"Check shapes; scalars go through Python floats (fast for one point).\"\"\"
    Q = numpy.asarray(Q, dtype=float)
    w = numpy.asarray(w, dtype=float)
    p = numpy.asarray(p, dtype=float)
    if Q.ndim == 0 or Q.shape[0] != N_UNKNOWNS:
        raise ValueError(f"Q must have shape ({N_UNKNOWNS}, *batch), got {Q.shape}")
    if p.ndim == 0 or p.shape[0] != len(PARAMETERS):
        raise ValueError(f"p must have shape ({len(PARAMETERS)}, *batch) in the order {PARAMETERS}, got {p.shape}")
    shapes = [Q.shape[1:], w.shape, p.shape[1:]]
    if u is not None:
        u = numpy.asarray(u, dtype=float)
        if u.ndim == 0 or u.shape[0] != N_UNKNOWNS:
            raise ValueError(f"u must have shape ({N_UNKNOWNS}, *batch), got {u.shape}")
        shapes.append(u.shape[1:])
    shape = numpy.broadcast_shapes(*shapes)
    if shape == ():
        return Q.tolist(), float(w), p.tolist(), None if u is None else u.tolist(), shape
    return Q, w, p, u, shape
"""


def _dag_emitter(assignments, outputs):
    """An emitter whose CSE runs over the outputs only: the intermediates of the projection
    DAG are already named and shared, and a joint CSE over them would take 10 times longer
    for a few per cent fewer operations. (No intermediate is a bare symbol, so there are no
    aliases to inline.)"""
    em = _Emitter([], outputs)
    em.definitions.update(assignments)
    return em


def second_order_module_source(model: Model, harmonics: int, subharmonic: int = 1,
                               eom: EquationsOfMotion | None = None) -> str:
    """Text of the second-order companion module of ``model`` at H = ``harmonics``, v = ``subharmonic``:
    directional derivatives of dR/dQ, dR/dw, dR/dp and of the velocity Jacobian, and the
    partial derivatives of the velocity Jacobian in w and p (used by bifurcation loci)."""
    from qvsym.codegen.second_order import second_order

    eom = eom or derive_equations(model)
    so = second_order(eom, harmonics, subharmonic)
    n, H = model.n_dof, harmonics
    N = n * (2 * H + 1)
    P = len(model.parameters)
    groups = [sorted(so.jacobian_q_dir.items()), list(enumerate(so.jacobian_w_dir)), sorted(so.jacobian_p_dir.items()),
              sorted(so.velocity_dir.items()), sorted(so.velocity_w.items()), sorted(so.velocity_p.items())]
    em = _dag_emitter(so.assignments, [e for g in groups for _, e in g])
    red = iter(em.outputs)
    JQ, JW, JP, VD, VW, VP = ([(k, next(red)) for k, _ in g] for g in groups)
    names = [u.name for u in so.first.unknowns]
    eqs, consts = _header(model, eom, "second-order", {
        "HARMONICS": str(H), "SUBHARMONIC": str(subharmonic), "N_UNKNOWNS": str(N),
    })
    consts["UNKNOWNS"] = _tuple_text(names)
    doc = f'''"""Exact second derivatives of the IHBM residual: model {model.name!r}, H = {H}, v = {subharmonic}.

Generated by qvsym.codegen; do not edit. Companion of {module_name(model, H, subharmonic)}.py (same
unknowns Q, residual R(Q, w; p), dR/dQ = J_Q, dR/dw = J_w, dR/dp = J_p, velocity Jacobian D),
for the continuation of bifurcation loci. Regenerate with ``qvsym generate --all``.

Equations of motion, E(t) = M q'' + f(q, q', t, w; p) = 0:
{eqs}

Functions (u: a direction in the unknowns, shape (N, *B)):
    jacobian_directional(Q, w, p, u)          -> (D_u J_Q (N, N, *B), D_u J_w (N, *B), D_u J_p (N, P, *B))
    velocity_jacobian_directional(Q, w, p, u) -> D_u D (N, N, *B)
    velocity_jacobian_derivatives(Q, w, p)    -> (dD/dw (N, N, *B), dD/dp (N, N, P, *B))
with D_u X = sum_k dX/dQ_k u_k. Second derivatives commute, so D_u J_Q = d(J_Q u)/dQ,
D_u J_w = (dJ_Q/dw) u and D_u J_p = (dJ_Q/dp) u. Every entry is exact (forward-mode
differentiation through the intermediates of the closed-form projection).

Arguments: Q, shape (N, *B); w (rad/s), scalar or shape (*B); p, shape (P,) or (P, *B), in the
order PARAMETERS; u, shape (N, *B). Results carry the trailing batch shape.
"""'''
    unpack = _unpack(names, "_Q") + _unpack(model.parameter_names, "_p")
    with_u = ["    _Q, w, _p, _u, _shape = _inputs(Q, w, p, u)"] + unpack + \
        _unpack([u.name for u in so.direction], "_u")
    without_u = ["    _Q, w, _p, _u, _shape = _inputs(Q, w, p)"] + unpack
    blocks = {
        "JQ": ("_JQu", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in JQ]),
        "JW": ("_Jwu", f"({N},) + _shape", "zeros", [(str(i), e) for i, e in JW]),
        "JP": ("_Jpu", f"({N}, {P}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in JP]),
        "VD": ("_Du", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in VD]),
        "VW": ("_Dw", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in VW]),
        "VP": ("_Dp", f"({N}, {N}, {P}) + _shape", "zeros", [(f"{r}, {c}, {k}", e) for (r, c, k), e in VP]),
    }
    funcs = [
        _function("jacobian_directional", "Q, w, p, u",
                  "(D_u J_Q (N, N, *B), D_u J_w (N, *B), D_u J_p (N, P, *B)) along the direction u.",
                  with_u, em, [blocks["JQ"], blocks["JW"], blocks["JP"]]),
        _function("velocity_jacobian_directional", "Q, w, p, u",
                  "D_u D, the derivative of the velocity Jacobian along u, shape (N, N, *B).", with_u, em,
                  [blocks["VD"]]),
        _function("velocity_jacobian_derivatives", "Q, w, p",
                  "(dD/dw (N, N, *B), dD/dp (N, N, P, *B)) of the velocity Jacobian D.", without_u, em,
                  [blocks["VW"], blocks["VP"]]),
    ]
    parts = [doc, "", _constants_block(consts), "",
             "__all__ = ['jacobian_directional', 'velocity_jacobian_directional', 'velocity_jacobian_derivatives']",
             "", "import functools  # noqa: F401  (used by Max/Min terms)", "import numpy", "",
             _SECOND_ORDER_INPUTS.strip("\n"), "", ""]
    parts.append("\n\n".join(funcs))
    return seal("\n".join(parts).rstrip("\n") + "\n")


#: The second-order companions committed in generated/ (the H and v that the loci tests and
#: the report's design chart use): preset -> {subharmonic v: [H, ...]}. Period-doubling loci
#: of a v = 1 branch with H harmonics use the v = 2 module with 2 H harmonics.
COMMITTED_SECOND_ORDER = {
    "quarter-vehicle": {1: [3, 5], 2: [6, 10]},
    "duffing": {1: [1]},
    "quarter-car-2dof-exciter": {1: [3]},
}


def committed_second_order_sources():
    """Yield (file name, expected text) of every committed second-order module."""
    from qvsym.codegen.naming import second_order_name
    from qvsym.model.catalog import load_model

    for name, by_v in COMMITTED_SECOND_ORDER.items():
        model = load_model(name)
        eom = derive_equations(model)
        for v, hs in by_v.items():
            for H in hs:
                yield second_order_name(model, H, v) + ".py", second_order_module_source(model, H, v, eom)


def generate_second_order(model: Model, harmonics, subharmonic: int = 1, out_dir=None) -> list:
    """Write the second-order companion module(s) of ``model`` (``harmonics`` an int or
    iterable of ints); returns the written paths."""
    from qvsym.codegen.naming import second_order_name, source_generated_dir

    out = Path(out_dir) if out_dir is not None else source_generated_dir()
    eom = derive_equations(model)
    hs = [harmonics] if isinstance(harmonics, int) else list(harmonics)
    return [write_atomic(out / (second_order_name(model, H, subharmonic) + ".py"),
                         second_order_module_source(model, H, subharmonic, eom)) for H in hs]
