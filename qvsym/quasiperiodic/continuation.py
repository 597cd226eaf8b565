"""Newton's method and pseudo-arclength continuation for the two-frequency systems.

A small, self-contained core (the one-frequency core in qvsym.hb.branch is bound to its
``Problem``): unknowns y (the continuation variable last), a map F(y) with m = len(y) - 1
equations and its Jacobian (m, m + 1). Steps are taken in scaled unknowns z = y / scale.
Predictor y + h t (t the unit null vector of dF/dy, oriented as the previous one), corrector
Newton on [F(y); t . (z - z_pred)] = 0; the step grows after a quick corrector and halves
after a failed one, down to ``min_step`` where the continuation stops with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["newton", "null_tangent", "ArclengthSettings", "arclength"]


def newton(fun, y, tol=1e-10, max_iterations=30, scale=None):
    """Solve F(y) = 0 for a square system; fun(y) -> (F, J). Returns (y, iterations, converged).

    Converged when the scaled step |dy / scale|_inf falls below ``tol`` (without ``scale``:
    |dy|_inf below ``tol`` times |y|_inf)."""
    y = np.array(y, dtype=float)
    for it in range(1, max_iterations + 1):
        F, J = fun(y)
        if not np.all(np.isfinite(F)) or not np.all(np.isfinite(J)):
            return y, it, False
        try:
            dy = np.linalg.solve(J, -F)
        except np.linalg.LinAlgError:  # fallback: a singular Jacobian is reported as not converged
            return y, it, False
        y = y + dy
        s = np.max(np.abs(y)) if scale is None else np.asarray(scale, dtype=float)
        if np.max(np.abs(dy / s)) < tol:
            return y, it, True
    return y, max_iterations, False


def null_tangent(J, scale, previous=None):
    """Unit tangent (scaled unknowns) of F(y) = 0 from its Jacobian J (m, m + 1), oriented as
    ``previous``: the solution of [J diag(scale); previous^T] z = [0; 1] (one solve), or the last
    right singular vector without a previous tangent or where that system is singular."""
    Js = J * scale[None, :]
    if previous is not None:
        try:
            z = np.linalg.solve(np.vstack([Js, previous]), np.append(np.zeros(J.shape[0]), 1.0))
        except np.linalg.LinAlgError:  # fallback: a singular bordered matrix, the SVD below decides
            z = None
        if z is not None and np.all(np.isfinite(z)):
            return z / np.linalg.norm(z)
    _, _, Vt = np.linalg.svd(Js)
    t = Vt[-1]
    if previous is not None and float(t @ previous) < 0:
        t = -t
    return t


@dataclass(frozen=True)
class ArclengthSettings:
    """Step control of :func:`arclength` (scaled arclength units)."""

    step: float = 0.05
    min_step: float = 1e-5
    max_step: float = 0.5
    max_points: int = 400
    tol: float = 1e-10
    max_iterations: int = 12


def arclength(fun, y0, t0, scale, settings=ArclengthSettings(), stop=None, progress=None):
    """Follow F(y) = 0 from (y0, unit tangent t0 in scaled unknowns).

    Parameters
    ----------
    fun : callable y -> (F (m,), J (m, m + 1))
    y0 : ndarray (m + 1,)
        A solution.
    t0 : ndarray (m + 1,)
        Its tangent (scaled unknowns, unit length, the direction to go).
    scale : ndarray (m + 1,)
    settings : ArclengthSettings
    stop : callable (y, y_previous) -> str or None
        A reason to end the branch after accepting y (None to go on).
    progress : callable (count, y) or None

    Returns
    -------
    (points (M, m + 1), reason str, status int: 0 ended by ``stop``, 1 at max_points, -1 corrector failure,
     retries int: halved steps)
    """
    scale = np.asarray(scale, dtype=float)
    y, t, h = np.array(y0, dtype=float), np.array(t0, dtype=float), settings.step
    points, retries = [y.copy()], 0
    while len(points) < settings.max_points:
        yp = y + h * t * scale

        def bordered(yy, yp=yp, t=t):
            F, J = fun(yy)
            return np.append(F, t @ ((yy - yp) / scale)), np.vstack([J, t / scale])

        ynew, its, ok = newton(bordered, yp, settings.tol, settings.max_iterations, scale)
        if not ok:
            retries += 1
            h *= 0.5
            if h < settings.min_step:
                return np.array(points), (f"the corrector failed at step {h * 2:.2g} (scaled arclength) "
                                          f"after {retries} halvings near the last point"), -1, retries
            continue
        _, J = fun(ynew)
        t = null_tangent(J, scale, t)
        points.append(ynew)
        reason = stop(ynew, y) if stop is not None else None
        y = ynew
        if progress is not None:
            progress(len(points), y)
        if reason:
            return np.array(points), reason, 0, retries
        if its <= 4:
            h = min(h * 1.5, settings.max_step)
    return np.array(points), f"stopped at max_points = {settings.max_points}", 1, retries
