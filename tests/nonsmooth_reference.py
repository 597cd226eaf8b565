"""Independent references for the non-smooth tests: numpy and scipy only, no qvsym solver.

- :func:`plain_aft_solve`: harmonic balance by plain AFT (N samples, numpy FFT) with a plain
  Newton corrector and a finite-difference Jacobian, for x'' + f(x, x', t) = 0 with f written
  out by hand;
- :func:`integrate`: ``scipy.integrate.solve_ivp(method="DOP853")`` with every switching
  function as a terminal event, restarted at each contact, so that no step crosses a kink or
  a jump of the vector field (the error stays at the integrator's tolerance);
- :func:`periodic_orbit`: Newton shooting on the period map built on :func:`integrate`, with
  the monodromy matrix by central differences: the exact periodic orbit near a harmonic-
  balance state and its Floquet multipliers.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

RTOL = 1e-12
ATOL = 1e-13


def bump_stop(c=0.05, kb=20.0, g=0.5, F=0.1):
    """x'' + c x' + x + kb max(0, x - g) = F cos(w t) as (rhs(t, y, w), switches(t, y))."""

    def rhs(t, y, w):
        x, v = y
        return np.array([v, F * math.cos(w * t) - c * v - x - kb * max(0.0, x - g)])

    return rhs, [lambda t, y: y[0] - g]


def integrate(rhs, y0, t0, t1, w, switches, max_segments=100000):
    """y(t1) from y(t0) = y0, restarting DOP853 at every zero of a switching function."""
    y, t = np.array(y0, dtype=float), float(t0)
    events = []
    for s in switches:
        def ev(tt, yy, s=s):
            return s(tt, yy)
        ev.terminal = True
        events.append(ev)
    for _ in range(max_segments):
        if t >= t1:
            return y
        sol = solve_ivp(lambda tt, yy: rhs(tt, yy, w), (t, t1), y, method="DOP853", rtol=RTOL, atol=ATOL,
                        events=events or None)
        y, t = sol.y[:, -1], sol.t[-1]
        if sol.status == 1:  # an event: step just past it so it is not found again
            step = 1e-12 * max(1.0, abs(t))
            sol2 = solve_ivp(lambda tt, yy: rhs(tt, yy, w), (t, min(t + step, t1)), y, method="DOP853",
                             rtol=RTOL, atol=ATOL)
            y, t = sol2.y[:, -1], sol2.t[-1]
        elif sol.status != 0:
            raise RuntimeError(sol.message)
    raise RuntimeError("too many switching events")


def period_map(rhs, switches, w):
    T = 2 * math.pi / w

    def P(y):
        return integrate(rhs, y, 0.0, T, w, switches)

    return P


def monodromy_at(rhs, switches, y, w, h=1e-6):
    """Monodromy matrix of the period map at y (central differences, no Newton)."""
    P = period_map(rhs, switches, w)
    y = np.asarray(y, dtype=float)
    return np.column_stack([(P(y + h * e) - P(y - h * e)) / (2 * h) for e in np.eye(y.size)])


def periodic_orbit(rhs, switches, y0, w, tol=1e-11, max_iter=20, h=1e-6):
    """(y*, multipliers): y* = P(y*) by Newton from y0, the monodromy matrix by central
    differences of P (errors about h^2 and RTOL / h)."""
    P = period_map(rhs, switches, w)
    y = np.array(y0, dtype=float)
    n = y.size
    for _ in range(max_iter):
        Py = P(y)
        Mono = np.column_stack([(P(y + h * e) - P(y - h * e)) / (2 * h) for e in np.eye(n)])
        dy = np.linalg.solve(Mono - np.eye(n), -(Py - y))
        y = y + dy
        if np.max(np.abs(dy)) < tol:
            break
    Mono = np.column_stack([(P(y + h * e) - P(y - h * e)) / (2 * h) for e in np.eye(n)])
    return y, np.linalg.eigvals(Mono)


def plain_aft_residual(Q, w, force, H, N):
    """Harmonic-balance residual (2H + 1,) of x'' + force(x, v, t) = 0 by plain AFT: layout
    [x0, xc1, xs1, ..., xcH, xsH], projection (1/2pi) int for k = 0, (1/pi) int otherwise."""
    th = 2 * np.pi * np.arange(N) / N
    k = np.arange(1, H + 1)
    cos, sin = np.cos(np.outer(th, k)), np.sin(np.outer(th, k))
    a, b = Q[1::2], Q[2::2]
    x = Q[0] + cos @ a + sin @ b
    v = w * (-sin @ (k * a) + cos @ (k * b))
    acc = w * w * (-cos @ (k * k * a) - sin @ (k * k * b))
    r = acc + force(x, v, th / w)
    out = np.empty(2 * H + 1)
    out[0] = r.mean()
    out[1::2] = 2 * (r @ cos) / N
    out[2::2] = 2 * (r @ sin) / N
    return out


def plain_aft_solve(Q0, w, force, H, N, tol=1e-12, max_iter=50, h=1e-7):
    """Newton with a central-difference Jacobian on :func:`plain_aft_residual` from Q0."""
    Q = np.array(Q0, dtype=float)
    for _ in range(max_iter):
        R = plain_aft_residual(Q, w, force, H, N)
        J = np.column_stack([(plain_aft_residual(Q + h * e, w, force, H, N)
                              - plain_aft_residual(Q - h * e, w, force, H, N)) / (2 * h) for e in np.eye(Q.size)])
        dQ = np.linalg.solve(J, -R)
        Q = Q + dQ
        if np.max(np.abs(dQ)) < tol:
            return Q
    raise RuntimeError("plain AFT Newton did not converge")
