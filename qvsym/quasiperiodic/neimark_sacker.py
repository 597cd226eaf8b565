"""Invariant 2-tori born at Neimark-Sacker points, continued in w: :func:`tori`.

At a Neimark-Sacker point of a periodic branch a complex pair of Floquet multipliers
mu = exp(+-i 2 pi rho) crosses the unit circle; the torus born there is, to first order,

    q(theta1, theta2) = q0(theta1) + eps Re[p(theta1) e^(i theta2)],  w2 = rho w,

with q0 the periodic orbit, p the critical Floquet eigenvector (Hill's method on the one-
frequency system, qvsym.hb.stability) and rho in (0, 1/2] (the representative that makes
w2 = Im s of the exponent in (0, w/2]). The torus is a solution of the two-frequency
harmonic balance of :mod:`qvsym.quasiperiodic.system` with ``"autonomous"`` excitation
(theta1 is locked to the forcing, theta2 is free), unknowns (C, w2, w) and the phase
condition <D2 C_ref, C> = 0 (the integral condition int q . d q_ref / d theta2 = 0 against
the previous point, which removes the theta2 shift). The first point is solved at a fixed
size eps of the quasi-periodic part along p (so that Newton cannot fall back onto the
periodic orbit, which solves the system for any w2), then the branch is followed by
pseudo-arclength. It ends

- where w leaves the range (status complete),
- where the quasi-periodic part shrinks back to zero (the torus collapses onto the periodic
  branch, at a Neimark-Sacker point of it: status complete, the w of the collapse
  extrapolated from the last points),
- where the corrector fails (status failed, with the step it failed at).
"""

from __future__ import annotations

import logging

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb.layout import Layout
from qvsym.hb.stability import hill_matrices
from qvsym.hb.system import harmonic_system
from qvsym.quasiperiodic.continuation import ArclengthSettings, arclength, newton, null_tangent
from qvsym.quasiperiodic.solution import QuasiPeriodicBranch, Torus, locked_ratio
from qvsym.quasiperiodic.system import two_frequency_system
from qvsym.results import COMPLETE, FAILED, STOPPED

__all__ = ["tori", "critical_mode", "torus_at"]

log = logging.getLogger(__name__)


def critical_mode(model, Q, omega):
    """The Neimark-Sacker exponent s = a + i w2 (w2 in (0, w/2]) of the periodic orbit Q at
    ``omega`` whose real part is nearest zero, and its Floquet vector p, complex (2H + 1, n) in
    the one-frequency layout. Hill's method on the harmonic system of H = len(Q)/n/2 harmonics
    that ``harmonic_system`` builds by its default method choice ("auto": closed form for a
    polynomial model, the exact switched projection or AFT otherwise)."""
    n = len(model.coordinates)
    H = (len(Q) // n - 1) // 2
    hs = harmonic_system(model, H)
    L2, L1, J = hill_matrices(hs, Q, omega)
    N = J.shape[0]
    L2inv = np.linalg.inv(L2)
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-L2inv @ J, -L2inv @ L1]])
    s, vec = np.linalg.eig(A)
    ok = (s.imag > 1e-9 * omega) & (s.imag <= omega / 2 * (1 + 1e-12))
    if not np.any(ok):
        raise InputError(f"no oscillatory Floquet exponent at w = {omega:g} rad/s: is this a Neimark-Sacker point?")
    j = np.flatnonzero(ok)[np.argmin(np.abs(s.real[ok]))]
    return complex(s[j]), vec[:N, j].reshape(2 * H + 1, n)


def _project_periodic(layout1, tr, Q=None, p=None):
    """The periodic orbit Q (one-frequency layout), or the mode Re[p(theta1) e^(i theta2)],
    on the two-frequency basis (K, n)."""
    t1, t2 = tr.grid
    E1 = layout1.basis(t1)[0]                                   # (G, 2H + 1)
    if p is None:
        g = E1 @ np.asarray(Q, dtype=float).reshape(2 * layout1.harmonics + 1, layout1.n_dof)
    else:
        g = np.real((E1 @ p) * np.exp(1j * t2)[:, None])
    return tr.P @ g


def torus_at(system, guess, tol=1e-11, reference=None):
    """Correct ``guess`` (a Torus) at its w by Newton on (C, w2) with the phase condition."""
    ref = guess.coefficients if reference is None else reference
    g = (system.truncation.D2 @ ref).ravel()
    w = guess.omega

    def fun(y):
        R, J, _, Jw2 = system.residual_jacobian(y[:-1], w, y[-1])
        return np.append(R, g @ y[:-1]), np.block([[J, Jw2[:, None]], [g[None, :], np.zeros((1, 1))]])

    y0 = np.append(guess.coefficients.ravel(), guess.omega2)
    scale = np.append(np.full(system.size, max(float(np.max(np.abs(y0[:-1]))), 1e-300)), abs(guess.omega2))
    y, its, ok = newton(fun, y0, tol, 30, scale)
    if not ok or system.quasi_amplitude(y[:-1]) < 1e-6 * system.quasi_amplitude(y0[:-1]):
        raise ConvergenceError(f"no torus near the guess at w = {w:g} rad/s ({its} Newton iterations"
                               f"{'' if ok else ', not converged'}): use a point nearer the branch")
    return Torus(system.model, system.truncation, system.truncation.blocks(y[:-1]), float(w), float(y[-1]))


def _checked_start(start):
    kind = getattr(start, "kind", None)
    if kind != "neimark-sacker":
        raise InputError(f"start must be a Neimark-Sacker Bifurcation of a Curve (curve.bifurcations), got "
                         f"{kind or type(start).__name__!r}")
    return np.asarray(start.Q, dtype=float), float(start.omega)


def _start_from_ns(model, start, harmonics, amplitude, lo, hi):
    """First torus point at a fixed size eps of the mode: (system, y0, growing direction u, eps, scale)."""
    Q, w_ns = _checked_start(start)
    n = len(model.coordinates)
    H = (len(Q) // n - 1) // 2
    layout1 = Layout(tuple(model.coordinates), H)
    system = two_frequency_system(model, (H, 3) if harmonics is None else harmonics, "autonomous")
    tr = system.truncation
    s, p = critical_mode(model, Q, w_ns)
    C0 = _project_periodic(layout1, tr, Q=Q)
    u = _project_periodic(layout1, tr, p=p)
    u /= system.quasi_amplitude(u.ravel())
    eps = 0.02 * float(np.sqrt(0.5 * np.sum(C0[1:] ** 2))) if amplitude is None else float(amplitude)
    N = system.size
    g, uf, x0 = (tr.D2 @ u).ravel(), u.ravel(), C0.ravel()

    def fixed_size(y):
        R, J, Jw, Jw2 = system.residual_jacobian(y[:N], y[N + 1], y[N])
        F = np.concatenate([R, [g @ y[:N], uf @ (y[:N] - x0) - eps]])
        top = np.column_stack([J, Jw2, Jw])
        return F, np.vstack([top, np.append(g, [0.0, 0.0]), np.append(uf, [0.0, 0.0])])

    scale = _scale(C0, s.imag, lo, hi)
    y0 = np.concatenate([x0 + eps * uf, [s.imag, w_ns]])
    y0, its, ok = newton(fixed_size, y0, 1e-10, 40, scale)
    if not ok:
        raise ConvergenceError(f"no torus of size {eps:.3g} near the Neimark-Sacker point at w = {w_ns:g} rad/s "
                               f"({its} Newton iterations): pass a smaller amplitude= or more harmonics")
    return system, y0, np.append(uf, [0.0, 0.0]), eps, scale


def _scale(C, w2, lo, hi):
    return np.append(np.full(C.size, max(float(np.max(np.abs(C))), 1e-300)), [abs(w2), max(hi - lo, 1e-9 * hi)])


def _start_from_torus(model, torus, harmonics, amplitude, direction, lo, hi):
    """A torus of a branch as the first point: (system, y0, direction in w, eps, scale)."""
    tr = torus.truncation
    if harmonics is not None and tuple(harmonics) != tr.harmonics:
        raise InputError(f"harmonics {harmonics!r} differ from the start torus's {tr.harmonics}; omit harmonics=")
    system = two_frequency_system(model, tr.harmonics, "autonomous", samples=tr.samples)
    torus = torus_at(system, torus)
    y0 = np.concatenate([torus.coefficients.ravel(), [torus.omega2, torus.omega]])
    way = np.zeros(y0.size)
    way[-1] = 1.0 if direction >= 0 else -1.0
    periodic = torus.coefficients[1:][~tr.quasi_mask()[1:]]
    eps = 0.02 * float(np.sqrt(0.5 * np.sum(periodic ** 2))) if amplitude is None else float(amplitude)
    return system, y0, way, eps, _scale(torus.coefficients, torus.omega2, lo, hi)


# long: the continuation and the three ways a branch ends are one story
def tori(model, start, omega, harmonics=None, amplitude=None, step=0.05, max_points=300, progress=None,
         direction=1):
    """The branch of invariant 2-tori born at the Neimark-Sacker point ``start``, continued in w.

    Parameters
    ----------
    model : Model or str
        With the parameter values of the curve the bifurcation was found on.
    start : Bifurcation or Torus
        A ``"neimark-sacker"`` entry of ``Curve.bifurcations`` (the branch leaves it in the
        direction in which the torus grows), or a :class:`Torus` of a branch (for example
        ``branch.at(w)``) continued in the sense ``direction`` of w.
    omega : (lo, hi)
        Range of w (rad/s) inside which the torus is followed.
    harmonics : (H1, H2), optional
        Box truncation; default (H of the curve, 3), or the start torus's.
    amplitude : float, optional
        Size (RMS, coordinate units) of the quasi-periodic part at the first point from a
        Neimark-Sacker point; default 2 % of the RMS of the periodic orbit's harmonics (of the
        part with k2 = 0 for a Torus start).
        The torus counts as collapsed onto the periodic branch below half of it.
    step : float
        First continuation step (scaled arclength).
    max_points : int
    progress : callable (count, omega, rotation_number) or None
        Called after every accepted point (the continuation takes seconds to minutes);
        without it the progress is logged (INFO) every 20 points.
    direction : +1 or -1
        Sense of w from a Torus start.

    Returns
    -------
    QuasiPeriodicBranch (kind "torus"); ``.at(w)`` gives a :class:`Torus`.
    """
    from qvsym.model.catalog import load_model
    from qvsym.quasiperiodic.solution import Torus as TorusType

    model = load_model(model)
    lo, hi = (float(v) for v in omega)
    if not lo < hi:
        raise InputError(f"omega must be a range lo < hi (rad/s), got {omega!r}")
    if isinstance(start, TorusType):
        system, y0, way, eps, scale = _start_from_torus(model, start, harmonics, amplitude, direction, lo, hi)
    else:
        system, y0, way, eps, scale = _start_from_ns(model, start, harmonics, amplitude, lo, hi)
    tr, N = system.truncation, system.size
    ref = {"g": (tr.D2 @ tr.blocks(y0[:N])).ravel()}
    w_first = float(y0[N + 1])

    def fun(y):
        R, J, Jw, Jw2 = system.residual_jacobian(y[:N], y[N + 1], y[N])
        return np.append(R, ref["g"] @ y[:N]), np.vstack([np.column_stack([J, Jw2, Jw]),
                                                           np.append(ref["g"], [0.0, 0.0])])

    t0 = null_tangent(fun(y0)[1], scale)
    if float(way @ t0) < 0:     # from an NS point: away from the periodic orbit (the torus grows)
        t0 = -t0
    history = [system.quasi_amplitude(y0[:N])]

    def stop(y, previous):
        ref["g"] = (tr.D2 @ tr.blocks(y[:N])).ravel()
        a = system.quasi_amplitude(y[:N])
        history.append(a)
        if not lo <= y[N + 1] <= hi:
            return f"reached the end of the range at w = {y[N + 1]:.6g} rad/s"
        mask = tr.quasi_mask()
        crossed = float(np.sum(tr.blocks(y[:N])[mask] * tr.blocks(previous[:N])[mask])) < 0
        if crossed or (a < 0.5 * eps and a < history[-2]):
            a0, w0, w1 = history[-2], previous[N + 1], y[N + 1]
            # w - w_NS is proportional to a^2 near a Neimark-Sacker point, on both sides of it
            # (a crossed branch is the same torus shifted by pi in theta2): the vertex of that parabola
            w_end = w0 + (w1 - w0) * a0 ** 2 / (a0 ** 2 - a ** 2)
            ref["collapse"] = float(w_end)
            return (f"collapsed onto the periodic branch (quasi-periodic part -> 0) near w = {w_end:.6g} rad/s, "
                    "a Neimark-Sacker point of it")
        return None

    def report(k, y):
        if progress is not None:
            progress(k, float(y[N + 1]), float(y[N] / y[N + 1]))
        elif k % 20 == 0:
            log.info("torus branch: %d points, w = %.6g rad/s", k, y[N + 1])

    settings = ArclengthSettings(step=step, max_points=max_points)
    points, reason, code, retries = arclength(fun, y0, t0, scale, settings, stop, report)
    status = {0: COMPLETE, 1: STOPPED, -1: FAILED}[code]
    if retries:
        reason += f"; {retries} corrector failure(s) retried with a halved step"
    if status != COMPLETE:
        log.warning("torus branch from w = %.6g rad/s: %s", w_first, reason)
    w, w2 = points[:, N + 1], points[:, N]
    C = points[:, :N].reshape(len(points), tr.width, tr.n_dof)
    amp = np.array([system.quasi_amplitude(c) for c in C])
    locked = [(i, f) for i, f in enumerate(locked_ratio(r) for r in w2 / w) if f is not None]
    return QuasiPeriodicBranch(model, tr, w, w2, C, amp, locked, status, reason, retries, "torus",
                               lambda guess: torus_at(system, guess), ref.get("collapse"))
