"""Machine code for the exact piecewise projection of one model (numba).

For each model and (H, v) a small module is written into the qvsym cache
(``<cache>/piecewise/<stem>_h<H>_<hash>.py``): the generated scalar kernels ``switched_into``
and ``mass_into`` of its switched-force module, the sampling loop, and C entry points
``residual_jacobian`` and ``jacobian_params`` with the signature of the compiled closed form
(:mod:`qvsym.hb.compiled`): ``void f(double *Q, double w, double *p, double *out0, *out1,
*out2)``. The continuation core (:mod:`qvsym.hb.kernel`) calls them by address, so a
piecewise model is traced by the same compiled loop as a polynomial one. numba caches the
machine code next to that module: the compile cost (about 10 s) is paid once per cache, on
the first compiled trace (:meth:`CompiledPiecewise.prepare`); until then, and where numba
cannot build it, the numpy :class:`~qvsym.piecewise.projection.PiecewiseModule` serves.
"""

from __future__ import annotations

import hashlib
import importlib.util
import inspect
import logging
import os
import sys
from pathlib import Path

import numpy as np

__all__ = ["compiled_piecewise", "CompiledPiecewise"]

log = logging.getLogger(__name__)
_CACHE = {}

#: the functions a CompiledPiecewise serves (those of the compiled closed form)
FUNCTIONS = ("residual", "jacobian", "residual_jacobian", "jacobian_params", "velocity_jacobian")

_TEMPLATE = '''"""Compiled piecewise projection of model {model!r} (fingerprint {fingerprint}), H = {H}, v = {v};
written by qvsym.piecewise.compiled, do not edit (rewritten whenever its text would change)."""
# kernel source {kernel_digest}: numba's cache does not see changes of the functions this file
# calls, so their digest is part of this text (and of its file name)
import math  # noqa: F401

import numba
import numpy
import numpy as np
from numba import carray, types

from qvsym.piecewise.kernel import add_jump, project_point

N_DOF, HARMONICS, SUBHARMONIC, M, P, NSW, NT = {n}, {H}, {v}, {M}, {P}, {m}, {T}
K = 2 * HARMONICS + 1
N = K * N_DOF
JUMPS = {jumps}
THETA = 2 * math.pi * np.arange(M) / M
_k = np.arange(1, HARMONICS + 1)
E = np.ones((M, K))
E[:, 1::2], E[:, 2::2] = np.cos(np.outer(THETA, _k)), np.sin(np.outer(THETA, _k))
DE = np.zeros((M, K))
DE[:, 1::2], DE[:, 2::2] = -_k * np.sin(np.outer(THETA, _k)), _k * np.cos(np.outer(THETA, _k))
ETAB = np.exp(-1j * np.outer(THETA, np.arange({dmax} + 1)))
MEMBER = np.array({member}, dtype=np.bool_).reshape(NT, NSW)
JUMP = np.array({jump}, dtype=np.bool_).reshape(NT, NSW)
TERM_DEGREE = np.array({term_degree}, dtype=np.int64)
SWITCH_DEGREE = np.array({switch_degree}, dtype=np.int64)
CAP = 2 * max(int(SWITCH_DEGREE.max()), 1) + 2


{switched_into}

{mass_into}
kernel = numba.njit(cache=True)(switched_into)
mass = numba.njit(cache=True)(mass_into)


@numba.njit(cache=True)
def _state_at(C, th, Om, q, dq, qd):
    n = C.shape[1]
    for i in range(n):
        q[i] = C[0, i]
        dq[i] = 0.0
    for k in range(1, HARMONICS + 1):
        ck, sk = math.cos(k * th), math.sin(k * th)
        for i in range(n):
            q[i] += ck * C[2 * k - 1, i] + sk * C[2 * k, i]
            dq[i] += k * (-sk * C[2 * k - 1, i] + ck * C[2 * k, i])
    for i in range(n):
        qd[i] = dq[i] * Om


@numba.njit(cache=True)
def evaluate(Q, w, p, want, R, J, Jw, Dv, Jp):
    n = N_DOF
    C = Q.reshape((K, n))
    Om = w / SUBHARMONIC
    S = np.empty((NSW, M))
    G = np.empty((NT, n, M))
    GQ = np.empty((NT, n, n, M))
    GV = np.empty((NT, n, n, M))
    GW = np.empty((NT, n, M))
    GP = np.empty((NT, n, P, M))
    s_, sq_, sv_, sw_, sp_ = np.empty(NSW), np.empty((NSW, n)), np.empty((NSW, n)), np.empty(NSW), np.empty((NSW, P))
    g_, gq_, gv_, gw_, gp_ = np.empty((NT, n)), np.empty((NT, n, n)), np.empty((NT, n, n)), np.empty((NT, n)), \\
        np.empty((NT, n, P))
    q, dq, qd = np.empty(n), np.empty(n), np.empty(n)
    for mm in range(M):
        for i in range(n):
            a = 0.0
            b = 0.0
            for k in range(K):
                a += E[mm, k] * C[k, i]
                b += DE[mm, k] * C[k, i]
            q[i] = a
            dq[i] = b
            qd[i] = b * Om
        kernel(q, qd, THETA[mm] / Om, w, p, s_, sq_, sv_, sw_, sp_, g_, gq_, gv_, gw_, gp_)
        for j in range(NSW):
            S[j, mm] = s_[j]
        for t in range(NT):
            for i in range(n):
                G[t, i, mm] = g_[t, i]
                acc = gw_[t, i]
                for j in range(n):
                    GQ[t, i, j, mm] = gq_[t, i, j]
                    GV[t, i, j, mm] = gv_[t, i, j]
                    acc += gv_[t, i, j] * dq[j] / SUBHARMONIC
                GW[t, i, mm] = acc
                for r in range(P):
                    GP[t, i, r, mm] = gp_[t, i, r]
    Mm = np.empty((n, n))
    Mp = np.empty((n, n, P))
    mass(p, Mm, Mp)
    roots = np.empty((NSW, CAP))
    slopes = np.empty((NSW, CAP))
    nroots = np.zeros(NSW, dtype=np.int64)
    project_point(C, Om, SUBHARMONIC, S, G, GQ, GV, GW, GP, Mm, Mp, MEMBER, TERM_DEGREE, SWITCH_DEGREE, ETAB, want,
                  R, J, Jw, Dv, Jp, roots, slopes, nroots)
    if JUMPS and want >= 1:
        gsum = np.empty(n)
        for j in range(NSW):
            for r in range(nroots[j]):
                th = roots[j, r]
                _state_at(C, th, Om, q, dq, qd)
                kernel(q, qd, th / Om, w, p, s_, sq_, sv_, sw_, sp_, g_, gq_, gv_, gw_, gp_)
                for i in range(n):
                    gsum[i] = 0.0
                for t in range(NT):
                    if not JUMP[t, j]:
                        continue
                    prod = 1.0
                    for i2 in range(NSW):
                        if i2 != j and MEMBER[t, i2] and not s_[i2] > 0:
                            prod = 0.0
                    for i in range(n):
                        gsum[i] += prod * g_[t, i]
                add_jump(th, 1.0 / abs(slopes[j, r]), gsum, sq_[j], sv_[j], sw_[j], sp_[j], dq, Om, SUBHARMONIC, K,
                         want, J, Jw, Dv, Jp)
    return nroots.sum()


@numba.njit(cache=True)
def evaluate_batch(Q, w, p, want, R, J, Jw, Dv, Jp):
    """Q (B, N), w (B,), p (B, P); outputs (B, ...)."""
    for b in range(Q.shape[0]):
        evaluate(Q[b], w[b], p[b], want, R[b], J[b], Jw[b], Dv[b], Jp[b])


_SIG = types.void(types.CPointer(types.double), types.double, types.CPointer(types.double),
                  types.CPointer(types.double), types.CPointer(types.double), types.CPointer(types.double))


@numba.cfunc(_SIG, cache=True)
def c_residual_jacobian(Qp, w, pp, o0, o1, o2):
    Dv = np.empty((N, N))
    Jp = np.empty((N, P))
    evaluate(carray(Qp, (N,)), w, carray(pp, (P,)), 1, carray(o0, (N,)), carray(o1, (N, N)), carray(o2, (N,)), Dv,
             Jp)


@numba.cfunc(_SIG, cache=True)
def c_jacobian_params(Qp, w, pp, o0, o1, o2):
    R = np.empty(N)
    J = np.empty((N, N))
    Jw = np.empty(N)
    Dv = np.empty((N, N))
    evaluate(carray(Qp, (N,)), w, carray(pp, (P,)), 2, R, J, Jw, Dv, carray(o0, (N, P)))
'''


class CompiledPiecewise:
    """Compiled entry points of one :class:`~qvsym.piecewise.projection.PiecewiseModule`,
    with the interface of :class:`~qvsym.hb.compiled.CompiledHarmonic`: ``usable(name)``,
    ``address(name)`` (C entry points of ``residual_jacobian`` and ``jacobian_params``) and
    ``residual`` ... ``velocity_jacobian`` with the shapes of the numpy module.

    The machine code is built by :meth:`prepare` (the compiled continuation core calls it):
    numba needs about 10 s for a model the first time (later processes load its cache), which
    a single residual evaluation or a hostile-input check should not pay. Until then
    ``usable`` is False and the numpy projection serves every call."""

    def __init__(self, module):
        self.module, self._mod, self.failure = module, None, None
        self.N, self.P = module.N_UNKNOWNS, len(module.PARAMETERS)

    def __repr__(self):
        return f"CompiledPiecewise({self.module.MODEL!r}, H={self.module.HARMONICS}, v={self.module.SUBHARMONIC})"

    def prepare(self):
        """Build (or load from numba's cache) the machine code; True when it is usable. A
        failure (numba missing, a construct it cannot compile) is kept in ``failure`` and
        logged, and the numpy projection stays in use."""
        if self._mod is None and self.failure is None:
            try:
                self._mod = _compiled(self.module)
            except Exception as exc:  # fallback: numba cannot build it; the numpy path, reason kept in .failure
                self.failure = f"{type(exc).__name__}: {exc}"
                log.debug("qvsym: the piecewise projection of %s runs in numpy (%s)", self.module.MODEL, self.failure)
        return self._mod is not None

    def usable(self, name):
        return self._mod is not None and name in FUNCTIONS

    def address(self, name, batch=False):
        if batch:
            raise KeyError("the piecewise projection has no compiled batch entry point")
        if not self.prepare():
            raise KeyError(f"the piecewise projection is not compiled ({self.failure})")
        return {"residual_jacobian": self._mod.c_residual_jacobian,
                "jacobian_params": self._mod.c_jacobian_params}[name].address

    def _run(self, Q, w, p, want):
        N, P = self.N, self.P
        Q = np.asarray(Q, dtype=float)
        w = np.asarray(w, dtype=float)
        p = np.asarray(p, dtype=float)
        if Q.ndim == 0 or Q.shape[0] != N:
            raise ValueError(f"Q must have shape ({N}, *batch), got {Q.shape}")
        if p.ndim == 0 or p.shape[0] != P:
            raise ValueError(f"p must have shape ({P}, *batch), got {p.shape}")
        shape = np.broadcast_shapes(Q.shape[1:], w.shape, p.shape[1:])
        B = int(np.prod(shape)) if shape else 1
        Qb = np.broadcast_to(Q.reshape(Q.shape + (1,) * (len(shape) + 1 - Q.ndim)), (N,) + shape).reshape(N, B)
        pb = np.broadcast_to(p.reshape(p.shape + (1,) * (len(shape) + 1 - p.ndim)), (P,) + shape).reshape(P, B)
        wb = np.ascontiguousarray(np.broadcast_to(w, shape).reshape(B))
        outs = [np.empty((B, N)), np.empty((B, N, N)), np.empty((B, N)), np.empty((B, N, N)), np.empty((B, N, P))]
        self._mod.evaluate_batch(np.ascontiguousarray(Qb.T), wb, np.ascontiguousarray(pb.T), want, *outs)
        return [np.moveaxis(o, 0, -1).reshape(o.shape[1:] + shape) for o in outs]

    def residual(self, Q, w, p):
        return self._run(Q, w, p, 0)[0]

    def jacobian(self, Q, w, p):
        R, J, Jw, _, _ = self._run(Q, w, p, 1)
        return J, Jw

    def residual_jacobian(self, Q, w, p):
        R, J, Jw, _, _ = self._run(Q, w, p, 1)
        return R, J, Jw

    def jacobian_params(self, Q, w, p):
        return self._run(Q, w, p, 2)[4]

    def velocity_jacobian(self, Q, w, p):
        return self._run(Q, w, p, 1)[3]


def _source(module):
    sw = module.switched
    n, T, m = module.N_DOF, len(module.terms), len(sw.SWITCHES)
    member = [j in S for S in module.terms for j in range(m)]
    jump = [j in S and not module.continuous[t][S.index(j)] for t, S in enumerate(module.terms) for j in range(m)]
    dmax = int(max(max(module.term_degree), max(module.switch_degree)))
    return _TEMPLATE.format(model=module.MODEL, fingerprint=module.FINGERPRINT, H=module.HARMONICS,
                            v=module.SUBHARMONIC, n=n, M=module.samples, P=len(module.PARAMETERS), m=m, T=T,
                            jumps=bool(module.jumps), dmax=dmax, member=member, jump=jump,
                            term_degree=[int(d) for d in module.term_degree],
                            switch_degree=[int(d) for d in module.switch_degree],
                            switched_into=inspect.getsource(sw.switched_into), mass_into=inspect.getsource(sw.mass_into),
                            kernel_digest=_KERNEL_DIGEST)


#: digest of the model-independent kernel the generated modules call (see the template)
_KERNEL_DIGEST = hashlib.sha256(Path(__file__).with_name("kernel.py").read_bytes()).hexdigest()[:16]


def _build(module):
    from qvsym.atomic import write_text_atomic
    from qvsym.codegen.naming import cache_dir

    text = _source(module)
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(cache_dir()) / "piecewise"
    stem = f"{module.switched.__name__.rsplit('.', 1)[-1].split('_piecewise')[0]}_h{module.HARMONICS}"
    path = folder / f"{stem}_nu{module.SUBHARMONIC}_{digest}.py"
    if not path.is_file() or path.read_text() != text:
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, text)
    spec = importlib.util.spec_from_file_location(f"qvsym_piecewise_{path.stem}", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # numba's cache finds functions through their module
    spec.loader.exec_module(mod)
    return mod, digest


def _compiled(module):
    mod, digest = _build(module)
    key = (digest, os.environ.get("QVSYM_CACHE_DIR", ""))
    if key not in _CACHE:
        # compile (or load) the entry points now, so a failure falls back here, not mid-trace
        mod.c_residual_jacobian.address  # noqa: B018
        mod.c_jacobian_params.address  # noqa: B018
        _CACHE[key] = mod
    return _CACHE[key]


def compiled_piecewise(module):
    """The CompiledPiecewise of ``module`` (a PiecewiseModule), built lazily (see
    :meth:`CompiledPiecewise.prepare`), or None where numba is switched off
    (``QVSYM_NO_NUMBA``, ``QVSYM_NO_JIT``)."""
    if os.environ.get("QVSYM_NO_NUMBA") or os.environ.get("QVSYM_NO_JIT"):
        return None
    return CompiledPiecewise(module)
