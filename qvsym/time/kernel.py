"""Compiled Newmark kernel: the scheme of :mod:`qvsym.time.newmark`, one trajectory per loop, in numba.

The model's generated scalar kernel ``force_and_tangents_into(q, qd, t, w, p, f, K, C)`` is
plain Python on floats. For each model a small module is written into the qvsym cache
(``<cache>/newmark/<model>_newmark_<hash>.py``: that function's source, ``numba.njit`` of it,
and the driver loop below); the driver runs every trajectory of the batch step by step, with
the same Newton iteration, divergence tests, Poincare sampling, DFT and storage as the numpy
engine. Trajectories run one after the other (``parallel=True`` spreads them over the cores
with ``numba.prange``; sweeps parallelise over processes instead).

numba caches the machine code next to that module (``cache=True``), so the compile cost
(about 2-4 s per model here) is paid once per cache, not per process;
:func:`compile_seconds` reports what was spent in this process. When numba is missing, or
the model's kernel does not compile (for example Max/Min terms), :func:`get_kernel` returns
None and the reason, and :mod:`qvsym.time.newmark` falls back to numpy. Set ``QVSYM_NO_NUMBA=1``
to force the numpy engine.
"""

from __future__ import annotations

import ast
import hashlib
import os
import sys
import time
from pathlib import Path

import numpy as np

__all__ = ["available", "get_kernel", "run", "compile_seconds", "numba_source", "kernel_module_text", "PRELUDE_SOURCE", "STEP_SOURCE"]

_KERNELS = {}
_COMPILE = {}


def available():
    """(True, "") if numba imports, else (False, why)."""
    if os.environ.get("QVSYM_NO_NUMBA"):
        return False, "QVSYM_NO_NUMBA is set"
    try:
        import numba  # noqa: F401
    except Exception as exc:  # fallback: ImportError or a broken install; the reason is returned to the caller
        return False, f"numba is not importable ({type(exc).__name__})"
    return True, ""


def compile_seconds(model=None):
    """Seconds spent compiling kernels (for one model's fingerprint, or all)."""
    if model is None:
        return float(sum(_COMPILE.values()))
    return float(sum(v for k, v in _COMPILE.items() if k[0] == model.fingerprint))


def get_kernel(model, tm, parallel=False):
    """The compiled kernel of ``model`` (time module ``tm``), or (None, why not)."""
    ok, why = available()
    if not ok:
        return None, why
    key = (model.fingerprint, bool(parallel))
    if key in _KERNELS:
        return _KERNELS[key]
    t0 = time.perf_counter()
    result = None
    for attempt in range(2):
        try:
            kernel = _build(model, tm, parallel)
            _warm_up(kernel, tm, model)
            result = (kernel, "")
            break
        except Exception as exc:  # fallback: numba typing/lowering errors: numpy, the reason returned with it
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            result = (None, f"the model's force kernel does not compile with numba "
                            f"({type(exc).__name__}: {msg[:120]})")
            # A stale or foreign entry of numba's on-disk cache (seen: an index whose
            # environment names a module '<dynamic>') fails to load; drop this model's cache
            # files and compile once more from source before falling back to numpy.
            if attempt == 0 and not _purge_cache(model):
                break
    _COMPILE[key] = time.perf_counter() - t0
    _KERNELS[key] = result
    return result


def _purge_cache(model):
    """Delete numba's cache files of ``model``'s kernel modules; True if any were removed."""
    from qvsym.codegen.naming import cache_dir

    folder = Path(cache_dir()) / "newmark" / "__pycache__"
    removed = False
    for f in folder.glob(f"{model.module_stem}_newmark_*"):
        try:
            f.unlink()
            removed = True
        except OSError:  # fallback: not removed: no second compile; the numba error is returned as it is
            pass
    for name in [m for m in sys.modules if m.startswith(f"qvsym_newmark_{model.module_stem}_")]:
        del sys.modules[name]
    return removed


_COMPARE = {"less": ast.Lt, "less_equal": ast.LtE, "greater": ast.Gt, "greater_equal": ast.GtE, "equal": ast.Eq,
            "not_equal": ast.NotEq}


class _ForNumba(ast.NodeTransformer):
    """Rewrite the numpy forms SymPy prints for non-smooth terms into scalar code numba
    compiles: ``functools.reduce(numpy.maximum, [a, b])`` (Max, Min) into nested
    ``_maximum(a, b)``, ``numpy.select(conditions, values, default)`` (Heaviside,
    Piecewise) into nested conditional expressions, ``numpy.less(a, b)`` and the other
    comparison ufuncs into comparisons. Everything else (abs, numpy.sign, numpy.cos, ...) is
    left as it is: numba compiles it."""

    @staticmethod
    def _numpy(node, name=None):
        return (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == "numpy"
                and (name is None or node.attr == name))

    def visit_Call(self, node):
        node = self.generic_visit(node)
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "functools" and \
                f.attr == "reduce" and len(node.args) == 2 and isinstance(node.args[1], (ast.List, ast.Tuple)):
            op = node.args[0]
            if self._numpy(op) and op.attr in ("maximum", "minimum") and node.args[1].elts:
                helper = "_maximum" if op.attr == "maximum" else "_minimum"
                items = list(node.args[1].elts)
                out = items[0]
                for item in items[1:]:
                    out = ast.Call(func=ast.Name(id=helper, ctx=ast.Load()), args=[out, item], keywords=[])
                return out
        if self._numpy(f, "select") and len(node.args) >= 2 and all(isinstance(a, (ast.List, ast.Tuple))
                                                                    for a in node.args[:2]):
            default = node.args[2] if len(node.args) > 2 else next(
                (k.value for k in node.keywords if k.arg == "default"), ast.Constant(0.0))
            out = default
            for cond, value in reversed(list(zip(node.args[0].elts, node.args[1].elts))):
                out = ast.IfExp(test=cond, body=value, orelse=out)
            return out
        if self._numpy(f) and f.attr in _COMPARE and len(node.args) == 2:
            return ast.Compare(left=node.args[0], ops=[_COMPARE[f.attr]()], comparators=[node.args[1]])
        if self._numpy(f, "heaviside") and len(node.args) == 2:
            x, h = node.args
            return ast.IfExp(test=ast.Compare(left=x, ops=[ast.Lt()], comparators=[ast.Constant(0.0)]),
                             body=ast.Constant(0.0),
                             orelse=ast.IfExp(test=ast.Compare(left=x, ops=[ast.Eq()], comparators=[ast.Constant(0.0)]),
                                              body=h, orelse=ast.Constant(1.0)))
        return node

    def visit_Attribute(self, node):
        if self._numpy(node, "nan"):
            return ast.Attribute(value=ast.Name(id="math", ctx=ast.Load()), attr="nan", ctx=ast.Load())
        return self.generic_visit(node)


def numba_source(source):
    """The generated scalar kernel ``force_and_tangents_into`` rewritten for numba (see
    :class:`_ForNumba`); for a polynomial model the text is unchanged in meaning."""
    import textwrap

    tree = ast.parse(textwrap.dedent(source))
    tree = ast.fix_missing_locations(_ForNumba().visit(tree))
    return ast.unparse(tree) + "\n"


def kernel_module_text(header, force, parallel, n_dof, driver):
    """The text of a Newmark kernel module: ``header`` (its docstring), :data:`PRELUDE_SOURCE`
    with the model's ``force`` kernel (as :func:`numba_source` gives it), then ``driver``, whose
    line ``NEWMARK_STEP`` becomes :data:`STEP_SOURCE`; ``N_DOF`` is written as ``n_dof``."""
    prelude = PRELUDE_SOURCE.format(force=force, parallel=bool(parallel),
                                    prange="numba.prange" if parallel else "range")
    if _STEP_LINE not in driver:
        raise ValueError("the driver loop has no NEWMARK_STEP line")
    return (header + prelude + driver.replace(_STEP_LINE, STEP_SOURCE)).replace("N_DOF", str(int(n_dof)))


def _build(model, tm, parallel):
    """Write (once) and import the kernel module of ``model``; numba caches its machine code
    next to it, so later processes load instead of compiling."""
    import importlib.util
    import inspect

    from qvsym.atomic import write_text_atomic
    from qvsym.codegen.naming import cache_dir

    force = numba_source(inspect.getsource(tm.force_and_tangents_into))
    text = kernel_module_text(_MODULE_TEMPLATE.format(model=model.name, fingerprint=model.fingerprint), force,
                              parallel, model.n_dof, _KERNEL_SOURCE)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(cache_dir()) / "newmark"
    path = folder / f"{model.module_stem}_newmark_{digest}.py"
    if not path.is_file() or path.read_text() != text:
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, text)
    spec = importlib.util.spec_from_file_location(f"qvsym_newmark_{model.module_stem}_{digest}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # numba's cache locates functions through their module
    spec.loader.exec_module(mod)
    return mod.kernel


_STEP_LINE = "            NEWMARK_STEP\n"

_MODULE_TEMPLATE = '''"""Newmark kernel of model {model!r} (fingerprint {fingerprint}), written by qvsym.time.kernel;
do not edit (it is rewritten whenever its text would change)."""
'''

# What both Newmark kernel modules (this one and qvsym.vehicle.road_kernel's) are made of, as
# text: one source, and the step is written into each driver loop rather than called, because a
# called step (even inlined by numba) runs the quarter-vehicle kernel at half the speed.
PRELUDE_SOURCE = '''import functools  # noqa: F401  (Max/Min terms)
import math  # noqa: F401

import numba
import numpy
import numpy as np

PARALLEL = {parallel}
prange = {prange}


@numba.njit(cache=True)
def _maximum(a, b):  # numpy.maximum on floats: NaN wins
    if a != a or b != b:
        return math.nan
    return a if a >= b else b


@numba.njit(cache=True)
def _minimum(a, b):  # numpy.minimum on floats: NaN wins
    if a != a or b != b:
        return math.nan
    return a if a <= b else b


{force}

fat = numba.njit(cache=True)(force_and_tangents_into)


@numba.njit(cache=True)
def lin_solve(A, r, x, n):
    # Gaussian elimination with partial pivoting on a copy; x = A^-1 r
    if n == 1:
        x[0] = r[0] / A[0, 0]
        return
    W = A.copy()
    y = r.copy()
    for c in range(n):
        piv = c
        big = abs(W[c, c])
        for i in range(c + 1, n):
            if abs(W[i, c]) > big:
                big = abs(W[i, c])
                piv = i
        if piv != c:
            for j in range(n):
                tmp = W[c, j]
                W[c, j] = W[piv, j]
                W[piv, j] = tmp
            tmp = y[c]
            y[c] = y[piv]
            y[piv] = tmp
        d = W[c, c]
        for i in range(c + 1, n):
            m = W[i, c] / d
            if m != 0.0:
                for j in range(c, n):
                    W[i, j] -= m * W[c, j]
                y[i] -= m * y[c]
    for i in range(n - 1, -1, -1):
        s = y[i]
        for j in range(i + 1, n):
            s -= W[i, j] * x[j]
        x[i] = s / W[i, i]


'''

STEP_SOURCE = '''            for i in range(n):
                qs[i] = q[i] + dt * v[i] + h1 * a[i]
                vs[i] = v[i] + h2 * a[i]
                qn[i] = q[i] + dt * v[i] + h3 * a[i]
            conv = False
            for it in range(max_iter):
                for i in range(n):
                    an[i] = (qn[i] - qs[i]) * c0
                    vn[i] = vs[i] + h4 * an[i]
                fat(qn, vn, t, w, pb, f, K, C)
                for i in range(n):
                    res = f[i]
                    for j in range(n):
                        res += Mb[i, j] * an[j]
                        Kt[i, j] = K[i, j] + c1 * C[i, j] + c0 * Mb[i, j]
                    r[i] = -res
                if n == 1:
                    dq[0] = r[0] / Kt[0, 0]
                else:
                    lin_solve(Kt, r, dq, n)
                nit += 1
                dmax = 0.0
                qmax = 0.0
                vmax = 0.0
                for i in range(n):
                    qn[i] += dq[i]
                    dmax = max(dmax, abs(dq[i]))
                    qmax = max(qmax, abs(qn[i]))
                    vmax = max(vmax, abs(vn[i]))
                if dmax <= tol * (qmax + dt * vmax):
                    conv = True
                    break
                if not (dmax < np.inf):
                    break
            finite = True
            big = 0.0
            for i in range(n):
                an[i] = (qn[i] - qs[i]) * c0
                vn[i] = vs[i] + h4 * an[i]
                q[i] = qn[i]
                v[i] = vn[i]
                a[i] = an[i]
                if not (abs(q[i]) < np.inf and abs(v[i]) < np.inf):
                    finite = False
                elif abs(q[i]) > big:
                    big = abs(q[i])
'''

_KERNEL_SOURCE = '''@numba.njit(cache=True, parallel=PARALLEL)
def kernel(q0, v0, omega, p, M, S, total, transient_step, beta, gamma, bound, tol, max_iter,
           decimate, n_stored, store_first, dft_first, n_dft, vS, H, cos_t, sin_t,
           out_q, out_v, poincare, coef, max_abs, dense_q, dense_qd, fail_step, failure,
           iters, steps):
    n = N_DOF  # a literal, written per model: the loops over coordinates unroll
    B = q0.shape[1]
    P = p.shape[0]
    dft_last = dft_first + n_dft
    for b in prange(B):
        q = np.empty(n)
        v = np.empty(n)
        a = np.empty(n)
        qs = np.empty(n)
        vs = np.empty(n)
        qn = np.empty(n)
        vn = np.empty(n)
        an = np.empty(n)
        f = np.empty(n)
        r = np.empty(n)
        dq = np.empty(n)
        K = np.empty((n, n))
        C = np.empty((n, n))
        Kt = np.empty((n, n))
        Mb = np.empty((n, n))
        pb = np.empty(P)
        acc = np.zeros((n, 2 * H + 1))
        # the DFT window summed by phase (one add per step), the DFT of the sums at the end; with
        # H = 0 only the mean is wanted: one bin, the plain sum
        hb = 1 if H > 0 else 0
        bins = np.zeros((n, vS if H > 0 else 1))
        for i in range(P):
            pb[i] = p[i, b]
        for i in range(n):
            q[i] = q0[i, b]
            v[i] = v0[i, b]
            for j in range(n):
                Mb[i, j] = M[i, j, b]
        w = omega[b]
        dt = 2.0 * np.pi / (w * S)
        c0 = 1.0 / (beta * dt * dt)
        c1 = gamma / (beta * dt)
        h1 = dt * dt * (0.5 - beta)
        h2 = dt * (1.0 - gamma)
        h3 = 0.5 * dt * dt
        h4 = gamma * dt
        fat(q, v, 0.0, w, pb, f, K, C)
        for i in range(n):
            r[i] = -f[i]
        lin_solve(Mb, r, a, n)
        # step 0 records
        sidx = 0                 # next dense sample, stored at step next_store
        next_store = store_first
        if n_stored > 0 and store_first == 0:
            for i in range(n):
                dense_q[i, 0, b] = q[i]
                dense_qd[i, 0, b] = v[i]
            sidx = 1
            next_store = decimate
        if transient_step == 0:
            for i in range(n):
                poincare[i, 0, b] = q[i]
                poincare[n + i, 0, b] = v[i]
        if dft_first == 0:
            for i in range(n):
                bins[i, 0] += q[i]
        nit = 0
        mx = np.zeros(n)
        code = 0
        last = 0
        phase = 0       # s mod S, kept by counting (no division per step)
        period = 0      # s // S
        jdft = 0        # s mod vS
        for s in range(1, total + 1):
            t = s * dt
            phase += 1
            if phase == S:
                phase = 0
                period += 1
            jdft += 1
            if jdft == vS:
                jdft = 0
            NEWMARK_STEP
            last = s
            if not finite:
                code = 1
            elif not conv:
                code = 3
            elif big > bound:
                code = 2
            if code != 0:
                break
            if s > transient_step:
                for i in range(n):
                    if abs(q[i]) > mx[i]:
                        mx[i] = abs(q[i])
            if s >= dft_first and s < dft_last:
                for i in range(n):
                    bins[i, jdft * hb] += q[i]
            if s == next_store and sidx < n_stored:
                for i in range(n):
                    dense_q[i, sidx, b] = q[i]
                    dense_qd[i, sidx, b] = v[i]
                sidx += 1
                next_store += decimate
            if phase == 0 and s >= transient_step:
                kk = period - transient_step // S
                for i in range(n):
                    poincare[i, kk, b] = q[i]
                    poincare[n + i, kk, b] = v[i]
        for i in range(n):
            for j in range(bins.shape[1]):
                acc[i, 0] += bins[i, j]
                for k in range(1, H + 1):
                    acc[i, 2 * k - 1] += bins[i, j] * cos_t[j, k]
                    acc[i, 2 * k] += bins[i, j] * sin_t[j, k]
            for k in range(2 * H + 1):
                coef[i, k, b] = acc[i, k]
        iters[b] = nit
        steps[b] = last
        if code != 0:
            fail_step[b] = last
            failure[b] = code
            for i in range(n):
                max_abs[i, b] = np.nan
        else:
            for i in range(n):
                out_q[i, b] = q[i]
                out_v[i, b] = v[i]
                max_abs[i, b] = mx[i]

'''


def _warm_up(kernel, tm, model):
    from qvsym.time.plan import NewmarkPlan

    n = model.n_dof
    plan = NewmarkPlan(4, 1, 0, 0.25, 0.5, 1e6, 1e-10, 5, 1, "all", 1, 1)
    p = np.array(model.parameter_vector(), dtype=float)[:, None]
    run(kernel, tm, plan, np.ones(1), np.zeros((n, 1)), np.zeros((n, 1)), p)


def run(kernel, tm, plan, omega, q0, v0, p):
    """Run ``kernel`` on a prepared batch; returns the raw output dict of the engines."""
    from qvsym.time.plan import empty_outputs

    n, B = q0.shape
    out = empty_outputs(n, B, plan)
    M = np.asarray(tm.mass(p), dtype=float).reshape(n, n, B)
    cos_t, sin_t = plan.trig_table()
    S = plan.steps_per_period
    coef = np.zeros((n, 2 * plan.max_harmonic + 1, B))
    iters = np.zeros(B, dtype=np.int64)
    steps = np.zeros(B, dtype=np.int64)
    n_dft = (plan.periods - plan.dft_start) * S
    def c(x):
        return np.require(x, dtype=float, requirements=["C", "W"])

    kernel(c(q0), c(v0), c(omega), c(p), c(M), S, plan.total_steps, plan.transient * S, plan.beta, plan.gamma,
           plan.bound, plan.tol, plan.max_iter, plan.decimate, plan.n_stored, plan.store_first, plan.dft_start * S,
           n_dft,
           plan.subharmonic * S, plan.max_harmonic, cos_t, sin_t, out["q"], out["qd"], out["poincare"],
           coef, out["max_abs"], out["dense_q"], out["dense_qd"], out["fail_step"], out["failure"],
           iters, steps)
    scale = np.full(2 * plan.max_harmonic + 1, 2.0 / n_dft)
    scale[0] = 1.0 / n_dft
    coef *= scale[None, :, None]
    coef[..., out["fail_step"] >= 0] = np.nan
    out["coef"] = coef
    out["iterations"] = int(iters.sum())
    out["steps"] = int(steps.sum())
    return out
