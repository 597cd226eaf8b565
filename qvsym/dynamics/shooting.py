"""Periodic orbits of the stroboscopic map by Newton shooting, and their Floquet multipliers.

The stroboscopic (Poincare) map P advances a state y = [q, q'] at forcing phase 0 by one
forcing period T = 2 pi / omega. A period-p orbit is a fixed point of P^p; Newton shooting
solves G(y) = P^p(y) - y = 0 with the Jacobian M - I, M = dP^p/dy the monodromy matrix. At
the solution the eigenvalues of M are the Floquet multipliers mu_i and the Lyapunov
exponents of the orbit are exactly lambda_i = log|mu_i| / (p T) (1/s): for periodic motion
the exponents need no long QR average.

Two maps share one interface (:class:`PeriodMap`):

- :class:`RK4Map`: the RK4 integrator of :mod:`qvsym.dynamics.variational`; M is the exact
  derivative of the RK4 map (tangent carried without re-orthonormalisation);
- :class:`NewmarkMap`: the Newmark integrator of :mod:`qvsym.time.newmark` (bifurcation
  diagrams and basins run on it); M by central differences from one batched run of 2d + 1
  trajectories.

A fixed point of P^p is also one of P^(kp): :func:`periodic_orbit` reports the minimal
period q (the smallest divisor of p whose return closes) and the multipliers of P^q.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from qvsym.errors import InputError

__all__ = ["PeriodMap", "RK4Map", "NewmarkMap", "PeriodicOrbit", "shoot", "periodic_orbit", "newton_scale"]


class PeriodMap(Protocol):
    """What Newton shooting needs of an integrator: whole forcing periods from phase 0.

    Attributes ``omega`` (rad/s), ``steps_per_period``, ``integrator`` (name) and
    ``newton_tol`` (the residual a converged orbit reaches, relative to the orbit's size).
    """

    omega: float
    steps_per_period: int
    integrator: str
    newton_tol: float

    def advance(self, Y, periods):
        """Poincare samples (d, periods, B) after each period, final states (d, B), diverged (B,)."""

    def jacobian(self, y, periods):
        """(P^periods(y) (d,), M (d, d)) for one state y (d,); (None, None) if it diverged."""


class RK4Map:
    """The RK4 stroboscopic map of ``model`` at ``omega`` (exact monodromy from the tangent flow)."""

    integrator = "rk4"
    newton_tol = 1e-10

    def __init__(self, model, omega, steps_per_period=128, bound=None, backend="auto"):
        from qvsym.codegen.loader import time_domain

        self.model = model
        self.omega = float(omega)
        self.steps_per_period = int(steps_per_period)
        self.bound = bound
        self.backend = backend
        self.time_module = time_domain(model)

    def run(self, Y, periods, t0=0.0, **options):
        """:func:`~qvsym.dynamics.variational.integrate_variational` of ``periods`` periods from
        the states Y at time t0 (a multiple of T), with this map's model, step and bound."""
        from qvsym.dynamics.variational import integrate_variational

        return integrate_variational(self.model, self.omega, Y, t0, int(periods), self.steps_per_period,
                                     bound=self.bound, backend=self.backend, time_module=self.time_module,
                                     **options)

    def _run(self, Y, periods, **kw):
        return self.run(Y, periods, 0.0, **kw)

    def advance(self, Y, periods, record=0):
        hit = _recalled(self, Y, periods) if not record else None
        if hit is not None:
            return hit
        run = self._run(Y, periods, tangent=False, record=record)
        return run.poincare, run.final, np.asarray(run.diverged)

    def jacobian(self, y, periods):
        y = np.asarray(y, dtype=float)
        run = self._run(y, periods, monodromy=True)
        _remember(self, y, periods, run.poincare[:, :, :1], run.final[:, :1], np.asarray(run.diverged[:1]))
        if run.diverged[0]:
            return None, None
        return run.final[:, 0], run.tangent[:, :, 0]


class NewmarkMap:
    """The Newmark stroboscopic map of ``model`` at ``omega`` (monodromy by central differences)."""

    integrator = "newmark"
    newton_tol = 1e-9

    def __init__(self, model, omega, steps_per_period=128, bound=None, backend="auto", step=1e-6):
        self.model = model
        self.omega = float(omega)
        self.steps_per_period = int(steps_per_period)
        self.bound = bound
        self.backend = backend
        self.step = float(step)

    def advance(self, Y, periods):
        from qvsym.time.newmark import integrate

        hit = _recalled(self, Y, periods)
        if hit is not None:
            return hit
        Y = np.asarray(Y, dtype=float)
        Y = Y[:, None] if Y.ndim == 1 else Y
        n = Y.shape[0] // 2
        sim = integrate(self.model, self.omega, x0=Y[:n], v0=Y[n:], periods=int(periods), transient=0,
                        steps_per_period=self.steps_per_period, bound=self.bound, backend=self.backend, tol=1e-12)
        final = np.concatenate([np.asarray(sim.final_q), np.asarray(sim.final_qd)], axis=0)
        return np.asarray(sim.poincare)[:, 1:, :], final, np.asarray(sim.diverged, dtype=bool)

    def jacobian(self, y, periods):
        y = np.asarray(y, dtype=float)
        d = y.size
        h = self.step * np.maximum(np.abs(y), 1e-3 * max(float(np.max(np.abs(y))), 1e-9))
        Y = np.repeat(y[:, None], 2 * d + 1, axis=1)
        for j in range(d):
            Y[j, 1 + j] += h[j]
            Y[j, 1 + d + j] -= h[j]
        samples, final, diverged = self.advance(Y, periods)
        _remember(self, y, periods, samples[:, :, :1], final[:, :1], diverged[:1])
        if np.any(diverged):
            return None, None
        M = (final[:, 1:1 + d] - final[:, 1 + d:]) / (2 * h[None, :])
        return final[:, 0], M


def _remember(pmap, y, periods, samples, final, diverged):
    """Keep the run of the unperturbed state of the last Jacobian: Newton's next question is
    usually where that state goes (the cycle points of the converged orbit)."""
    pmap._last = (np.asarray(y, dtype=float).tobytes(), int(periods), samples, final, diverged)


def _recalled(pmap, Y, periods):
    last = getattr(pmap, "_last", None)
    Y = np.asarray(Y, dtype=float)
    if last is None or Y.ndim != 1 or last[1] != int(periods) or last[0] != Y.tobytes():
        return None
    return last[2], last[3], last[4]


@dataclass(frozen=True)
class PeriodicOrbit:
    """A periodic orbit found by Newton shooting.

    Attributes
    ----------
    period : int
        Minimal period q, in forcing periods.
    point : ndarray (d,)
        State [q, q'] on the orbit at forcing phase 0 (SI).
    cycle : ndarray (d, q)
        The q Poincare points of the orbit, starting at ``point``.
    multipliers : ndarray (d,) complex
        Floquet multipliers (eigenvalues of the monodromy of P^q), by decreasing modulus.
    exponents : ndarray (d,)
        Lyapunov exponents log|mu_i| / (q T), 1/s, descending.
    residuals : list of float
        Newton residuals max_j |P^p(y)_j - y_j| / scale_j per iteration.
    closure : float
        Return distance |P^q(y) - y| / scale of the orbit (the minimal-period check).
    shooting_period : int
        The p of P^p that Newton solved (a multiple of ``period``).
    omega : float
        Exciter frequency, rad/s.
    steps_per_period : int
    integrator : str
        "rk4" or "newmark".
    """

    period: int
    point: np.ndarray
    cycle: np.ndarray
    multipliers: np.ndarray
    exponents: np.ndarray
    residuals: list
    closure: float
    shooting_period: int
    omega: float
    steps_per_period: int
    integrator: str
    extra: dict = field(default_factory=dict)

    @property
    def stable(self) -> bool:
        """All multipliers inside the unit circle."""
        return bool(np.max(np.abs(self.multipliers)) < 1.0)

    def distance(self, y, scale):
        """Relative distance max_j |y_j - c_j| / scale_j of the state(s) y (d,) or (d, K) to the
        nearest point c of the cycle; shape () or (K,)."""
        y = np.asarray(y, dtype=float)
        Y = y[:, None] if y.ndim == 1 else y
        s = np.asarray(scale, dtype=float)[:, None, None]
        dist = np.max(np.abs(Y[:, :, None] - self.cycle[:, None, :]) / s, axis=0).min(axis=1)
        return float(dist[0]) if y.ndim == 1 else dist

    def summary(self):
        """JSON-ready description: period, point, cycle (q points), |mu|, arg mu / pi, exponents, Newton residuals."""
        return {"period": self.period, "point": self.point.tolist(), "cycle": self.cycle.T.tolist(),
                "multiplier_abs": np.abs(self.multipliers).tolist(),
                "multiplier_angle_over_pi": (np.angle(self.multipliers) / np.pi).tolist(),
                "exponents": self.exponents.tolist(), "newton_residuals": list(self.residuals),
                "closure": self.closure, "shooting_period": self.shooting_period,
                "steps_per_period": self.steps_per_period, "integrator": self.integrator}


def newton_scale(scale):
    """Per-component size for relative residuals: ``scale`` floored at 1e-6 of its largest entry."""
    s = np.asarray(scale, dtype=float)
    return np.maximum(s, 1e-6 * max(float(np.max(s)), 1e-300))


def shoot(pmap, y, periods, scale, tol=None, max_iter=15, max_step=0.1):
    """Newton shooting for a fixed point of P^periods from the state y.

    Parameters
    ----------
    pmap : PeriodMap
    y : array (d,)
        Starting state (a Poincare sample of the trajectory).
    periods : int
        p of P^p.
    scale : array (d,)
        Size of each component; residuals and step limits are relative to it.
    tol : float, optional
        Residual max_j |G_j| / scale_j that counts as converged (default ``pmap.newton_tol``).
    max_iter : int
    max_step : float
        Largest Newton step, relative to ``scale`` (a damped step beyond it).

    Returns
    -------
    (point (d,) or None, monodromy (d, d) or None, residuals list)
    """
    tol = float(pmap.newton_tol if tol is None else tol)
    s = newton_scale(scale)
    y = np.array(y, dtype=float)
    residuals = []
    for _ in range(int(max_iter)):
        yp, M = pmap.jacobian(y, periods)
        if yp is None:
            return None, None, residuals
        G = yp - y
        r = float(np.max(np.abs(G) / s))
        residuals.append(r)
        if not math.isfinite(r) or r > 1e3:
            return None, None, residuals
        if r <= tol:
            return y, M, residuals
        try:
            dy = np.linalg.solve(M - np.eye(y.size), -G)
        except np.linalg.LinAlgError:  # fallback: a singular Newton matrix is a failed shooting (None + residuals)
            return None, None, residuals
        big = float(np.max(np.abs(dy) / s))
        y = y + (dy * min(1.0, max_step / big) if big > 0 else 0.0)
    return None, None, residuals


def _exponents(multipliers, periods, omega):
    with np.errstate(divide="ignore"):
        lam = np.log(np.abs(multipliers)) / (periods * 2 * math.pi / omega)
    return np.sort(lam)[::-1]


def periodic_orbit(pmap, y, periods, scale, closure_tol=None, max_iter=15):
    """The periodic orbit through a fixed point of P^periods near y, with its minimal period.

    Newton shooting (:func:`shoot`) on P^p from y; then the minimal period q is the smallest
    divisor of p with |P^q(y*) - y*| / scale <= ``closure_tol`` (default 100 times the map's
    Newton tolerance), and the multipliers are those of P^q at y*.

    Returns
    -------
    PeriodicOrbit or None (Newton did not converge).
    """
    p = int(periods)
    if p < 1:
        raise InputError("periods must be at least 1")
    point, M, residuals = shoot(pmap, y, p, scale, max_iter=max_iter)
    if point is None:
        return None
    s = newton_scale(scale)
    samples, _, diverged = pmap.advance(point, p)
    if diverged[0]:
        return None
    cycle = np.concatenate([point[:, None], samples[:, :-1, 0]], axis=1)  # (d, p)
    closure_tol = 100 * pmap.newton_tol if closure_tol is None else float(closure_tol)
    q, closure = p, float(np.max(np.abs(samples[:, -1, 0] - point) / s))
    for cand in range(1, p):
        if p % cand:
            continue
        gap = float(np.max(np.abs(samples[:, cand - 1, 0] - point) / s))
        if gap <= closure_tol:
            q, closure = cand, gap
            break
    if q < p:
        _, M = pmap.jacobian(point, q)
        if M is None:
            return None
    mu = np.linalg.eigvals(M)
    mu = mu[np.argsort(-np.abs(mu), kind="stable")]
    return PeriodicOrbit(period=q, point=point, cycle=cycle[:, :q].copy(), multipliers=mu,
                         exponents=_exponents(mu, q, pmap.omega), residuals=residuals, closure=closure,
                         shooting_period=p, omega=pmap.omega, steps_per_period=pmap.steps_per_period,
                         integrator=pmap.integrator)
