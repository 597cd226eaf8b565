"""The start points of bifurcation loci: single curves along the first parameter a, traced up
and down its range at a few values of b (or given by the caller), and the bifurcations on them
that start the loci (:mod:`qvsym.locus.loci`).

A start curve that fails is kept with its computed part and named in the notes that
:func:`trace_start_curves` returns, so that the result of :func:`qvsym.loci` says which curves
(and so which loci) may be missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvsym.errors import ConvergenceError
from qvsym.hb.branch import Problem
from qvsym.hb.stability import hill_exponents
from qvsym.locus.augmented import OMEGA

__all__ = ["Start", "starts_from", "trace_start_curves"]


@dataclass
class Start:
    """A bifurcation on a start curve: where a locus begins."""

    kind: str
    a: float
    b: float
    Q: np.ndarray
    kappa: float | None
    inside: tuple | None
    curve: object


def _count(values, x):
    """How many times a curve (its values of a) crosses a = x."""
    v = np.asarray(values) - x
    return int(np.count_nonzero(v[:-1] * v[1:] < 0))


def _inside(curve, bif, kind, b, width):
    """A point (a, b) of the region that the locus through ``bif`` bounds (None if unclear: for
    period doubling and Neimark-Sacker also when a fold lies in the same step of the curve, where
    the curve turns and its side in the plane is ambiguous)."""
    vals = np.asarray(curve.values)
    i = int(bif.index)
    if kind != "fold" and any(x.kind == "fold" and x.index == i for x in curve.bifurcations):
        return None
    if kind == "fold":
        delta = 1e-3 * width
        lo, hi = _count(vals, bif.value - delta), _count(vals, bif.value + delta)
        if lo == hi:
            return None
        return (float(bif.value + (delta if hi > lo else -delta)), float(b))
    for j in (i, i + 1):
        mu = np.asarray(curve.multipliers[j])
        if kind == "period-doubling":  # a real multiplier below -1 (Hill's may carry a tiny imaginary part)
            hit = np.any((np.abs(mu.imag) < 1e-2 * np.abs(mu)) & (mu.real < -1.0 - 1e-9))
        else:
            hit = np.any((np.abs(mu.imag) > 1e-6) & (np.abs(mu) > 1.0 + 1e-9))
        if hit and vals[j] != bif.value:
            return (float(0.5 * (vals[j] + bif.value)), float(b))
    return None


def _kappa(system, Q, w, p):
    """kappa > 0 of the Hill exponent pair closest to the imaginary axis (rad/s)."""
    s = hill_exponents(system, Q, w, p)
    s = s[s.imag > 1e-6 * w]
    if s.size == 0:
        return None
    return float(s[np.argmin(np.abs(s.real))].imag)


def starts_from(curves, space, kinds, box):
    """The start candidates of the requested kinds on the given curves."""
    a_name, b_name = space.names
    out = []
    for curve in curves:
        b = curve.omega[0] if b_name == OMEGA else curve.model.params[b_name]
        for bif in curve.bifurcations:
            if bif.kind not in kinds or not box.inside(bif.value, b, slack=1e-9):
                continue
            kappa = None
            if bif.kind == "neimark-sacker":
                w, p = space.point(bif.value, b)
                kappa = _kappa(space.system, bif.Q, w, p)
                if kappa is None:
                    continue
            out.append(Start(bif.kind, float(bif.value), float(b), np.asarray(bif.Q, dtype=float), kappa,
                              _inside(curve, bif, bif.kind, b, box.widths()[0]), curve))
    return out


def trace_start_curves(space, box, values, stability, progress, max_amplitude=None):
    """Single curves along a, up and down its range, at each b in ``values`` (by the
    continuation core; Floquet multipliers only when period-doubling or Neimark-Sacker
    points are wanted, folds need none). Returns (curves, notes): a curve that failed is kept
    with its computed part, and each failure is one line of ``notes``."""
    from qvsym.hb.continuation import continue_branch
    from qvsym.hb.frc import warn_truncation

    a_name, b_name = space.names
    system = space.system
    curves, notes = [], []
    for b in values:
        s = system if b_name == OMEGA else system.with_params(**{b_name: b})
        w = b if b_name == OMEGA else space.omega
        problem = Problem(s) if a_name == OMEGA else Problem(s, a_name, w)
        for direction in (1.0, -1.0):
            try:
                curves.append(continue_branch(problem, box.a, direction=direction, stability=stability,
                                              progress=progress, max_amplitude=max_amplitude))
            except ConvergenceError as exc:  # fallback: named in the notes (the result's message), the part kept
                where = f"the start curve at {b_name} = {b:g} ({'up' if direction > 0 else 'down'} {a_name})"
                if exc.partial is not None:
                    curves.append(exc.partial)
                    notes.append(f"{where} failed after {len(exc.partial)} points: {str(exc).splitlines()[0]}")
                else:
                    notes.append(f"{where} failed, nothing kept: {str(exc).splitlines()[0]}")
    if curves:  # one warning for the set, from the curve with the largest response
        warn_truncation(max(curves, key=lambda c: float(np.max(np.abs(c.Q)))))
    return curves, notes
