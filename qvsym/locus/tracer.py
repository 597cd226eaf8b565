"""Continuation of one bifurcation locus inside the box of its two parameters, and the exact
location of the special points on it (used by :mod:`qvsym.locus.loci`).

The unknowns are y = (Y, b), Y = (Q, a[, kappa]) (:mod:`qvsym.locus.augmented`), scaled by the size
of Q, the widths of the ranges of a and b and, for kappa, by w. Each step is the continuation
core's (:func:`qvsym.hb.branch.correct`, :func:`qvsym.hb.branch.tangent`): predictor along the
tangent, Newton on the hyperplane normal to it, step size from the Newton count; the borders of
the augmented system are renewed at every accepted point. A locus stops exactly on the edge of
the box (the crossing step is corrected onto the edge), or closes on itself. The single-branch
tracer :func:`qvsym.hb.continuation.continue_branch` bounds one parameter only; a locus needs
the box and the closed curves, hence this loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from qvsym.hb.branch import BranchPoint, ContinuationSettings, correct, keeps_direction, tangent
from qvsym.results import COMPLETE, FAILED, STOPPED

__all__ = ["Box", "LocusPoint", "locus_scale", "locus_point", "trace_locus", "locate_special_points",
           "LOCUS_SETTINGS"]

#: step control of the locus continuation (in the scaled unknowns: ds_max 0.02 is 2 % of the box)
LOCUS_SETTINGS = ContinuationSettings(tol=1e-10, max_newton=12, ds_min=1e-7, ds_max=0.02, ds0=0.004, min_cos=0.9)


class LocusPoint(BranchPoint):
    """A converged point of a locus: a BranchPoint over (Y, b) with its bifurcation condition and
    the augmented problem it solves."""

    __slots__ = ("condition", "problem")


@dataclass(frozen=True)
class Box:
    """The ranges of a and b; scaled coordinates are (x - lo) / width."""

    a: tuple
    b: tuple

    def inside(self, a, b, slack=0.0):
        wa, wb = self.a[1] - self.a[0], self.b[1] - self.b[0]
        return (self.a[0] - slack * wa <= a <= self.a[1] + slack * wa) and \
            (self.b[0] - slack * wb <= b <= self.b[1] + slack * wb)

    def widths(self):
        return self.a[1] - self.a[0], self.b[1] - self.b[0]

    def exit(self, a0, b0, a1, b1):
        """(fraction of the step, coordinate 0 for a / 1 for b, bound) where the step from
        inside (a0, b0) to (a1, b1) first crosses the edge; None if it stays inside."""
        best = None
        for k, (x0, x1, (lo, hi)) in enumerate(((a0, a1, self.a), (b0, b1, self.b))):
            for bound in (lo, hi):
                if (x0 - bound) * (x1 - bound) < 0 or (x1 == bound and x0 != bound):
                    f = (bound - x0) / (x1 - x0)
                    if best is None or f < best[0]:
                        best = (f, k, bound)
        return best


def locus_scale(problem, y, box):
    """Scale of (Y, b): Q by max |Q|, a and b by the widths of their ranges, kappa by w."""
    N = problem.system.size
    wa, wb = box.widths()
    s = [np.full(N, max(float(np.max(np.abs(y[:N]))), 1e-12)), [wa]]
    if problem.extra:
        w, _ = problem.space.point(y[N], y[-1])
        s.append([max(abs(w), 1e-12)])
    return np.concatenate(s + [[wb]])


def locus_point(problem, y, box, border, newton=0, ds=0.0):
    """A LocusPoint at y = (Y, b), its tangent oriented along ``border`` (unscaled)."""
    G, GY, Gb, cond = problem.evaluate_all(y[:-1], y[-1])
    scale = locus_scale(problem, y, box)
    if border is None:  # the first point: the null vector of [dG/dY, dG/db]
        t = np.linalg.svd(np.column_stack([GY, Gb]) * scale)[2][-1]
    else:
        b = border / scale
        t = tangent(GY, Gb, scale, b / np.linalg.norm(b))
    p = LocusPoint(y[:-1].copy(), float(y[-1]), GY, Gb, t, scale, newton, ds)
    p.condition, p.problem = cond, problem
    return p


def _advance(cur, box, settings, ds):
    """One predictor-corrector step from ``cur`` (borders renewed there); (point or None, ds)."""
    problem = cur.problem.renewed(cur.condition)
    y = np.concatenate([cur.Q, [cur.lam]])
    while ds >= settings.ds_min:
        out = correct(problem, y + ds * cur.t * cur.scale, y, cur.t, ds, cur.scale, settings)
        if out is not None:
            try:
                new = locus_point(problem, out[0], box, cur.t * cur.scale, out[-1], ds)
            except (np.linalg.LinAlgError, ValueError):  # fallback: no tangent there, the step is halved
                new = None
            if new is not None and keeps_direction(cur, new, settings.min_cos):
                return new, ds
        ds *= 0.5
    return None, ds


def _land(cur, new, box, settings, crossing):
    """The point exactly on the edge of the box that the step cur -> new crosses."""
    f, k, bound = crossing
    problem = cur.problem.renewed(cur.condition)
    y0 = np.concatenate([cur.Q, [cur.lam]])
    y1 = np.concatenate([new.Q, [new.lam]])
    guess = y0 + f * (y1 - y0)
    index = problem.system.size if k == 0 else y0.size - 1
    normal = np.zeros(y0.size)
    normal[index] = 1.0
    anchor = guess.copy()
    anchor[index] = bound
    out = correct(problem, guess, anchor, normal, 0.0, cur.scale, settings)
    if out is None:
        return None
    y = out[0]
    y[index] = bound
    return locus_point(problem, y, box, cur.t * cur.scale, out[-1], float(cur.t @ ((y - y0) / cur.scale)))


def trace_locus(first, box, settings, max_points, direction):
    """Continue from ``first`` along ``direction`` * its tangent; (points, status, message, closed)."""
    start = LocusPoint(first.Q, first.lam, first.J, first.Jl, direction * first.t, first.scale, 0, 0.0)
    start.condition, start.problem = first.condition, first.problem
    points, ds = [start], settings.ds0
    y_start = np.concatenate([start.Q, [start.lam]])
    while True:
        if len(points) >= max_points:
            return points, STOPPED, f"stopped after max_points = {max_points} points", False
        cur = points[-1]
        new, ds = _advance(cur, box, settings, ds)
        if new is None:
            return points, FAILED, (f"the continuation of the locus did not converge at "
                                    f"({cur.Q[cur.problem.system.size]:.6g}, {cur.lam:.6g}) even with small steps"), False
        crossing = box.exit(cur.Q[new.problem.system.size], cur.lam, new.Q[new.problem.system.size], new.lam)
        if crossing is not None:
            end = _land(cur, new, box, settings, crossing)
            if end is None:
                return points, COMPLETE, "complete (the last point is next to the edge, not on it)", False
            points.append(end)
            return points, COMPLETE, "complete", False
        points.append(new)
        if len(points) > 8:
            gap = np.max(np.abs((np.concatenate([new.Q, [new.lam]]) - y_start) / new.scale))
            if gap < 1.5 * ds and new.t @ (start.t * start.scale / new.scale) > 0:
                return points, COMPLETE, "complete (closed curve)", True
        ds = _adapt(ds, new.newton, settings)


def _adapt(ds, newton, settings):
    """Next step from the Newton iterations of the last one (as for branches)."""
    if newton <= settings.target_newton - 1:
        return min(ds * 1.6, settings.ds_max)
    if newton == settings.target_newton:
        return min(ds * 1.2, settings.ds_max)
    if newton >= settings.target_newton + 3:
        return ds * 0.5
    return ds


def _logdet(A):
    sign, logdet = np.linalg.slogdet(A)
    return float(sign), float(logdet)


def _tests(p, doubling):
    """Test functions of the special points at locus point p: name -> float or (sign, logdet)."""
    problem, cond = p.problem, p.condition
    N = problem.system.size
    out = {"extremum": float(p.t[-1])}
    if problem.kind == "fold":
        out["cusp"] = cond.tests["cusp"]
        if doubling is not None:
            w, par = problem.space.point(p.Q[N], p.lam)
            out["fold-flip"] = _logdet(doubling.odd_block(p.Q[:N], w, par)[1])
    else:
        out["fold-flip" if problem.kind == "period-doubling" else "fold-neimark-sacker"] = _logdet(p.J[:N, :N])
    if problem.kind == "neimark-sacker":
        w, _ = problem.space.point(p.Q[N], p.lam)
        ratio = p.Q[N + 1] * problem.system.subharmonic / w
        for r in (2, 3, 4):
            out[f"1:{r} resonance"] = ratio - 1.0 / r
    return out


def _value(test, ref):
    if isinstance(test, tuple):
        return test[0] * math.exp(max(-700.0, min(700.0, test[1] - ref)))
    return test


def _sign(test):
    return test[0] if isinstance(test, tuple) else test


def locate_special_points(points, box, settings, doubling, missed=None):
    """Every sign change of a test function between consecutive points, located exactly:
    list of (name, point index, LocusPoint). A sign change that could not be located is
    appended to ``missed`` (a list) as (name, point index, reason)."""
    found = []
    tests = [_tests(p, doubling) for p in points]
    for i in range(len(points) - 1):
        for name, ta in tests[i].items():
            tb = tests[i + 1].get(name)
            if tb is None or not _sign(ta) * _sign(tb) < 0:
                continue
            p, why = _locate_one(points[i], points[i + 1].ds, name, ta, box, settings, doubling)
            if p is not None:
                found.append((name, i, p))
            elif missed is not None:
                missed.append((name, i, why))
    return found


def _locate_one(a, ds, name, ta, box, settings, doubling):
    """Brent's method on the arclength sigma of the step from ``a``: (the LocusPoint at the
    zero of test ``name``, None) or (None, why it was not located)."""
    ref = ta[1] if isinstance(ta, tuple) else 0.0
    problem = a.problem.renewed(a.condition)
    y0 = np.concatenate([a.Q, [a.lam]])
    cache = {}

    def at(sigma):
        out = correct(problem, y0 + sigma * a.t * a.scale, y0, a.t, sigma, a.scale, settings)
        if out is None:
            raise _Failed
        p = locus_point(problem, out[0], box, a.t * a.scale)
        cache[sigma] = p
        return _value(_tests(p, doubling)[name], ref)

    try:
        g0, g1 = _value(ta, ref), at(ds)
        if not g0 * g1 < 0:
            return None, "the sign change is not reproduced on the corrected step"
        sigma = brentq(lambda s: g0 if s <= 0 else at(s), 0.0, ds, xtol=1e-14, rtol=4 * np.finfo(float).eps,
                       maxiter=100)
        if sigma not in cache:
            at(sigma)
    except _Failed:  # fallback: reported to the caller as missed
        return None, "Newton failed on the step"
    except (ValueError, RuntimeError, np.linalg.LinAlgError) as exc:  # fallback: reported to the caller as missed
        return None, f"{type(exc).__name__}: {exc}"
    return cache[sigma], ""


class _Failed(Exception):
    pass
