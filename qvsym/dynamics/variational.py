"""RK4 integration of a model's motion together with its variational (tangent) equations.

For a model ``M q'' + f(q, q', t, w; p) = 0`` the state is y = [q, q'] (2n) and::

    y' = [q', -M^-1 f]            Y' = J Y,   J = [[0, I], [-M^-1 K, -M^-1 C]]

with K = df/dq and C = df/dq' from the generated time module (``force_and_tangents``). Both
are integrated with the classical fixed-step Runge-Kutta method (RK4, a whole number of steps
per forcing period, so that stroboscopic Poincare samples fall on steps). The tangent Y is
either re-orthonormalised every few steps (Y = Q R, modified Gram-Schmidt, log |R_ii|
accumulated: the Lyapunov exponents of :mod:`qvsym.dynamics.lyapunov`) or carried unchanged
(``monodromy=True``): then it is the exact derivative of the RK4 period map, the monodromy
matrix that Newton shooting and the Floquet multipliers of :mod:`qvsym.dynamics.shooting` use.

The numba engine writes a small module per model into the qvsym cache (the generated scalar
kernel ``force_and_tangents_into`` and the right-hand side ``deriv`` of state and tangent, both
shared with the compiled monodromy of :mod:`qvsym.hb.monodromy`, which writes the module, and
the RK4 loop below) and compiles it with ``numba.njit(cache=True, nogil=True)``: the machine code is compiled once per cache, not
once per process, and a compiled call releases the GIL (a sweep worker's watcher thread
keeps running during it). Without numba, or for a model whose kernel does not compile, a
batched numpy path with the same arithmetic runs instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError
from qvsym.hb.monodromy import variational_module
from qvsym.time.kernel import available as numba_available

__all__ = ["VariationalRun", "integrate_variational", "DEFAULT_BOUND", "initial_state", "perturbed_copies",
           "gram_schmidt", "rk4_tangent_step"]

#: default divergence bound on |q| and |q'| (SI units), as Newmark's
DEFAULT_BOUND = 1e6


@dataclass(frozen=True)
class VariationalRun:
    """Raw output of :func:`integrate_variational`.

    Attributes
    ----------
    poincare : ndarray (2n, K, B)
        [q, q'] at t0 + k T, k = 1..K (NaN after a divergence).
    logs : ndarray (2n, K, B)
        log |R_ii| summed over each period (zeros without tangents or with ``monodromy``).
    final : ndarray (2n, B)
        State at the end (NaN if diverged).
    diverged : ndarray (B,) bool
    diverged_period : ndarray (B,) int
        Index of the period in which the state left the bound (-1 if it did not).
    t_end : float
        Time at the end, s.
    dense : ndarray (2n, K * record, B)
        States at ``record`` equally spaced instants per period (the last of each period is
        the Poincare sample); empty without ``record``.
    tangent : ndarray (2n, 2n, B) or None
        The tangent at the end: the monodromy matrix of the K-period map with ``monodromy``,
        the orthonormal basis Q of the last re-orthonormalisation otherwise (None without
        tangents). Pass it back as ``tangent0`` to continue a run exactly.
    """

    poincare: np.ndarray
    logs: np.ndarray
    final: np.ndarray
    diverged: np.ndarray
    diverged_period: np.ndarray
    t_end: float
    dense: np.ndarray
    tangent: np.ndarray | None = None


# ----------------------------------------------------------------- numpy building blocks

def gram_schmidt(Y):
    """Modified Gram-Schmidt of the columns of Y (d, d, B): returns Q (d, d, B), log|R_ii| (d, B)."""
    d = Y.shape[1]
    Q = np.array(Y, dtype=float, copy=True)
    logs = np.empty((d,) + Y.shape[2:])
    for j in range(d):
        for i in range(j):
            r = np.sum(Q[:, i] * Q[:, j], axis=0)
            Q[:, j] -= r * Q[:, i]
        nrm = np.sqrt(np.sum(Q[:, j] ** 2, axis=0))
        with np.errstate(divide="ignore"):
            logs[j] = np.log(nrm)
        Q[:, j] /= np.where(nrm > 0, nrm, 1.0)
    return Q, logs


def rk4_tangent_step(fun, t, y, Y, dt):
    """One RK4 step of y' = F(t, y), Y' = J(t, y) Y; ``fun(t, y) -> (F (d,B), J (d,d,B))``."""
    def stage(tt, yy, YY):
        F, J = fun(tt, yy)
        return F, np.einsum("ijb,jkb->ikb", J, YY)

    h = 0.5 * dt
    k1, K1 = stage(t, y, Y)
    k2, K2 = stage(t + h, y + h * k1, Y + h * K1)
    k3, K3 = stage(t + h, y + h * k2, Y + h * K2)
    k4, K4 = stage(t + dt, y + dt * k3, Y + dt * K3)
    return (y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4),
            Y + dt / 6.0 * (K1 + 2 * K2 + 2 * K3 + K4))


# ----------------------------------------------------------------- the compiled engine

# The loop of the compiled engine, one trajectory after the other, with work arrays allocated
# once per trajectory.
_RUNNER_SOURCE = '''@numba.njit(cache=True, nogil=True, inline="always")
def stage_state(y, Y, c, k, Kt, tangent, ys, Ys):
    """ys = y + c k and (if tangent) Ys = Y + c Kt."""
    for i in range(D):
        ys[i] = y[i] + c * k[i]
        if tangent:
            for j in range(D):
                Ys[i, j] = Y[i, j] + c * Kt[i, j]


@numba.njit(cache=True, nogil=True)
def rk4_step(y, Y, t, dt, w, p, Minv, tangent, k1, k2, k3, k4, ys, K1, K2, K3, K4, Ys, q, qd, f, K, C):
    """One RK4 step of the state y (d,) and (if tangent) the tangent Y (d, d), in place;
    k1..k4, ys (d,) and K1..K4, Ys (d, d) are work arrays."""
    h = 0.5 * dt
    deriv(y, t, w, p, Minv, Y, tangent, q, qd, f, K, C, k1, K1)
    stage_state(y, Y, h, k1, K1, tangent, ys, Ys)
    deriv(ys, t + h, w, p, Minv, Ys, tangent, q, qd, f, K, C, k2, K2)
    stage_state(y, Y, h, k2, K2, tangent, ys, Ys)
    deriv(ys, t + h, w, p, Minv, Ys, tangent, q, qd, f, K, C, k3, K3)
    stage_state(y, Y, dt, k3, K3, tangent, ys, Ys)
    deriv(ys, t + dt, w, p, Minv, Ys, tangent, q, qd, f, K, C, k4, K4)
    for i in range(D):
        y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        if tangent:
            for j in range(D):
                Y[i, j] += dt / 6.0 * (K1[i, j] + 2.0 * K2[i, j] + 2.0 * K3[i, j] + K4[i, j])


@numba.njit(cache=True, nogil=True)
def orthonormalise(Y, logs, k, b):
    """Modified Gram-Schmidt of the columns of Y in place; adds log|R_jj| to logs[j, k, b]."""
    d = D
    for j in range(d):
        for i2 in range(j):
            r = 0.0
            for i in range(d):
                r += Y[i, i2] * Y[i, j]
            for i in range(d):
                Y[i, j] -= r * Y[i, i2]
        nrm = 0.0
        for i in range(d):
            nrm += Y[i, j] * Y[i, j]
        nrm = math.sqrt(nrm)
        logs[j, k, b] += math.log(nrm)
        for i in range(d):
            Y[i, j] /= nrm


@numba.njit(cache=True, nogil=True)
def trajectory(b, y0, Y0, t0, dt, spp, periods, renorm, w, p, Minv, tangent, monodromy, bound, record,
               poincare, logs, dense, final, Yend):
    """One member of the batch; returns the period in which it diverged (-1: it did not)."""
    d = D
    n = N
    every = spp // record if record > 0 else spp + 1
    k1, k2, k3, k4, ys = np.zeros(d), np.zeros(d), np.zeros(d), np.zeros(d), np.zeros(d)
    K1, K2, K3, K4 = np.zeros((d, d)), np.zeros((d, d)), np.zeros((d, d)), np.zeros((d, d))
    Ys = np.zeros((d, d))
    q = np.zeros(n)
    qd = np.zeros(n)
    f = np.zeros(n)
    K = np.zeros((n, n))
    C = np.zeros((n, n))
    y = y0[:, b].copy()
    Y = Y0[:, :, b].copy()
    for k in range(periods):
        for s in range(spp):
            rk4_step(y, Y, t0 + (k * spp + s) * dt, dt, w, p, Minv, tangent, k1, k2, k3, k4, ys, K1, K2, K3, K4,
                     Ys, q, qd, f, K, C)
            for i in range(d):
                if not (abs(y[i]) <= bound):
                    return k
            if record > 0 and (s + 1) % every == 0:
                for i in range(d):
                    dense[i, k * record + (s + 1) // every - 1, b] = y[i]
            if tangent and not monodromy and ((s + 1) % renorm == 0 or s + 1 == spp):
                orthonormalise(Y, logs, k, b)
        for i in range(d):
            poincare[i, k, b] = y[i]
    for i in range(d):
        final[i, b] = y[i]
        for j in range(d):
            Yend[i, j, b] = Y[i, j]
    return -1


@numba.njit(cache=True, nogil=True)
def run(y0, Y0, t0, dt, spp, periods, renorm, w, P, Minv, tangent, monodromy, bound, record):
    d, B = y0.shape
    dense = np.full((d, periods * record if record > 0 else 0, B), np.nan)
    poincare = np.full((d, periods, B), np.nan)
    logs = np.zeros((d, periods, B))
    final = np.full((d, B), np.nan)
    Yend = np.full((d, d, B), np.nan)
    diverged = np.zeros(B, dtype=np.bool_)
    dper = np.full(B, -1, dtype=np.int64)
    for b in range(B):
        p = P[:, b].copy()
        k = trajectory(b, y0, Y0, t0, dt, spp, periods, renorm, w[b], p, Minv, tangent, monodromy, bound,
                       record, poincare, logs, dense, final, Yend)
        if k >= 0:
            diverged[b] = True
            dper[b] = k
    return poincare, logs, final, diverged, dper, dense, Yend
'''

_RUNNERS = {}


def _runner_for(model, time_module):
    """The compiled runner of ``model`` (written into the qvsym cache once), or None."""
    key = (model.fingerprint, getattr(time_module, "FINGERPRINT", None))
    if key in _RUNNERS:
        return _RUNNERS[key]
    runner = None
    if numba_available()[0] and getattr(time_module, "STATE_DEGREE", None) is not None:
        try:
            runner = variational_module(model, time_module, _RUNNER_SOURCE, "variational").run
        except Exception:  # pragma: no cover  # fallback: numba cannot compile the kernel: numpy path, same result
            runner = None
    _RUNNERS[key] = runner
    return runner


def _numpy_run(time_module, y0, Y0, t0, dt, spp, periods, renorm, w, P, Minv, tangent, monodromy, bound,
               record):
    n = int(time_module.N_DOF)
    d = 2 * n
    B = y0.shape[1]

    def fun(t, yy):
        q, qd = yy[:n], yy[n:]
        f, K, C = time_module.force_and_tangents(q, qd, t, w, P)
        F = np.concatenate([qd, -np.einsum("ij,jb->ib", Minv, f)], axis=0)
        if not tangent:
            return F, None
        J = np.zeros((d, d, B))
        J[:n, n:] = np.eye(n)[:, :, None]
        J[n:, :n] = -np.einsum("il,ljb->ijb", Minv, K)
        J[n:, n:] = -np.einsum("il,ljb->ijb", Minv, C)
        return F, J

    def step(t, y, Y):
        if tangent:
            return rk4_tangent_step(fun, t, y, Y, dt)
        h = 0.5 * dt
        k1 = fun(t, y)[0]
        k2 = fun(t + h, y + h * k1)[0]
        k3 = fun(t + h, y + h * k2)[0]
        k4 = fun(t + dt, y + dt * k3)[0]
        return y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), Y

    y = np.array(y0, dtype=float)
    Y = np.array(Y0, dtype=float) if tangent else None
    poincare = np.full((d, periods, B), np.nan)
    logs = np.zeros((d, periods, B))
    diverged = np.zeros(B, dtype=bool)
    dper = np.full(B, -1, dtype=np.int64)
    every = spp // record if record > 0 else spp + 1
    dense = np.full((d, periods * record if record > 0 else 0, B), np.nan)
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(periods):
            for s in range(spp):
                y, Y = step(t0 + (k * spp + s) * dt, y, Y)
                if record > 0 and (s + 1) % every == 0:
                    dense[:, k * record + (s + 1) // every - 1] = np.where(diverged, np.nan, y)
                if tangent and not monodromy and ((s + 1) % renorm == 0 or s + 1 == spp):
                    Y, lg = gram_schmidt(Y)
                    logs[:, k] += np.where(np.isfinite(lg), lg, 0.0)
            bad = ~np.all(np.abs(y) <= bound, axis=0) & ~diverged
            dper[bad] = k
            diverged |= bad
            if diverged.any():
                y[:, diverged] = 0.0
                if tangent:
                    Y[:, :, diverged] = np.eye(d)[:, :, None]
            poincare[:, k] = np.where(diverged, np.nan, y)
    final = np.where(diverged, np.nan, y)
    logs[:, :, diverged] = 0.0
    Yend = np.full((d, d, B), np.nan) if Y is None else np.where(diverged[None, None, :], np.nan, Y)
    return poincare, logs, final, diverged, dper, dense, Yend


def _batch_inputs(model, tm, omega, y0, params, tangent0):
    """Checked (omega (B,), y0 (d, B), P (P, B), Minv (n, n), Y0 (d, d, B))."""
    n = int(tm.N_DOF)
    d = 2 * n
    y0 = np.asarray(y0, dtype=float)
    if y0.ndim == 1:
        y0 = y0[:, None]
    if y0.shape[0] != d:
        raise InputError(f"initial state must have {d} entries [q, q'] for {model.name}, got {y0.shape[0]}")
    omega = np.asarray(omega, dtype=float)
    B = int(np.broadcast_shapes(omega.shape, y0.shape[1:])[0]) if omega.ndim else y0.shape[1]
    if omega.ndim == 0:
        omega = np.full(B, float(omega))
    if not np.all(np.isfinite(omega)) or np.any(omega <= 0):
        raise InputError("omega must be positive and finite (rad/s)")
    if np.unique(omega).size != 1:
        raise InputError("integrate_variational: one omega per call (the steps must line up); "
                         "call once per frequency")
    y0 = np.ascontiguousarray(np.broadcast_to(y0, (d, B)))
    P = np.asarray(model.parameter_vector() if params is None else params, dtype=float)
    if P.ndim == 1:
        P = np.repeat(P[:, None], B, axis=1)
    P = np.ascontiguousarray(np.broadcast_to(P, (P.shape[0], B)))
    masses = tm.mass(P[:, 0])
    if P.shape[1] > 1 and not np.allclose(tm.mass(P), masses[:, :, None]):
        raise InputError("integrate_variational: the mass matrix must be the same for the whole batch")
    Minv = np.ascontiguousarray(np.linalg.inv(masses))
    if tangent0 is None:
        Y0 = np.repeat(np.eye(d)[:, :, None], B, axis=2)
    else:
        Y0 = np.asarray(tangent0, dtype=float)
        if Y0.ndim == 2:
            Y0 = np.repeat(Y0[:, :, None], B, axis=2)
        if Y0.shape != (d, d, B) or not np.all(np.isfinite(Y0)):
            raise InputError(f"tangent0 must be a finite array of shape ({d}, {d}) or ({d}, {d}, {B})")
    return omega, y0, P, Minv, np.ascontiguousarray(Y0)


def integrate_variational(model, omega, y0, t0=0.0, periods=100, steps_per_period=128,
                          params=None, tangent=True, renorm_per_period=8, bound=None,
                          backend="auto", record=0, monodromy=False, tangent0=None, time_module=None):
    """RK4 over whole forcing periods, with (optionally) the tangent flow.

    Parameters
    ----------
    model : Model or preset name
    omega : float or array (B,)
        Exciter frequency, rad/s (T = 2 pi / omega); one value per call.
    y0 : array (2n,) or (2n, B)
        Initial states [q, q'] at t0 (SI).
    t0 : float
        Start time, s; should be a multiple of T so samples are stroboscopic at phase 0.
    periods, steps_per_period : int
        Forcing periods to integrate and RK4 steps per period.
    params : None, array (P,) or (P, B)
        Parameter values in ``model.parameter_names`` order (default: the model's).
    tangent : bool
        Also integrate the variational equations.
    renorm_per_period : int
        QR re-orthonormalisations per period (accumulated in ``logs``).
    bound : float
        A trajectory whose |q| or |q'| exceeds it is marked diverged (default 1e6).
    backend : "auto" | "numba" | "numpy"
    record : int
        Dense samples per period to keep (0: none); must divide ``steps_per_period``.
    monodromy : bool
        Carry the tangent without re-orthonormalising: ``tangent`` of the result is then the
        Jacobian of the ``periods``-period RK4 map (implies ``tangent``).
    tangent0 : array (2n, 2n) or (2n, 2n, B), optional
        Initial tangent (default the identity), e.g. the ``tangent`` of a previous run.
    time_module : module, optional
        The model's generated time module (``qvsym.time_domain(model)``) when the caller holds
        it already (repeated short runs: settling windows, Newton iterations).

    Returns
    -------
    VariationalRun
    """
    from qvsym.codegen.loader import time_domain
    from qvsym.model.catalog import load_model

    model = load_model(model)
    tm = time_domain(model) if time_module is None else time_module
    omega, y0, P, Minv, Y0 = _batch_inputs(model, tm, omega, y0, params, tangent0)
    B = y0.shape[1]
    spp = int(steps_per_period)
    periods = int(periods)
    if spp < 8 or periods < 1:
        raise InputError("steps_per_period must be >= 8 and periods >= 1")
    tangent = bool(tangent or monodromy)
    renorm = max(1, spp // max(1, int(renorm_per_period)))
    record = int(record)
    if record < 0 or (record > 0 and spp % record):
        raise InputError(f"record={record} must divide steps_per_period={spp}")
    w0 = float(omega[0])
    dt = 2 * math.pi / w0 / spp
    bound = float(DEFAULT_BOUND if bound is None else bound)
    runner = None
    if backend in ("auto", "numba"):
        runner = _runner_for(model, tm)
        if runner is None and backend == "numba":
            raise InputError("backend 'numba' is not available (install numba); use backend='numpy'")
    elif backend != "numpy":
        raise InputError(f"unknown backend {backend!r}: use 'auto', 'numba' or 'numpy'")
    args = (y0, Y0, float(t0), dt, spp, periods, renorm)
    rest = (Minv, tangent, bool(monodromy), bound, record)
    if runner is not None:
        out = runner(*args, np.full(B, w0), P, *rest)
    else:
        out = _numpy_run(tm, *args, w0, P, *rest)
    poincare, logs, final, diverged, dper, dense, Yend = out
    return VariationalRun(poincare=poincare, logs=logs, final=final, diverged=np.asarray(diverged),
                          diverged_period=np.asarray(dper), t_end=float(t0) + periods * 2 * math.pi / w0,
                          dense=dense, tangent=Yend if tangent else None)


def initial_state(model, x0=None, v0=None):
    """[q, q'] (2n,) from optional x0 and v0 (scalars broadcast to every coordinate)."""
    from qvsym.model.catalog import load_model

    model = load_model(model)
    n = len(model.coordinates)
    try:
        q = np.zeros(n) if x0 is None else np.broadcast_to(np.asarray(x0, dtype=float), (n,))
        v = np.zeros(n) if v0 is None else np.broadcast_to(np.asarray(v0, dtype=float), (n,))
    except (ValueError, TypeError):
        raise InputError(f"x0 and v0 need one value or {n} values ({', '.join(model.coordinates)})") from None
    y = np.concatenate([q, v])
    if not np.all(np.isfinite(y)):
        raise InputError("x0 and v0 must be finite")
    return y


def perturbed_copies(y, count, perturbation=1e-6, rng=None):
    """``count`` copies (2n, count) of the state y (2n,): the first exact, the others moved by
    ``perturbation`` times the size of each component (seeded normal draws from ``rng``)."""
    y = np.asarray(y, dtype=float)
    count = max(1, int(count))
    Y = np.repeat(y[:, None], count, axis=1)
    if count > 1:
        rng = np.random.default_rng(0) if rng is None else rng
        scale = np.maximum(np.abs(y), 1e-9 * max(float(np.max(np.abs(y))), 1e-12))
        Y[:, 1:] += perturbation * scale[:, None] * rng.standard_normal((y.size, count - 1))
    return Y
