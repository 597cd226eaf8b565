"""A path tracker for polynomial homotopies in complex projective space.

A homotopy H(X, t) = 0 (any object with ``evaluate(X, t) -> (H, dH/dX, dH/dt)``, X of shape
(m, B), t complex of shape (B,); one with data per path also has ``restrict(idx)``, the
homotopy of the paths idx of its batch) defines B solution paths X(t). :func:`track` follows them
along a path t(s) of the complex t-plane, all at once, each with its own step:

- predictor: the classical fourth-order Runge-Kutta step of the Davidenko equation
  dH/dX X' = -dH/dt t'(s);
- corrector: at most ``max_newton`` Newton iterations at the new s; the step is accepted when
  the last correction is below ``tol`` relative to |X| and the corrections contract;
- step control: halved on rejection, doubled after three accepted steps in a row, never above
  ``max_step``; a path whose step falls below ``min_step`` has failed.

The endgame near t = 1 (where paths may go to infinity or meet a multiple root) is in
:mod:`~qvsym.steady_states.homotopy`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TrackerSettings", "track", "real_segment"]


@dataclass(frozen=True)
class TrackerSettings:
    """Step control of :func:`track` (s is the path parameter) and the endgame levels.

    Attributes
    ----------
    tol : float
        Newton correction (relative to max |X|) below which a step is accepted.
    max_newton : int
        Newton iterations per step.
    first_step, min_step, max_step : float
        Step sizes in s.
    max_steps : int
        Steps per path and segment before it is declared failed.
    endgame_radius : float
        The paths are tracked to t = 1 - endgame_radius before the endgame.
    endgame_levels : int
        The endgame tracks on to t = 1 - endgame_radius 10^-k, k = 1..endgame_levels.
    """

    tol: float = 1e-8
    max_newton: int = 3
    first_step: float = 0.01
    min_step: float = 1e-12
    max_step: float = 0.05
    max_steps: int = 20_000
    endgame_radius: float = 0.05
    endgame_levels: int = 11


def real_segment(t0, t1):
    """The path t(s) = t0 + s (t1 - t0), s in [0, 1]."""
    def path(s):
        return t0 + s * (t1 - t0), np.full(np.shape(s), t1 - t0, dtype=complex)
    return path


def _solve(A, b):
    """Solutions of A[..., :, :] x = b for A (m, m, B), b (m, B); nan where singular."""
    Am = np.moveaxis(A, -1, 0)
    bm = np.moveaxis(b, -1, 0)[..., None]
    try:
        return np.moveaxis(np.linalg.solve(Am, bm)[..., 0], 0, -1)
    except np.linalg.LinAlgError:  # fallback: one singular matrix in the batch; the others solved one by one
        out = np.full(bm.shape[:-1], np.nan + 0j)
        for k in range(Am.shape[0]):
            try:
                out[k] = np.linalg.solve(Am[k], bm[k])[:, 0]
            except np.linalg.LinAlgError:  # fallback: nan, so the step is rejected and the path counted if lost
                pass
        return np.moveaxis(out, 0, -1)


def _part(hom, idx):
    """``hom`` for the paths ``idx`` of its batch: a homotopy with per-path data (a method
    ``restrict(idx)``) is restricted, any other is the same for every path."""
    restrict = getattr(hom, "restrict", None)
    return hom if restrict is None else restrict(idx)


def _velocity(hom, X, s, path):
    t, dt = path(s)
    _, HX, Ht = hom.evaluate(X, t)
    return -_solve(HX, Ht * dt[None, :])


def _predict(hom, X, s, h, path):
    """One RK4 step of dX/ds = -HX^-1 Ht t'(s)."""
    k1 = _velocity(hom, X, s, path)
    k2 = _velocity(hom, X + 0.5 * h * k1, s + 0.5 * h, path)
    k3 = _velocity(hom, X + 0.5 * h * k2, s + 0.5 * h, path)
    k4 = _velocity(hom, X + h * k3, s + h, path)
    return X + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _correct(hom, X, t, tol, iterations):
    """Newton on H(., t) = 0; returns (X, converged (B,)). A path stops iterating once its
    correction is below ``tol`` (relative to max |X|); one whose corrections stop contracting
    (or that becomes singular) has failed."""
    X = np.array(X)
    last = np.full(X.shape[1], np.inf)
    ok = np.zeros(X.shape[1], dtype=bool)
    bad = np.zeros(X.shape[1], dtype=bool)
    for _ in range(iterations):
        idx = np.flatnonzero(~ok & ~bad)
        if idx.size == 0:
            break
        H, HX, _ = _part(hom, idx).evaluate(X[:, idx], t[idx])
        dX = _solve(HX, -H)
        Xn = X[:, idx] + dX
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.max(np.abs(dX), axis=0) / np.maximum(np.max(np.abs(Xn), axis=0), 1e-300)
        fail = ~np.isfinite(rel) | (rel > 0.5 * last[idx])
        X[:, idx[~fail]] = Xn[:, ~fail]
        bad[idx[fail]] = True
        ok[idx[~fail & (rel <= tol)]] = True
        last[idx] = np.where(np.isfinite(rel), rel, np.inf)
    return X, ok


def track(hom, X, path, settings=TrackerSettings(), s_end=1.0):
    """Follow the paths from s = 0 (X of shape (m, B), on the paths) to s = ``s_end``.

    Returns
    -------
    X : ndarray, shape (m, B), complex
        The points at s_end (the last point reached where a path failed).
    ok : ndarray, shape (B,), bool
        False where the step fell below ``min_step`` or ``max_steps`` was exceeded.
    steps : int
        Accepted steps summed over the paths.
    """
    X = np.array(X, dtype=complex)
    B = X.shape[1]
    s = np.zeros(B)
    h = np.full(B, min(settings.first_step, settings.max_step) * s_end)
    run = np.zeros(B, dtype=int)
    count = np.zeros(B, dtype=int)
    active = np.ones(B, dtype=bool)
    ok = np.ones(B, dtype=bool)
    while active.any():
        idx = np.flatnonzero(active)
        ha = np.minimum(h[idx], s_end - s[idx])
        sub = _part(hom, idx)
        Xp = _predict(sub, X[:, idx], s[idx], ha, path)
        t_new = path(s[idx] + ha)[0]
        Xc, good = _correct(sub, Xp, t_new, settings.tol, settings.max_newton)
        acc, rej = idx[good], idx[~good]
        X[:, acc] = Xc[:, good]
        s[acc] += ha[good]
        run[acc] += 1
        count[acc] += 1
        grow = acc[run[acc] >= 3]
        h[grow] = np.minimum(2.0 * h[grow], settings.max_step * s_end)
        run[grow] = 0
        h[rej] *= 0.5
        run[rej] = 0
        done = acc[s[acc] >= s_end * (1 - 1e-14)]
        active[done] = False
        lost = idx[(h[idx] < settings.min_step * s_end) | (count[idx] > settings.max_steps)]
        ok[lost] = False
        active[lost] = False
    return X, ok, int(count.sum())
