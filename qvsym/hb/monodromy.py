"""The variational equations in compiled code: the monodromy matrix of a periodic orbit.

For a model ``M q'' + f(q, q', t, w; p) = 0`` the state is y = [q, q'] (2n) and::

    y' = [q', -M^-1 f]            Y' = J Y,   J = [[0, I], [-M^-1 K, -M^-1 C]]

with K = df/dq and C = df/dq' from the generated time module (``force_and_tangents_into``).
Integrated over one period T = 2 pi v / w from Y(0) = I, Y(T) is the monodromy matrix and its
eigenvalues are the Floquet multipliers.

Two pieces live here:

- :func:`variational_module`: the small module written per model into the qvsym cache (the
  generated scalar kernel, ``numba.njit(cache=True, nogil=True)`` of it, the right-hand side
  ``deriv`` of state and tangent, and a stepper appended by the caller) and imported from
  there, so numba compiles its machine code once per cache. The RK4 runner of
  :mod:`qvsym.dynamics.variational` (Lyapunov exponents, shooting) is built with it.
- :func:`compiled_monodromy`: the monodromy matrices of M harmonic-balance orbits in one
  compiled call, by the 8th-order Runge-Kutta formula of DOP853 (Hairer, Norsett & Wanner,
  the tableau scipy's ``DOP853`` uses, 12 stages) at a fixed step, all 2n tangent columns
  at once. The first step count comes from the fastest rate of the tangent flow along the
  orbit (the largest |eigenvalue| of J at samples of the orbit, or the highest harmonic if
  that is faster): h rate = :data:`STEP_RATE`. The count is then doubled until two
  successive counts give monodromy matrices that agree to ``tolerance`` (relative to the
  largest entry); that difference is the recorded error estimate (the error of the finer
  matrix is about 2^-8 of it once the steps resolve the flow).

A point whose orbit leaves :data:`DIVERGENCE_FACTOR` times its size at two successive step
counts is reported ``diverged`` (scipy's DOP853 fails there too: the step size underflows),
one whose difference stops shrinking before it meets the tolerance ``erratic`` (an orbit at
the edge of divergence, where scipy grinds for about a second and the multipliers mean
little); a point that does not converge within :data:`MAX_DOUBLINGS` doublings while its
difference still shrinks is reported ``unconverged``, for the caller to hand to scipy
(:func:`qvsym.hb.stability.monodromy`).
"""

from __future__ import annotations

import functools
import hashlib
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["variational_module", "compiled_monodromy", "CompiledMonodromy", "Monodromy", "NotCompiled",
           "orbit_monodromy", "monodromy_many", "scipy_monodromy", "unavailable_reason", "STEP_RATE",
           "MAX_DOUBLINGS", "DIVERGENCE_FACTOR", "TOLERANCE"]

#: first step: h times the fastest rate of the tangent flow (RK8 resolves it well below 1)
STEP_RATE = 0.5
#: fewest steps per period
MIN_STEPS = 16
#: step-count doublings before a point is reported unconverged
MAX_DOUBLINGS = 6
#: a point whose difference shrinks less than this on its second doubling or later is "erratic"
SHRINK = 4.0
#: successive step counts at which the orbit left the bound before it is reported diverged
DIVERGED_LEVELS = 2
#: an orbit whose |q| or |q'| exceeds this times max(1, |x0|) has left the bound
DIVERGENCE_FACTOR = 1e6
#: two successive monodromy matrices agreeing to this (relative to the largest entry) are kept
TOLERANCE = 1e-9

_HEADER = '''"""{what} of model {model!r} (fingerprint {fingerprint}), written by
qvsym.hb.monodromy; do not edit (it is rewritten whenever its text would change)."""
import functools  # noqa: F401  (Max/Min terms)
import math  # noqa: F401

import numba
import numpy
import numpy as np


{force}

kernel = numba.njit(cache=True, nogil=True)(force_and_tangents_into)

# compile-time sizes: numba unrolls the small loops over coordinates
N = {n}
D = {d}


@numba.njit(cache=True, nogil=True, inline="always")
def deriv(y, t, w, p, Minv, Y, tangent, q, qd, f, K, C, dy, dY):
    """dy = [q', -M^-1 f] and (if tangent) dY = J Y at the state y."""
    for i in range(N):
        q[i] = y[i]
        qd[i] = y[N + i]
    kernel(q, qd, t, w, p, f, K, C)
    for i in range(N):
        dy[i] = qd[i]
        s = 0.0
        for j in range(N):
            s -= Minv[i, j] * f[j]
        dy[N + i] = s
    if tangent:
        for i in range(N):
            for c in range(D):
                dY[i, c] = Y[N + i, c]
                acc = 0.0
                for j in range(N):
                    mk = 0.0
                    mc = 0.0
                    for m in range(N):
                        mk += Minv[i, m] * K[m, j]
                        mc += Minv[i, m] * C[m, j]
                    acc -= mk * Y[j, c] + mc * Y[N + j, c]
                dY[N + i, c] = acc


'''

# One period of state and tangent at a fixed step by an explicit Runge-Kutta tableau (A, B,
# c), for M orbits one after the other; status 1 where the state left the bound.
_PERIOD_MAPS = '''@numba.njit(cache=True, nogil=True)
def period_maps(y0, dt, steps, w, P, Minv, A, B, c, bound):
    """State (D, M) and tangent (D, D, M) after steps[m] steps of dt[m] from y0[:, m] and the
    identity at t = 0; status (M,) 0 or 1 (the state left ``bound``: NaN results).

    State and tangent are one flat vector z = [y, Y.ravel()], so that the stage sums run over
    contiguous memory; ``deriv`` reads and writes views of the work vectors."""
    M = y0.shape[1]
    S = B.shape[0]
    E = D + D * D
    yT = np.full((D, M), np.nan)
    PhiT = np.full((D, D, M), np.nan)
    status = np.zeros(M, dtype=np.int64)
    k = np.zeros((S, E))
    z = np.zeros(E)
    zs = np.zeros(E)
    ys = zs[:D]
    Ys = zs[D:].reshape((D, D))
    dz = np.zeros(E)
    dy = dz[:D]
    dY = dz[D:].reshape((D, D))
    q = np.zeros(N)
    qd = np.zeros(N)
    f = np.zeros(N)
    Kq = np.zeros((N, N))
    Cq = np.zeros((N, N))
    for m in range(M):
        p = P[:, m].copy()
        Mi = Minv[:, :, m].copy()
        h = dt[m]
        hA = h * A
        hB = h * B
        z[:] = 0.0
        for r in range(D):
            z[r] = y0[r, m]
            z[D + r * D + r] = 1.0
        ok = True
        for s in range(steps[m]):
            t = s * h
            for i in range(S):
                zs[:] = z
                for j in range(i):
                    a = hA[i, j]
                    if a != 0.0:
                        kj = k[j]
                        for r in range(E):
                            zs[r] += a * kj[r]
                deriv(ys, t + c[i] * h, w[m], p, Mi, Ys, True, q, qd, f, Kq, Cq, dy, dY)
                k[i, :] = dz
            for i in range(S):
                b = hB[i]
                if b != 0.0:
                    ki = k[i]
                    for r in range(E):
                        z[r] += b * ki[r]
            for r in range(D):
                if not (abs(z[r]) <= bound[m]):
                    ok = False
            if not ok:
                break
        if ok:
            for r in range(D):
                yT[r, m] = z[r]
                for col in range(D):
                    PhiT[r, col, m] = z[D + r * D + col]
        else:
            status[m] = 1
    return yT, PhiT, status
'''

_MODULES = {}


def unavailable_reason(time_module):
    """Why the compiled variational equations cannot run for this time module ("" if they can)."""
    from qvsym.hb.compiled import available

    ok, why = available()
    if not ok:
        return why
    if getattr(time_module, "STATE_DEGREE", None) is None or not hasattr(time_module, "force_and_tangents_into"):
        return "the model's force kernel is not polynomial in the state (numba path not built for it)"
    return ""


def variational_module(model, time_module, source, tag):
    """The module of ``model``'s variational equations with the stepper ``source`` appended
    (it may call ``deriv``, ``kernel``, ``N`` and ``D``), written into the qvsym cache
    (``variational/<model>_<tag>_<hash>.py``) and imported; memoized per model, time module
    fingerprint and stepper.

    Raises whatever writing or importing raises (numba missing, for one); compiling happens
    at the first call of a function (numba's lazy compilation), so a kernel numba cannot type
    raises there."""
    import importlib.util
    import inspect

    from qvsym.atomic import write_text_atomic
    from qvsym.codegen.naming import cache_dir

    # keyed on the time module (its fingerprint is its model's): Model.fingerprint hashes the
    # whole model, too slow for a call per orbit
    key = (getattr(time_module, "__file__", id(time_module)), getattr(time_module, "FINGERPRINT", None), tag, source)
    if key in _MODULES:
        return _MODULES[key]
    n = int(time_module.N_DOF)
    text = _HEADER.format(what=f"{tag} of the variational equations", model=model.name,
                          fingerprint=model.fingerprint, force=inspect.getsource(time_module.force_and_tangents_into),
                          n=n, d=2 * n) + source
    digest = hashlib.sha256(text.encode()).hexdigest()[:16]
    folder = Path(cache_dir()) / "variational"
    path = folder / f"{model.module_stem}_{tag}_{digest}.py"
    if not path.is_file() or path.read_text() != text:
        folder.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, text)
    name = f"qvsym_{tag}_{model.module_stem}_{digest}"
    mod = sys.modules.get(name)
    if mod is None:
        spec = importlib.util.spec_from_file_location(name, path)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # numba's cache finds the functions through their module
        spec.loader.exec_module(mod)
    _MODULES[key] = mod
    return mod


@functools.lru_cache(maxsize=1)
def _tableau():
    """(A (S, S), B (S,), c (S,)) of the 8th-order formula of DOP853, the coefficients scipy uses."""
    from scipy.integrate._ivp import dop853_coefficients as dop

    S = dop.N_STAGES
    return (np.ascontiguousarray(dop.A[:S, :S], dtype=float), np.ascontiguousarray(dop.B, dtype=float),
            np.ascontiguousarray(dop.C[:S], dtype=float))


@dataclass(frozen=True)
class CompiledMonodromy:
    """Monodromy matrices of M harmonic-balance orbits (:func:`compiled_monodromy`).

    Attributes
    ----------
    multipliers : ndarray (M, 2n) complex
        Eigenvalues of each matrix by decreasing modulus (NaN where ``status`` is not "ok").
    matrices : ndarray (M, 2n, 2n)
        The monodromy matrices (of the finer of the two last step counts).
    x0 : ndarray (M, 2n)
        The initial states [q(0), q'(0)] (from the harmonic coefficients, or as given).
    final : ndarray (M, 2n)
        The states at T (x(T) - x0 is the periodicity defect of the orbit).
    steps : ndarray (M,) int
        Steps per period of the kept matrix.
    error : ndarray (M,)
        max |Phi(2S) - Phi(S)| / max |Phi(2S)| of the last two step counts S, 2S (inf if unknown).
    status : list of str
        "ok", "diverged" (the orbit left the bound at two successive step counts),
        "unconverged" (no agreement within MAX_DOUBLINGS doublings, the estimate still
        shrinking: a slowly converging, non-smooth flow) or "erratic" (no agreement and the
        estimate no longer shrinking by SHRINK: an orbit at the edge of divergence) per orbit.
    """

    multipliers: np.ndarray
    matrices: np.ndarray
    x0: np.ndarray
    final: np.ndarray
    steps: np.ndarray
    error: np.ndarray
    status: list


def _initial_states(layout, Q, omega):
    """[q(0), q'(0)] (2n, M) of the harmonic coefficients Q (N, M) at omega (M,) rad/s."""
    v = layout.subharmonic
    q0 = layout.synthesize(Q, np.array([0.0]))[:, 0]
    qd0 = layout.synthesize(Q, np.array([0.0]), derivative=1)[:, 0] * (omega / v)
    return np.concatenate([q0, qd0], axis=0)


def _flow_rates(time_module, layout, Q, omega, P, Minv):
    """(M,) rad/s: the largest |eigenvalue| of J(t) at samples of each orbit, or the highest
    harmonic H w / v (and the forcing harmonic) where that is faster."""
    n, H, v = layout.n_dof, layout.harmonics, layout.subharmonic
    M = Q.shape[1]
    S = max(16, 4 * (2 * H + 1))
    theta = 2 * np.pi * np.arange(S) / S
    q = layout.synthesize(Q, theta)                                       # (n, S, M)
    qd = layout.synthesize(Q, theta, derivative=1) * (omega / v)
    t = theta[:, None] * (v / omega)[None, :]                             # (S, M)
    w = np.broadcast_to(omega, (S, M))
    _, K, C = time_module.force_and_tangents(q, qd, t, w, np.broadcast_to(P[:, None, :], (P.shape[0], S, M)))
    J = np.zeros((S, M, 2 * n, 2 * n))
    J[..., :n, n:] = np.eye(n)
    J[..., n:, :n] = -np.einsum("ilm,ljsm->smij", Minv, np.asarray(K, dtype=float))
    J[..., n:, n:] = -np.einsum("ilm,ljsm->smij", Minv, np.asarray(C, dtype=float))
    with np.errstate(all="ignore"):
        rho = np.max(np.abs(np.linalg.eigvals(J)), axis=(0, 2))
    forcing = float(getattr(time_module, "FORCING_HARMONIC", 1.0) or 1.0)
    rho = np.where(np.isfinite(rho), rho, 0.0)
    return np.maximum(rho, max(H / v, forcing) * omega)


def _orbit_inputs(system, Q, omega, params, x0):
    """Q (N, M), omega (M,), P (P, M), M^-1 (n, n, M) and the initial states (2n, M)."""
    layout, n = system.layout, system.layout.n_dof
    Q = np.asarray(Q, dtype=float)
    Q = Q[:, None] if Q.ndim == 1 else Q
    M = Q.shape[1]
    omega = np.broadcast_to(np.asarray(omega, dtype=float), (M,)).copy()
    P = np.asarray(system._p(params), dtype=float)
    P = np.ascontiguousarray(np.broadcast_to(P[:, None] if P.ndim == 1 else P, (P.shape[0], M)))
    masses = np.broadcast_to(np.asarray(system.time.mass(P), dtype=float).reshape(n, n, -1), (n, n, M))
    Minv = np.ascontiguousarray(np.moveaxis(np.linalg.inv(np.moveaxis(masses, -1, 0)), 0, -1))
    y0 = _initial_states(layout, Q, omega) if x0 is None else \
        np.broadcast_to(np.asarray(x0, dtype=float).reshape(2 * n, -1), (2 * n, M))
    return Q, omega, P, Minv, np.ascontiguousarray(y0)


def compiled_monodromy(system, Q, omega, params=None, tolerance=TOLERANCE, x0=None, steps=None):
    """Monodromy matrices of the harmonic-balance orbits Q[:, m] at omega[m] in compiled code.

    Parameters
    ----------
    system : HarmonicSystem
    Q : ndarray (N,) or (N, M)
        Harmonic coefficients (units of the coordinates).
    omega : float or ndarray (M,)
        rad/s.
    params : ndarray (P,) or (P, M), optional
    tolerance : float
        Agreement of two successive step counts (relative to the largest entry) that ends
        the doubling.
    x0 : ndarray (2n,) or (2n, M), optional
        Initial states instead of the orbits' [q(0), q'(0)] (Newton shooting); the step
        counts still come from Q.
    steps : ndarray (M,) int, optional
        First step counts per period (default from the flow rates along the orbits).

    Returns
    -------
    CompiledMonodromy

    Raises
    ------
    RuntimeError
        When the compiled path is not available for this model (``unavailable_reason``), or
        numba cannot compile its kernel (the message says which).
    """
    layout, tm = system.layout, system.time
    why = unavailable_reason(tm)
    if why:
        raise NotCompiled(why)
    n, v = layout.n_dof, layout.subharmonic
    Q, omega, P, Minv, y0 = _orbit_inputs(system, Q, omega, params, x0)
    M = Q.shape[1]
    T = 2.0 * np.pi * v / omega
    if steps is None:
        steps = np.maximum(MIN_STEPS, np.ceil(T * _flow_rates(tm, layout, Q, omega, P, Minv) / STEP_RATE))
    steps = np.asarray(steps, dtype=np.int64).copy()
    bound = DIVERGENCE_FACTOR * np.maximum(1.0, np.max(np.abs(y0), axis=0))
    mod = variational_module(system.model, tm, _PERIOD_MAPS, "monodromy")
    try:
        A, B, c = _tableau()
    except ImportError as exc:  # scipy moved its private DOP853 table: the caller takes the scipy path
        raise NotCompiled(f"scipy's DOP853 coefficients are not where qvsym reads them ({exc})") from None

    def maps(which, counts):
        return mod.period_maps(np.ascontiguousarray(y0[:, which]), T[which] / counts, counts, omega[which],
                               np.ascontiguousarray(P[:, which]), np.ascontiguousarray(Minv[:, :, which]), A, B, c,
                               bound[which])

    try:
        yT, Phi, bad = maps(np.arange(M), steps)
    except Exception as exc:  # numba typing/lowering errors of the model's kernel, reported to the caller
        raise NotCompiled(f"numba cannot compile the model's force kernel ({type(exc).__name__}: "
                           f"{str(exc).strip().splitlines()[0][:120] if str(exc).strip() else ''})") from None
    out_y, out_P = np.full((M, 2 * n), np.nan), np.full((M, 2 * n, 2 * n), np.nan)
    error = np.full(M, np.inf)
    previous = np.full(M, np.inf)
    status = ["unconverged"] * M
    diverged = bad.astype(np.int64)
    todo = np.arange(M)
    for level in range(1, MAX_DOUBLINGS + 1):
        steps[todo] *= 2
        yf, Pf, badf = maps(todo, steps[todo])
        diverged[todo] = np.where(badf == 1, diverged[todo] + 1, 0)
        with np.errstate(invalid="ignore"):
            size = np.max(np.abs(Pf), axis=(0, 1))
            err = np.max(np.abs(Pf - Phi), axis=(0, 1)) / np.maximum(size, 1e-300)
        err = np.where(np.isfinite(err), err, np.inf)
        previous[todo], error[todo] = error[todo], err
        done = err <= tolerance
        gone = diverged[todo] >= DIVERGED_LEVELS
        # from the second doubling on a resolved smooth flow shrinks the difference 2^8-fold per
        # doubling; one that stops shrinking is at the edge of divergence: stop there
        stuck = (level >= 2) & ~done & ~gone & ~(err * SHRINK <= previous[todo])
        for r, m in enumerate(todo):
            if done[r]:
                status[m] = "ok"
                out_y[m], out_P[m] = yf[:, r], Pf[:, :, r]
            elif gone[r]:
                status[m] = "diverged"
            elif stuck[r]:
                status[m] = "erratic"
        keep = ~(done | gone | stuck)
        todo, yT, Phi = todo[keep], yf[:, keep], Pf[:, :, keep]
        if todo.size == 0:
            break
    mu = np.full((M, 2 * n), np.nan + 0j)
    ok = np.array([s == "ok" for s in status])
    if ok.any():
        vals = np.linalg.eigvals(out_P[ok])
        mu[ok] = np.take_along_axis(vals, np.argsort(-np.abs(vals), axis=1, kind="stable"), axis=1)
    return CompiledMonodromy(multipliers=mu, matrices=out_P, x0=y0.T.copy(), final=out_y, steps=steps,
                             error=error, status=status)


@dataclass(frozen=True)
class Monodromy:
    """The monodromy matrix of one orbit (:func:`monodromy` with ``full_output``).

    Attributes
    ----------
    multipliers : ndarray (2n,) complex
        Its eigenvalues by decreasing modulus.
    matrix : ndarray (2n, 2n)
    x0 : ndarray (2n,)
        The initial state [q(0), q'(0)] used (refined if requested).
    method : str
        "compiled" (:mod:`qvsym.hb.monodromy`) or "scipy" (DOP853, Python right-hand side).
    error : float
        The compiled path's step-doubling estimate (max |Phi(2S) - Phi(S)| / max |Phi(2S)|);
        NaN on the scipy path (its error is controlled by ``rtol``).
    steps : int
        Steps per period of the compiled path (0 on the scipy path).
    note : str
        Why the scipy path ran under ``method="auto"`` ("" otherwise).
    """

    multipliers: np.ndarray
    matrix: np.ndarray
    x0: np.ndarray
    method: str
    error: float = float("nan")
    steps: int = 0
    note: str = ""


class NotCompiled(RuntimeError):
    """The compiled monodromy cannot give this point (unavailable, or no step-count agreement)."""


def orbit_monodromy(system, Q, omega, params=None, refine=False, max_refine=8):
    """The monodromy matrix of one orbit Q (N,) at omega (rad/s) on the compiled path, with
    the shooting refinement of :func:`qvsym.hb.stability.monodromy` if asked; a
    :class:`Monodromy`. Raises NotCompiled (the scipy path may serve the point instead) or
    ConvergenceError (the orbit diverges)."""
    from qvsym.errors import ConvergenceError

    try:
        run = compiled_monodromy(system, Q, omega, params)
    except RuntimeError as exc:
        raise NotCompiled(str(exc)) from None
    status = run.status[0]
    if status == "diverged":
        raise ConvergenceError(f"monodromy integration failed at w = {float(omega):g} rad/s: the orbit leaves "
                               "1e6 times its size within one period at two step counts")
    if status == "erratic":
        raise ConvergenceError(f"monodromy integration failed at w = {float(omega):g} rad/s: doubling the steps "
                               f"to {int(run.steps[0])} per period no longer shrinks the difference "
                               f"({run.error[0]:.1e}); the orbit is at the edge of divergence")
    if status != "ok":
        raise NotCompiled(f"the compiled monodromy did not converge in {int(run.steps[0])} steps per period "
                           f"(estimate {run.error[0]:.1e})")
    x0, xT, Phi = run.x0[0], run.final[0], run.matrices[0]
    runs = {id(Phi): (run, Phi)}          # the run behind each matrix (kept alive: ids stay unique)

    def flow(x):  # the step count of the first run, checked by one doubling again
        step = compiled_monodromy(system, Q, omega, params, x0=x, steps=[int(run.steps[0]) // 2])
        if step.status[0] != "ok":
            raise ConvergenceError(f"compiled monodromy: {step.status[0]} from the refined state")
        matrix = step.matrices[0]
        runs[id(matrix)] = (step, matrix)
        return step.final[0], matrix

    if refine:
        x0, xT, Phi = _refined(flow, x0, xT, Phi, max_refine)
    last = runs[id(Phi)][0]
    mu = np.linalg.eigvals(Phi)
    return Monodromy(mu[np.argsort(-np.abs(mu), kind="stable")], Phi, x0, "compiled", float(last.error[0]),
                     int(last.steps[0]))


def _refined(flow, x0, xT, Phi, max_refine):
    """Newton shooting on x(T) - x(0) = 0 from the orbit (x0, x(T), Phi), ``flow(x) -> (x(T),
    Phi)``; steps that do not reduce |x(T) - x(0)| are refused, so a poor start keeps the
    orbit it has. Returns the last accepted (x0, x(T), Phi)."""
    from qvsym.errors import ConvergenceError

    scale = max(float(np.max(np.abs(x0))), 1e-300)
    for _ in range(max_refine):
        r = xT - x0
        if np.linalg.norm(r) <= 1e-13 * scale:
            break
        try:
            x1 = x0 - np.linalg.solve(Phi - np.eye(len(x0)), r)
            xT1, Phi1 = flow(x1)
        except (np.linalg.LinAlgError, ConvergenceError):  # fallback: refining stops; the last orbit is kept
            break
        if not np.linalg.norm(xT1 - x1) < np.linalg.norm(r):
            break  # shooting is not converging (a poor start): keep the last orbit
        x0, xT, Phi = x1, xT1, Phi1
    return x0, xT, Phi


def scipy_monodromy(system, Q, omega, params=None, rtol=1e-11, atol=None, refine=False, max_refine=8, note=""):
    """The monodromy matrix of one orbit by scipy's DOP853 with a Python right-hand side (the
    reference; arguments as :func:`qvsym.hb.stability.monodromy`); a :class:`Monodromy`."""
    from scipy.integrate import solve_ivp

    layout = system.layout
    n, v = layout.n_dof, layout.subharmonic
    omega = float(omega)
    p = system._p(params)
    time = system.time
    Minv = np.linalg.inv(np.atleast_2d(time.mass(p)))
    T = 2.0 * np.pi * v / omega
    q0 = layout.synthesize(Q, np.array([0.0]))[:, 0]
    qd0 = layout.synthesize(Q, np.array([0.0]), derivative=1)[:, 0] * omega / v
    x0 = np.concatenate([q0, qd0])
    scale = max(np.max(np.abs(x0)), 1e-300)
    if atol is None:
        atol = 1e-3 * rtol * scale

    def rhs(t, y):
        q, qd = y[:n], y[n:2 * n]
        f, K, C = time.force_and_tangents(q, qd, t, omega, p)
        Phi = y[2 * n:].reshape(2 * n, 2 * n)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ np.asarray(K)
        A[n:, n:] = -Minv @ np.asarray(C)
        return np.concatenate([qd, -Minv @ np.asarray(f), (A @ Phi).ravel()])

    def flow(x):
        y0 = np.concatenate([x, np.eye(2 * n).ravel()])
        sol = solve_ivp(rhs, (0.0, T), y0, method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            from qvsym.errors import ConvergenceError

            raise ConvergenceError(f"monodromy integration failed at w = {omega:g} rad/s: {sol.message}")
        yT = sol.y[:, -1]
        return yT[:2 * n], yT[2 * n:].reshape(2 * n, 2 * n)

    xT, Phi = flow(x0)
    if refine:
        x0, xT, Phi = _refined(flow, x0, xT, Phi, max_refine)
    mu = np.linalg.eigvals(Phi)
    return Monodromy(mu[np.argsort(-np.abs(mu), kind="stable")], Phi, x0, "scipy", note=note)


def monodromy_many(system, Q, omega, params, rtol=1e-10):
    """The monodromy matrices of M orbits Q (N, M) at omega (M,) rad/s, params (P, M), in one
    compiled call: a list of :class:`Monodromy`, None where the integration fails (the orbit
    diverges, or is at the edge of divergence). Orbits the compiled path cannot serve (not
    available for the model, or no step-count agreement) go through scipy's DOP853 at
    ``rtol``, with the reason in ``note``."""
    from qvsym.errors import ConvergenceError

    Q = np.asarray(Q, dtype=float)
    M = Q.shape[1]
    try:
        run = compiled_monodromy(system, Q, omega, params)
        status, note = run.status, "the compiled monodromy did not converge"
    except NotCompiled as exc:  # fallback: every orbit by scipy, the reason in each note
        run, status, note = None, ["unavailable"] * M, str(exc)
    out = [None] * M
    for m in range(M):
        if status[m] == "ok":
            out[m] = Monodromy(run.multipliers[m], run.matrices[m], run.x0[m], "compiled", float(run.error[m]),
                               int(run.steps[m]))
        elif status[m] in ("unconverged", "unavailable"):
            try:
                out[m] = scipy_monodromy(system, Q[:, m], float(omega[m]), params[:, m], rtol=rtol, note=note)
            except ConvergenceError:  # fallback: the orbit cannot be integrated; None is counted by the caller
                out[m] = None
    return out
