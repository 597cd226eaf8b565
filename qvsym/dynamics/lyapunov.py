"""Lyapunov exponents by QR re-orthonormalisation of the variational equations.

For a model ``M q'' + f(q, q', t, w; p) = 0`` the state is y = [q, q'] (2n) and the flow and
its tangent (variational) equations are::

    y' = [q', -M^-1 f]            Y' = J Y,   J = [[0, I], [-M^-1 K, -M^-1 C]]

with K = df/dq and C = df/dq' from the generated time module (``force_and_tangents``). Both
are integrated with the classical fixed-step Runge-Kutta method (RK4, a whole number of steps
per forcing period, so that stroboscopic Poincare samples fall on steps). Every few steps the
tangent basis is re-orthonormalised, Y = Q R (modified Gram-Schmidt), and log |R_ii| is
accumulated (Benettin et al. 1980; Wolf et al. 1985). The result is the full spectrum of the
non-autonomous flow: 2n exponents in 1/s. There is no trivial zero exponent (time is not a
state variable): a periodic orbit has all exponents negative, quasi-periodic motion on a
2-torus has a largest exponent of zero, chaos a positive one.

Invariant used as a check: sum of the exponents = time average of tr J = -<tr(M^-1 C)>
(Liouville); for quarter-vehicle this is -c1/m on a bounded orbit (docs/design.md section 1).

The model path uses numba when it is installed (the generated scalar kernel
``force_and_tangents_into`` is numba-compilable for polynomial models), else a batched numpy
path with the same arithmetic. :func:`qr_lyapunov` is the same method for any flow given as
Python functions (used for the Lorenz reference test).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.time.kernel import available as numba_available

__all__ = ["LyapunovSpectrum", "qr_lyapunov", "lyapunov_spectrum", "VariationalRun",
           "integrate_variational", "DEFAULT_BOUND", "initial_state", "perturbed_copies"]


@dataclass(frozen=True)
class LyapunovSpectrum:
    """Lyapunov spectrum of one attractor.

    Attributes
    ----------
    exponents : ndarray (d,)
        Exponents in 1/s, descending (mean over the ensemble members).
    largest : float
        The largest exponent, 1/s.
    largest_error : float
        Convergence estimate of ``largest`` (1/s): standard error by batch means over blocks
        of the measuring window (and over the ensemble members), plus the drift between the
        estimates over the whole window and over its second half.
    history_time : ndarray (K,)
        Times (s, from the start of the measuring window) of the running estimates.
    history : ndarray (K,)
        Running estimate of the largest exponent (1/s) at ``history_time``.
    members : ndarray (B, d)
        Spectrum of each ensemble member.
    duration : float
        Length of the measuring window, s.
    """

    exponents: np.ndarray
    largest: float
    largest_error: float
    history_time: np.ndarray
    history: np.ndarray
    members: np.ndarray
    duration: float
    extra: dict = field(default_factory=dict)

    @property
    def sum(self) -> float:
        """Sum of the exponents (1/s); equals the mean divergence of the flow."""
        return float(np.sum(self.exponents))


# ----------------------------------------------------------------- generic flows (numpy)

def _mgs(Y):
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


def _rk4_tangent_step(fun, t, y, Y, dt):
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


def qr_lyapunov(rhs, jacobian, y0, dt, steps, t0=0.0, transient_steps=0, renorm_every=1,
                blocks=10):
    """Full Lyapunov spectrum of the flow y' = rhs(t, y) by RK4 + QR re-orthonormalisation.

    Parameters
    ----------
    rhs : callable ``rhs(t, y) -> (d, B)``
        Right-hand side for a batch of states y (d, B).
    jacobian : callable ``jacobian(t, y) -> (d, d, B)``
        Its Jacobian d rhs / d y.
    y0 : array (d,) or (d, B)
        Initial states; B > 1 runs an ensemble whose spectra are averaged.
    dt : float
        Step (time units of the flow).
    steps : int
        Steps in the measuring window (after ``transient_steps`` discarded steps).
    renorm_every : int
        Steps between QR re-orthonormalisations.
    blocks : int
        Blocks of the window used for the batch-means error estimate.

    Returns
    -------
    LyapunovSpectrum
    """
    y = np.asarray(y0, dtype=float)
    if y.ndim == 1:
        y = y[:, None]
    d, B = y.shape
    steps = int(steps)
    renorm_every = max(1, int(renorm_every))
    if steps < renorm_every * blocks:
        raise InputError(f"qr_lyapunov: steps={steps} is too short for {blocks} blocks; give more steps")

    def fun(t, yy):
        return rhs(t, yy), jacobian(t, yy)

    t = float(t0)
    Y0 = np.zeros((d, d, B))
    for _ in range(int(transient_steps)):
        y, _Y = _rk4_tangent_step(fun, t, y, Y0, dt)
        t += dt
    Y = np.repeat(np.eye(d)[:, :, None], B, axis=2)
    n_renorm = steps // renorm_every
    logs = np.zeros((d, n_renorm, B))
    for k in range(n_renorm):
        for _ in range(renorm_every):
            y, Y = _rk4_tangent_step(fun, t, y, Y, dt)
            t += dt
        Y, logs[:, k] = _mgs(Y)
    return spectrum_from_logs(logs, renorm_every * dt, blocks)


def spectrum_from_logs(logs, interval, blocks=10):
    """logs (d, K, B) of log|R_ii| per interval of ``interval`` s -> LyapunovSpectrum."""
    d, K, B = logs.shape
    duration = K * interval
    members = (np.sum(logs, axis=1) / duration).T  # (B, d)
    exponents = members.mean(axis=0)
    order = np.argsort(-exponents)
    exponents, members = exponents[order], members[:, order]
    lead = logs[order[0]]  # (K, B)
    run = np.cumsum(lead, axis=0).mean(axis=1) / (interval * np.arange(1, K + 1))
    nb = max(2, min(int(blocks), K))
    size = K // nb
    local = lead[: nb * size].reshape(nb, size, B).sum(axis=1) / (size * interval)  # (nb, B)
    samples = local.ravel()
    se = float(np.std(samples, ddof=1) / math.sqrt(samples.size)) if samples.size > 1 else float("inf")
    half = float(np.sum(lead[K // 2:]) / (B * (K - K // 2) * interval))
    drift = abs(half - float(exponents[0]))
    hist_idx = np.unique(np.linspace(0, K - 1, min(K, 200)).astype(int))
    return LyapunovSpectrum(
        exponents=exponents, largest=float(exponents[0]), largest_error=se + drift,
        history_time=(hist_idx + 1) * interval, history=run[hist_idx], members=members,
        duration=float(duration), extra={"standard_error": se, "drift": drift, "blocks": nb},
    )


# ----------------------------------------------------------------- qvsym models

#: default divergence bound on |q| and |q'| (SI units), as Newmark's
DEFAULT_BOUND = 1e6


@dataclass(frozen=True)
class VariationalRun:
    """Raw output of :func:`integrate_variational`.

    poincare (2n, K, B): [q, q'] at t0 + k T, k = 1..K; logs (2n, K, B): log|R_ii| summed over
    each period (zeros without tangents); final (2n, B); diverged (B,) bool; diverged_period
    (B,) index of the period where the state left the bound (-1 if not); t_end (s);
    dense (2n, periods * record, B): states at ``record`` equally spaced instants per period
    (the last of each period is the Poincare sample), empty without ``record``.
    """

    poincare: np.ndarray
    logs: np.ndarray
    final: np.ndarray
    diverged: np.ndarray
    diverged_period: np.ndarray
    t_end: float
    dense: np.ndarray


_NUMBA_RUNNERS = {}


def _numba_runner(time_module):
    """Compile (once per generated module) the RK4 + QR loop around its scalar kernel."""
    key = (getattr(time_module, "__file__", None), getattr(time_module, "FINGERPRINT", None))
    if key in _NUMBA_RUNNERS:
        return _NUMBA_RUNNERS[key]
    runner = None
    numba = None
    if numba_available()[0]:  # honours QVSYM_NO_NUMBA
        import numba
    if numba is not None and getattr(time_module, "STATE_DEGREE", None) is not None:
        try:
            runner = _build_numba_runner(numba, numba.njit(time_module.force_and_tangents_into),
                                         int(time_module.N_DOF))
        except Exception:  # pragma: no cover - non-compilable kernel: numpy path
            runner = None
    _NUMBA_RUNNERS[key] = runner
    return runner


# long: one numba closure over the model's compiled kernel; split with the classifier rework
def _build_numba_runner(numba, kernel, n):
    d = 2 * n

    @numba.njit(cache=False)
    def deriv(q, qd, t, w, p, Minv, Y, tangent, f, K, C, dy, dY):
        kernel(q, qd, t, w, p, f, K, C)
        for i in range(n):
            dy[i] = qd[i]
            s = 0.0
            for j in range(n):
                s -= Minv[i, j] * f[j]
            dy[n + i] = s
        if tangent:
            # A = -Minv K, Bm = -Minv C;  dY[:n] = Y[n:], dY[n:] = A Y[:n] + Bm Y[n:]
            for i in range(n):
                for c in range(d):
                    dY[i, c] = Y[n + i, c]
                    acc = 0.0
                    for j in range(n):
                        mk = 0.0
                        mc = 0.0
                        for l in range(n):
                            mk += Minv[i, l] * K[l, j]
                            mc += Minv[i, l] * C[l, j]
                        acc -= mk * Y[j, c] + mc * Y[n + j, c]
                    dY[n + i, c] = acc

    # long: RK4 steps, tangent QR and the Poincare record in one compiled loop
    @numba.njit(cache=False)
    def run(y0, t0, dt, spp, periods, renorm, w, P, Minv, tangent, bound, record):
        B = y0.shape[1]
        every = spp // record if record > 0 else spp + 1
        dense = np.full((d, periods * record if record > 0 else 0, B), np.nan)
        poincare = np.full((d, periods, B), np.nan)
        logs = np.zeros((d, periods, B))
        final = np.full((d, B), np.nan)
        diverged = np.zeros(B, dtype=np.bool_)
        dper = np.full(B, -1, dtype=np.int64)
        f = np.zeros(n)
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        q = np.zeros(n)
        qd = np.zeros(n)
        y = np.zeros(d)
        ys = np.zeros(d)
        k1 = np.zeros(d)
        k2 = np.zeros(d)
        k3 = np.zeros(d)
        k4 = np.zeros(d)
        Y = np.zeros((d, d))
        Ys = np.zeros((d, d))
        K1 = np.zeros((d, d))
        K2 = np.zeros((d, d))
        K3 = np.zeros((d, d))
        K4 = np.zeros((d, d))
        for b in range(B):
            p = P[:, b].copy()
            wb = w[b]
            for i in range(d):
                y[i] = y0[i, b]
            for i in range(d):
                for j in range(d):
                    Y[i, j] = 1.0 if i == j else 0.0
            ok = True
            for k in range(periods):
                for s in range(spp):
                    t = t0 + (k * spp + s) * dt
                    h = 0.5 * dt
                    for i in range(n):
                        q[i] = y[i]
                        qd[i] = y[n + i]
                    deriv(q, qd, t, wb, p, Minv, Y, tangent, f, K, C, k1, K1)
                    for i in range(d):
                        ys[i] = y[i] + h * k1[i]
                        if tangent:
                            for j in range(d):
                                Ys[i, j] = Y[i, j] + h * K1[i, j]
                    for i in range(n):
                        q[i] = ys[i]
                        qd[i] = ys[n + i]
                    deriv(q, qd, t + h, wb, p, Minv, Ys, tangent, f, K, C, k2, K2)
                    for i in range(d):
                        ys[i] = y[i] + h * k2[i]
                        if tangent:
                            for j in range(d):
                                Ys[i, j] = Y[i, j] + h * K2[i, j]
                    for i in range(n):
                        q[i] = ys[i]
                        qd[i] = ys[n + i]
                    deriv(q, qd, t + h, wb, p, Minv, Ys, tangent, f, K, C, k3, K3)
                    for i in range(d):
                        ys[i] = y[i] + dt * k3[i]
                        if tangent:
                            for j in range(d):
                                Ys[i, j] = Y[i, j] + dt * K3[i, j]
                    for i in range(n):
                        q[i] = ys[i]
                        qd[i] = ys[n + i]
                    deriv(q, qd, t + dt, wb, p, Minv, Ys, tangent, f, K, C, k4, K4)
                    bad = False
                    for i in range(d):
                        y[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                        if not (abs(y[i]) <= bound):
                            bad = True
                        if tangent:
                            for j in range(d):
                                Y[i, j] += dt / 6.0 * (K1[i, j] + 2.0 * K2[i, j] + 2.0 * K3[i, j] + K4[i, j])
                    if bad:
                        ok = False
                        break
                    if record > 0 and (s + 1) % every == 0:
                        for i in range(d):
                            dense[i, k * record + (s + 1) // every - 1, b] = y[i]
                    if tangent and ((s + 1) % renorm == 0 or s + 1 == spp):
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
                if not ok:
                    diverged[b] = True
                    dper[b] = k
                    break
                for i in range(d):
                    poincare[i, k, b] = y[i]
            if ok:
                for i in range(d):
                    final[i, b] = y[i]
        return poincare, logs, final, diverged, dper, dense

    return run


def _numpy_run(time_module, y0, t0, dt, spp, periods, renorm, w, P, Minv, tangent, bound, record):
    n = int(time_module.N_DOF)
    d = 2 * n
    B = y0.shape[1]
    A_minv = Minv

    def fun(t, yy):
        q, qd = yy[:n], yy[n:]
        f, K, C = time_module.force_and_tangents(q, qd, t, w, P)
        acc = -np.einsum("ij,jb->ib", A_minv, f)
        F = np.concatenate([qd, acc], axis=0)
        if not tangent:
            return F, None
        J = np.zeros((d, d, B))
        J[:n, n:] = np.eye(n)[:, :, None]
        J[n:, :n] = -np.einsum("il,ljb->ijb", A_minv, K)
        J[n:, n:] = -np.einsum("il,ljb->ijb", A_minv, C)
        return F, J

    def step(t, y, Y):
        if tangent:
            return _rk4_tangent_step(fun, t, y, Y, dt)
        h = 0.5 * dt
        k1 = fun(t, y)[0]
        k2 = fun(t + h, y + h * k1)[0]
        k3 = fun(t + h, y + h * k2)[0]
        k4 = fun(t + dt, y + dt * k3)[0]
        return y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4), Y

    y = np.array(y0, dtype=float)
    Y = np.repeat(np.eye(d)[:, :, None], B, axis=2) if tangent else None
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
                if tangent and ((s + 1) % renorm == 0 or s + 1 == spp):
                    Y, lg = _mgs(Y)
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
    return poincare, logs, final, diverged, dper, dense


def integrate_variational(model, omega, y0, t0=0.0, periods=100, steps_per_period=128,
                          params=None, tangent=True, renorm_per_period=8, bound=None,
                          backend="auto", record=0):
    """RK4 over whole forcing periods, with (optionally) the QR-renormalised tangent flow.

    Parameters
    ----------
    model : Model or preset name
    omega : float or array (B,)
        Exciter frequency, rad/s (T = 2 pi / omega).
    y0 : array (2n,) or (2n, B)
        Initial states [q, q'] at t0 (SI).
    t0 : float
        Start time, s; should be a multiple of T so samples are stroboscopic at phase 0.
    periods, steps_per_period : int
        Forcing periods to integrate and RK4 steps per period.
    params : None, array (P,) or (P, B)
        Parameter values in ``model.parameter_names`` order (default: the model's).
    tangent : bool
        Also integrate the variational equations and accumulate log|R_ii|.
    renorm_per_period : int
        QR re-orthonormalisations per period.
    bound : float
        A trajectory whose |q| or |q'| exceeds it is marked diverged (default 1e6).
    backend : "auto" | "numba" | "numpy"
    record : int
        Dense samples per period to keep (0: none); must divide ``steps_per_period``.

    Returns
    -------
    VariationalRun
    """
    from qvsym.codegen.loader import time_domain
    from qvsym.model.catalog import load_model

    model = load_model(model)
    tm = time_domain(model)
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
    y0 = np.broadcast_to(y0, (d, B)).copy()
    P = np.asarray(model.parameter_vector() if params is None else params, dtype=float)
    if P.ndim == 1:
        P = np.repeat(P[:, None], B, axis=1)
    P = np.ascontiguousarray(np.broadcast_to(P, (P.shape[0], B)))
    masses = tm.mass(P[:, 0])
    if P.shape[1] > 1 and not np.allclose(tm.mass(P), masses[:, :, None]):
        raise InputError("integrate_variational: the mass matrix must be the same for the whole batch")
    Minv = np.ascontiguousarray(np.linalg.inv(masses))
    spp = int(steps_per_period)
    periods = int(periods)
    if spp < 8 or periods < 1:
        raise InputError("steps_per_period must be >= 8 and periods >= 1")
    renorm = max(1, spp // max(1, int(renorm_per_period)))
    record = int(record)
    if record < 0 or (record > 0 and spp % record):
        raise InputError(f"record={record} must divide steps_per_period={spp}")
    w0 = float(omega[0])
    dt = 2 * math.pi / w0 / spp
    bound = float(DEFAULT_BOUND if bound is None else bound)
    runner = None
    if backend in ("auto", "numba"):
        runner = _numba_runner(tm)
        if runner is None and backend == "numba":
            raise InputError("backend 'numba' is not available (install numba); use backend='numpy'")
    elif backend != "numpy":
        raise InputError(f"unknown backend {backend!r}: use 'auto', 'numba' or 'numpy'")
    if runner is not None:
        out = runner(y0, float(t0), dt, spp, periods, renorm, np.full(B, w0), P, Minv, bool(tangent),
                     bound, record)
    else:
        out = _numpy_run(tm, y0, float(t0), dt, spp, periods, renorm, w0, P, Minv, bool(tangent),
                         bound, record)
    poincare, logs, final, diverged, dper, dense = out
    return VariationalRun(poincare=poincare, logs=logs, final=final, diverged=np.asarray(diverged),
                          diverged_period=np.asarray(dper), t_end=float(t0) + periods * 2 * math.pi / w0,
                          dense=dense)


def initial_state(model, x0=None, v0=None):
    """[q, q'] (2n,) from optional x0 and v0 (scalars broadcast to every coordinate)."""
    from qvsym.model.catalog import load_model

    model = load_model(model)
    n = len(model.coordinates)
    q = np.zeros(n) if x0 is None else np.broadcast_to(np.asarray(x0, dtype=float), (n,))
    v = np.zeros(n) if v0 is None else np.broadcast_to(np.asarray(v0, dtype=float), (n,))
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


def lyapunov_spectrum(model, omega, x0=None, v0=None, params=None, periods=400, transient=200,
                      steps_per_period=128, ensemble=1, perturbation=1e-6, seed=0, blocks=10,
                      backend="auto", return_run=False):
    """Full Lyapunov spectrum of the steady motion reached from (x0, v0).

    The trajectory runs ``transient`` forcing periods without tangents; then ``ensemble``
    copies of its state (the first exact, the others perturbed by ``perturbation`` times
    the state size, seeded) run ``periods`` periods with QR re-orthonormalisation. For a
    chaotic attractor the members decorrelate and the ensemble mean converges faster; for a
    periodic one they fall back onto the same orbit.

    Parameters
    ----------
    model : Model or preset name
    omega : float
        Exciter frequency, rad/s.
    x0, v0 : None, float or array (n,)
        Initial displacements (m) and velocities (m/s); default rest.
    params : dict or None
        Parameter overrides (name -> value).
    periods, transient, steps_per_period : int
    ensemble : int
    backend : "auto" | "numba" | "numpy"

    Returns
    -------
    LyapunovSpectrum (and the measuring :class:`VariationalRun` if ``return_run``)
    """
    from qvsym.model.catalog import load_model

    model = load_model(model)
    if params:
        model = model.with_params(**params)
    omega = float(omega)
    y = initial_state(model, x0, v0)
    T = 2 * math.pi / omega
    t0 = 0.0
    if transient > 0:
        pre = integrate_variational(model, omega, y, 0.0, int(transient), steps_per_period,
                                    tangent=False, backend=backend)
        if pre.diverged[0]:
            raise InputError(f"the motion is unbounded at omega={omega:g} rad/s (diverged in the transient)")
        y = pre.final[:, 0]
        t0 = int(transient) * T
    Y0 = perturbed_copies(y, ensemble, perturbation, np.random.default_rng(seed))
    run = integrate_variational(model, omega, Y0, t0, int(periods), steps_per_period,
                                tangent=True, backend=backend)
    ok = ~run.diverged
    if not ok.any():
        raise InputError(f"the motion is unbounded at omega={omega:g} rad/s")
    spec = spectrum_from_logs(run.logs[:, :, ok], T, blocks)
    return (spec, run) if return_run else spec
