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

import shlex
from pathlib import Path

import sympy as sp

from qvsym.atomic import write_text_atomic
from qvsym.codegen.emitter import Emitter, code, constants_block, function_source, header_fields, tuple_text, unpack_lines
from qvsym.codegen.naming import model_file_path, seal, user_dir, user_module_path
from qvsym.codegen.projection import degrees as _degrees
from qvsym.codegen.projection import output_degree, project, project_responses
from qvsym.errors import GenerationError
from qvsym.model.core import Model
from qvsym.model.eom import EquationsOfMotion, derive_equations

__all__ = ["harmonic_module_source", "time_module_source", "generate", "write_user_module", "regenerate_command",
           "write_atomic", "harmonic_list", "write_all"]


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
    em = Emitter(hx.assignments, outputs)
    red = em.outputs
    i0 = 0
    R = red[i0:i0 + N]; i0 += N
    JQ = [(k, e) for (k, _), e in zip(jq, red[i0:i0 + len(jq)])]; i0 += len(jq)
    JW = red[i0:i0 + N]; i0 += N
    JP = [(k, e) for (k, _), e in zip(jp, red[i0:i0 + len(jp)])]; i0 += len(jp)
    VJ = [(k, e) for (k, _), e in zip(vj, red[i0:i0 + len(vj)])]

    names = [u.name for u in hx.unknowns]
    eqs, consts = header_fields(model, eom, "harmonic", {
        "HARMONICS": str(H), "SUBHARMONIC": str(subharmonic), "N_UNKNOWNS": str(N),
    })
    consts["UNKNOWNS"] = tuple_text(names)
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
    pro = unpack_lines(names, "_Q") + unpack_lines(model.parameter_names, "_p")
    prologue = ["    _Q, w, _p, _shape = _inputs(Q, w, p)"] + pro
    R_block = ("_R", f"({N},) + _shape", "empty", [(str(i), e) for i, e in enumerate(R)])
    J_block = ("_J", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in JQ])
    W_block = ("_Jw", f"({N},) + _shape", "empty", [(str(i), e) for i, e in enumerate(JW)])
    P_block = ("_Jp", f"({N}, {P}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in JP])
    V_block = ("_D", f"({N}, {N}) + _shape", "zeros", [(f"{r}, {c}", e) for (r, c), e in VJ])
    sig = "Q, w, p"
    funcs = [
        function_source("residual", sig, "Residual R(Q, w; p), shape (N, *B).", prologue, em, [R_block]),
        function_source("jacobian", sig, "(dR/dQ of shape (N, N, *B), dR/dw of shape (N, *B)).", prologue, em,
                  [J_block, W_block]),
        function_source("residual_jacobian", sig, "(R, dR/dQ, dR/dw) in one pass, for Newton iterations.",
                  prologue, em, [R_block, J_block, W_block]),
        function_source("jacobian_params", sig, "dR/dp, shape (N, P, *B), columns in PARAMETERS order.",
                  prologue, em, [P_block]),
        function_source("velocity_jacobian", sig,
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
    parts = [doc, "", constants_block(consts), "",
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
    em = Emitter([], outputs)
    red = iter(em.outputs)
    fr = [next(red) for _ in f]
    Kr = [(k, next(red)) for k in K]
    Cr = [(k, next(red)) for k in C]
    fwr = [next(red) for _ in fw]
    fpr = [(k, next(red)) for k in fp]
    Mr = [(k, next(red)) for k in Mm]
    Mpr = [(k, next(red)) for k in Mp]

    degree, forcing = _degrees(eom)
    eqs, consts = header_fields(model, eom, "time", {"STATE_DEGREE": repr(degree), "FORCING_HARMONIC": repr(forcing)})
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
    prologue += unpack_lines(qn, "_q") + unpack_lines(qdn, "_qd") + unpack_lines(model.parameter_names, "_p")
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
                "        _p = _p.tolist()"] + unpack_lines(model.parameter_names, "_p")
    M_block = ("_M", f"({n}, {n}) + _shape", "zeros", [(f"{i}, {j}", e) for (i, j), e in Mr])
    Mp_block = ("_Mp", f"({n}, {n}, {P}) + _shape", "zeros", [(f"{i}, {j}, {k}", e) for (i, j, k), e in Mpr])
    funcs = [
        function_source("mass", "p", "Mass matrix M(p), shape (n, n, *B) (kg, kg m^2).", mass_pro, em, [M_block]),
        function_source("mass_params", "p", "dM/dp, shape (n, n, P, *B).", mass_pro, em, [Mp_block]),
        function_source("force", sig, "f(q, q', t, w; p), shape (n, *B).", prologue, em, [f_block]),
        function_source("force_tangents", sig, "(df/dq, df/dq'), each of shape (n, n, *B).", prologue, em,
                  [K_block, C_block]),
        function_source("force_and_tangents", sig, "(f, df/dq, df/dq') in one pass (Newmark, variational equations).",
                  prologue, em, [f_block, K_block, C_block]),
        function_source("force_dw", sig, "df/dw at fixed phase w t, shape (n, *B).", prologue, em, [W_block]),
        function_source("force_params", sig, "df/dp, shape (n, P, *B), columns in PARAMETERS order.", prologue, em,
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
    parts = [doc, "", constants_block(consts), "",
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
    lines += [f"    f[{i}] = {code(e)}" for i, e in enumerate(fr)]
    for arr, entries in (("K", Kr), ("C", Cr)):
        for i in range(n):
            for j in range(n):
                e = entries.get((i, j))
                lines.append(f"    {arr}[{i}, {j}] = {code(e) if e is not None else '0.0'}")
    return "\n".join(lines) + "\n"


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
    except GenerationError:  # fallback: outputs without a closed form; the module's doc says AFT does them
        rx = None
    if rx is None:
        return {"doc": _response_doc(model, eom) + "Outputs have no closed form here: qvsym evaluates them by AFT.\n",
                "constants": {"OUTPUTS": tuple_text(model.output_names), "INPUTS": tuple_text(model.input_names)},
                "functions": [], "names": []}
    K = 2 * harmonics + 1
    flat_o = [e for row in rx.outputs for e in row]
    flat_i = [e for row in rx.inputs for e in row]
    em = Emitter(rx.assignments, flat_o + flat_i)
    red = em.outputs
    O = [(f"{j // K}, {j % K}", e) for j, e in enumerate(red[:len(flat_o)]) if e != 0]
    Y = [(f"{j // K}, {j % K}", e) for j, e in enumerate(red[len(flat_o):]) if e != 0]
    nO, nY = len(model.outputs), len(model.inputs)
    o_pro = ["    _Q, w, _p, _shape = _inputs(Q, w, p)"] + unpack
    y_pro = ["    _t, w, _p, _shape = _known_inputs(0.0, w, p)"] + unpack_lines(model.parameter_names, "_p")
    doc_o = ("Harmonics of the outputs, shape (N_OUTPUTS, 2H + 1, *B): per output [O0, Oc1, Os1, ..., "
             "OcH, OsH], exact Fourier coefficients k = 0..H of the output on the ansatz.")
    doc_y = "Harmonics of the inputs, shape (N_INPUTS, 2H + 1, *B), layout of output_harmonics."
    funcs = [
        function_source("output_harmonics", "Q, w, p", doc_o, o_pro, em, [("_O", f"({nO}, {K}) + _shape", "zeros", O)]),
        function_source("input_harmonics", "w, p", doc_y, y_pro, em, [("_Y", f"({nY}, {K}) + _shape", "zeros", Y)]),
    ]
    consts = {"OUTPUTS": tuple_text(model.output_names), "INPUTS": tuple_text(model.input_names),
              "N_OUTPUTS": str(nO), "N_INPUTS": str(nY)}
    return {"doc": _response_doc(model, eom), "constants": consts, "functions": funcs,
            "names": ["output_harmonics", "input_harmonics"]}


def _time_responses(model, eom, prologue):
    """Constants and functions ``output_values(q, qd, t, w, p)`` and ``input_values(t, w, p)``
    of a time-domain module, or None for a model without inputs and outputs."""
    if not model.inputs and not model.outputs:
        return None
    em = Emitter([], list(eom.outputs) + list(eom.inputs))
    red = em.outputs
    nO, nY = len(model.outputs), len(model.inputs)
    O = [(str(j), e) for j, e in enumerate(red[:nO]) if e != 0]
    Y = [(str(j), e) for j, e in enumerate(red[nO:]) if e != 0]
    y_pro = ["    t, w, _p, _shape = _known_inputs(t, w, p)"] + unpack_lines(model.parameter_names, "_p")
    funcs = [
        function_source("output_values", "q, qd, t, w, p", "Outputs at (q, q', t), shape (N_OUTPUTS, *B).", prologue, em,
                  [("_y", f"({nO},) + _shape", "zeros", O)]),
        function_source("input_values", "t, w, p", "Inputs y(t), shape (N_INPUTS, *B).", y_pro, em,
                  [("_u", f"({nY},) + _shape", "zeros", Y)]),
    ]
    consts = {"OUTPUTS": tuple_text(model.output_names), "INPUTS": tuple_text(model.input_names),
              "N_OUTPUTS": str(nO), "N_INPUTS": str(nY), "OUTPUT_DEGREE": repr(output_degree(eom))}
    return {"doc": _response_doc(model, eom), "constants": consts, "functions": funcs,
            "names": ["output_values", "input_values"]}


def write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename (no torn files)."""
    return write_text_atomic(path, text)


def harmonic_list(harmonics):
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
    for H in harmonic_list(harmonics):
        texts.append((user_module_path(model, H, subharmonic, folder),
                      harmonic_module_source(model, H, subharmonic, eom, folder)))
    return write_all(folder, texts, model)


def write_user_module(model: Model, harmonics=None, subharmonic: int = 1, folder=None) -> Path:
    """Generate and write one user module (time-domain if ``harmonics`` is None) into
    ``folder`` (default the user module folder), with the model file beside it."""
    folder = Path(folder) if folder is not None else user_dir()
    if harmonics is None:
        text = time_module_source(model, folder=folder)
    else:
        text = harmonic_module_source(model, harmonics, subharmonic, folder=folder)
    return write_all(folder, [(user_module_path(model, harmonics, subharmonic, folder), text)], model)[0]


def write_all(folder, texts, model):
    from qvsym.model.toml_format import model_to_toml

    try:
        write_atomic(model_file_path(model, folder), model_to_toml(model))
        return [write_atomic(path, text) for path, text in texts]
    except OSError as exc:
        raise GenerationError(
            f"cannot write generated modules to {folder} ({exc.strerror}); name a writable folder with "
            "QVSYM_GENERATED (--generated DIR)"
        ) from None
