"""Is a trajectory on (or inside the linear basin of) a stable periodic orbit? Period detection
that cannot alias.

Return distances of Poincare samples alone cannot tell a period-p orbit from a transient that
spirals in with a multiplier angle near 2 pi k / p: after p periods the spiral is back near
its start (|mu^p - 1| small) long before it has settled, so "the smallest p whose return
distance is below the tolerance" reports period 4 or 7 where the motion is period 1 or 2.
:func:`settled_cycle` therefore uses the samples only to propose candidates and decides on
orbits:

1. **Candidates**: every p <= ``longest`` whose return distance over the last part of the
   window, d_p = max_k |x_{k+p} - x_k| / scale, is below the loose ``gate`` (1e-3).
2. **Newton shooting** on P^p from the last sample (:func:`qvsym.dynamics.shooting.periodic_orbit`):
   the candidate counts only if a fixed point y* of P^p exists within ``gate`` of that sample.
3. **Minimal period**: the smallest divisor q of p with P^q(y*) = y* (to the Newton
   tolerance). A p = 4 alias of a spiral onto a fixed point becomes period 1 here, because
   that fixed point is also one of P^4; a genuine period-p orbit keeps q = p.
4. **Stability**: every Floquet multiplier of P^q inside the unit circle; otherwise the
   trajectory is only passing an unstable orbit.
5. **Stationarity**: the samples' distance to the cycle is below ``rtol`` ("settled") or
   below ``gate`` and not growing across the window ("converging": the samples are inside
   the orbit's linear basin and approach it at the rate of its multipliers).

What passes all five is the attractor; anything else is not periodic (yet), whatever the
return distances say. The same function decides for :func:`qvsym.classify` (RK4 map),
bifurcation diagrams and basins of attraction (Newmark map), so every front door applies
the same rules.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.poincare import attractor_scale
from qvsym.dynamics.shooting import newton_scale, periodic_orbit
from qvsym.errors import InputError

__all__ = ["CycleTest", "settled_cycle", "return_distances", "window_drift", "GATE"]

#: loose gate on return distances (relative to the attractor size) that proposes candidates
GATE = 1e-3


@dataclass(frozen=True)
class CycleTest:
    """Result of :func:`settled_cycle`.

    Attributes
    ----------
    status : str
        "settled" or "converging" (a stable orbit is the attractor), "unstable" (the samples
        are near an unstable periodic orbit), "far" (a periodic orbit exists but the samples
        are not yet within ``gate`` of it, or move away), "none" (no candidate, or Newton
        found no orbit near the samples).
    orbit : PeriodicOrbit or None
        The orbit behind the status (the accepted one, or the last one examined).
    distances : ndarray (longest,)
        Relative return distances d_p, p = 1..longest, over the last part of the window.
    candidates : list of int
        The p that passed the gate, in the order examined.
    distance : float
        Relative distance of the last sample to the orbit (nan without an orbit).
    distance_first_half, distance_second_half : float
        Largest distance of the samples of each half of the window to the orbit.
    scale : ndarray (d,)
    notes : list of str
        One line per rejected candidate, saying why.
    """

    status: str
    orbit: object
    distances: np.ndarray
    candidates: list
    distance: float
    distance_first_half: float
    distance_second_half: float
    scale: np.ndarray
    notes: list = field(default_factory=list)

    @property
    def accepted(self) -> bool:
        """A stable periodic orbit is the attractor of these samples."""
        return self.status in ("settled", "converging")

    @property
    def period(self):
        """Minimal period of the accepted orbit (None if not accepted)."""
        return self.orbit.period if self.accepted else None

    def summary(self):
        """JSON-ready evidence of the decision."""
        return {"status": self.status, "candidates": list(self.candidates),
                "return_distances": self.distances.tolist(), "distance": self.distance,
                "distance_first_half": self.distance_first_half,
                "distance_second_half": self.distance_second_half,
                "orbit": None if self.orbit is None else self.orbit.summary(), "notes": list(self.notes)}


def return_distances(points, longest, scale=None):
    """d_p = max over the last part of the window of max_j |x_{j,k+p} - x_{j,k}| / scale_j.

    For each p the last max(p + 4, K // 2) samples are used (all K if fewer), so that the
    distances describe the end of the window. Returns (longest,) with inf where K <= p.
    """
    P = np.asarray(points, dtype=float)
    K = P.shape[1]
    s = attractor_scale(P) if scale is None else np.asarray(scale, dtype=float)
    out = np.full(int(longest), np.inf)
    if not np.all(np.isfinite(P)):
        return out
    for p in range(1, int(longest) + 1):
        m = min(K, max(p + 4, K // 2))
        if m <= p:
            break
        W = P[:, K - m:]
        out[p - 1] = float(np.max(np.abs(W[:, p:] - W[:, :-p]) / s[:, None]))
    return out


def window_drift(previous, current, scale=None):
    """Relative change between two windows of Poincare samples (d, K): the largest change of a
    component's minimum, maximum or mean, divided by that component's size."""
    A, B = np.asarray(previous, dtype=float), np.asarray(current, dtype=float)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        return float("inf")
    s = attractor_scale(np.concatenate([A, B], axis=1)) if scale is None else np.asarray(scale, dtype=float)
    size = np.maximum(np.ptp(np.concatenate([A, B], axis=1), axis=1), 1e-9 * s)
    change = np.max(np.abs(np.array([A.min(1) - B.min(1), A.max(1) - B.max(1), A.mean(1) - B.mean(1)])), axis=0)
    return float(np.max(change / size))


def _judge(orbit, P, s, gate, rtol):
    """(status, distance, first-half max, second-half max) of the samples P against the orbit."""
    dist = orbit.distance(P, s)
    K = dist.size
    first, second = float(np.max(dist[:K // 2])) if K > 1 else float(dist[0]), float(np.max(dist[K // 2:]))
    last = float(dist[-1])
    if not orbit.stable:
        return "unstable", last, first, second
    tail = float(np.max(dist[-max(1, K // 4):]))
    if tail <= rtol:
        return "settled", last, first, second
    if last <= gate and second <= first * (1 + 1e-6):
        return "converging", last, first, second
    return "far", last, first, second


def settled_cycle(points, pmap, *, max_period=16, longest=None, gate=GATE, rtol=1e-5, scale=None, tries=3):
    """Decide whether the Poincare samples ``points`` (d, K) sit on a stable periodic orbit.

    Parameters
    ----------
    points : array (d, K)
        Consecutive Poincare samples [q, q'](kT) of one trajectory; the last is where Newton starts.
    pmap : PeriodMap
        The stroboscopic map that produced the samples (:class:`~qvsym.dynamics.shooting.RK4Map`
        or :class:`~qvsym.dynamics.shooting.NewmarkMap`).
    max_period : int
        Periods tried first; ``longest`` (default ``max_period``) extends the search.
    gate : float
        Candidate gate on the return distances and largest distance of a "converging"
        trajectory to its orbit, relative to the attractor size.
    rtol : float
        Distance to the orbit below which the samples count as settled.
    scale : array (d,), optional
        Attractor size per component (default from the samples).
    tries : int
        Candidates examined by Newton at most.

    Returns
    -------
    CycleTest
    """
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] < 2:
        raise InputError(f"settled_cycle needs Poincare samples of shape (d, K >= 2), got {P.shape}")
    longest = int(max_period if longest is None else max(longest, max_period))
    s = newton_scale(attractor_scale(P) if scale is None else scale)
    d = return_distances(P, longest, s)
    nan = float("nan")
    if not np.all(np.isfinite(P)):
        return CycleTest("none", None, d, [], nan, nan, nan, s, ["samples not finite"])
    cands = [int(p) for p in np.nonzero(d <= gate)[0] + 1][:max(1, int(tries))]
    notes = []
    last_seen = None
    for p in cands:
        orbit = periodic_orbit(pmap, P[:, -1], p, s)
        if orbit is None:
            notes.append(f"candidate {p}: Newton shooting on P^{p} did not converge")
            continue
        if orbit.period < p and not orbit.stable:
            # Just past a period doubling the p-cycle lies close to the unstable p/2-cycle and
            # Newton from a sample between them falls onto the unstable one; a start pushed
            # outwards (twice the sample's offset from it) reaches the p-cycle.
            outward = periodic_orbit(pmap, orbit.point + 2.0 * (P[:, -1] - orbit.point), p, s)
            if outward is not None and outward.period == p:
                orbit = outward
        status, dist, first, second = _judge(orbit, P, s, gate, rtol)
        last_seen = (status, orbit, dist, first, second)
        if status in ("settled", "converging"):
            return CycleTest(status, orbit, d, cands, dist, first, second, s, notes)
        mu = float(np.max(np.abs(orbit.multipliers)))
        if status == "unstable":
            notes.append(f"candidate {p}: the samples pass an unstable period-{orbit.period} orbit "
                         f"(|mu|max = {mu:.4f}) at distance {dist:.2g}")
        else:
            notes.append(f"candidate {p}: a period-{orbit.period} orbit (|mu|max = {mu:.4f}) exists at "
                         f"distance {dist:.2g} of the last sample (gate {gate:g}); the samples are "
                         f"still approaching it")
    if last_seen is None:
        return CycleTest("none", None, d, cands, nan, nan, nan, s, notes)
    status, orbit, dist, first, second = last_seen
    return CycleTest(status, orbit, d, cands, dist, first, second, s, notes)
