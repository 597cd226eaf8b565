"""Stroboscopic Poincare maps: sampling, period detection, the closed-curve test, plots.

Conventions: a Poincare set is an array ``points`` of shape (d, K) (d = 2n state components
[q, q'], K samples at t = t0 + k T, T = 2 pi / omega), as in ``Simulation.poincare[..., b]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError

__all__ = ["PeriodTest", "CurveTest", "stroboscopic", "detect_period", "closed_curve_test",
           "attractor_scale"]


def _points(points):
    P = np.asarray(points, dtype=float)
    if P.ndim == 1:
        P = P[None, :]
    if P.ndim != 2:
        raise InputError(f"a Poincare set must have shape (d, K), got {P.shape}")
    return P


def stroboscopic(t, y, omega, t0=0.0):
    """Samples of a densely sampled trajectory at t = t0 + k T inside [t[0], t[-1]].

    Parameters
    ----------
    t : array (S,)
        Increasing times, s.
    y : array (d, S)
        States at ``t``.
    omega : float
        Exciter frequency, rad/s.
    t0 : float
        Phase origin of the section, s.

    Returns
    -------
    times (K,), points (d, K): cubic (Hermite-free, local Lagrange) interpolation of y.
    """
    t = np.asarray(t, dtype=float)
    y = _points(y)
    T = 2 * np.pi / float(omega)
    k0 = int(np.ceil((t[0] - t0) / T - 1e-9))
    k1 = int(np.floor((t[-1] - t0) / T + 1e-9))
    ts = t0 + T * np.arange(k0, k1 + 1)
    idx = np.clip(np.searchsorted(t, ts) - 2, 0, max(0, t.size - 4))
    out = np.empty((y.shape[0], ts.size))
    for m, (ti, i) in enumerate(zip(ts, idx)):
        tt = t[i:i + 4]
        w = np.ones(tt.size)
        for a in range(tt.size):
            for b in range(tt.size):
                if a != b:
                    w[a] *= (ti - tt[b]) / (tt[a] - tt[b])
        out[:, m] = y[:, i:i + 4] @ w
    return ts, out


def attractor_scale(points):
    """Per-component size (d,) used to make tolerances relative: max(max |x|, ptp x)."""
    P = _points(points)
    s = np.maximum(np.max(np.abs(P), axis=1), np.ptp(P, axis=1))
    floor = 1e-12 * max(float(np.max(s)), 1e-300)
    return np.maximum(s, floor)


@dataclass(frozen=True)
class PeriodTest:
    """Result of :func:`detect_period`.

    period: smallest p <= max_period with x_{k+p} = x_k (relative tolerance ``rtol``), or None;
    distances (max_period,): max_k max_j |x_{j,k+p} - x_{j,k}| / scale_j for p = 1..max_period;
    scale (d,); rtol.
    """

    period: int | None
    distances: np.ndarray
    scale: np.ndarray
    rtol: float

    @property
    def best(self) -> float:
        """Smallest relative return distance over the tested periods."""
        return float(np.min(self.distances))


def detect_period(points, max_period=16, rtol=1e-5, scale=None):
    """Smallest period of a stroboscopic Poincare set.

    Parameters
    ----------
    points : array (d, K)
        Poincare samples, K >= 2 max_period.
    max_period : int
        Largest period tested.
    rtol : float
        Return tolerance relative to the attractor size (:func:`attractor_scale`).
    scale : array (d,), optional
        Size per component to use instead.

    Returns
    -------
    PeriodTest
    """
    P = _points(points)
    d, K = P.shape
    max_period = int(max_period)
    if max_period < 1:
        raise InputError("max_period must be at least 1")
    if K < 2 * max_period:
        raise InputError(f"period detection up to {max_period} needs at least {2 * max_period} "
                         f"Poincare samples, got {K}")
    s = attractor_scale(P) if scale is None else np.asarray(scale, dtype=float)
    if not np.all(np.isfinite(P)):
        return PeriodTest(period=None, distances=np.full(max_period, np.inf), scale=s, rtol=float(rtol))
    dist = np.empty(max_period)
    for p in range(1, max_period + 1):
        dist[p - 1] = np.max(np.abs(P[:, p:] - P[:, :-p]) / s[:, None])
    hit = np.nonzero(dist <= rtol)[0]
    period = int(hit[0] + 1) if hit.size else None
    return PeriodTest(period=period, distances=dist, scale=s, rtol=float(rtol))


@dataclass(frozen=True)
class CurveTest:
    """Result of :func:`closed_curve_test`.

    closed: the points lie on one closed curve around their centroid; max_gap (rad): largest
    angular gap between neighbours; roughness: 90th percentile of the jump of the radius
    between angular neighbours divided by the mean radius; dimension_ratio: second over
    first principal semi-axis (0 for points on a segment).
    """

    closed: bool
    max_gap: float
    roughness: float
    dimension_ratio: float


def closed_curve_test(points, max_gap=np.pi / 3, max_roughness=0.05):
    """Do the Poincare points lie on one closed curve (an invariant circle of a 2-torus)?

    The points are scaled per component, projected on their two leading principal axes and
    described by angle and radius about the centroid; they form a closed curve if the angles
    cover the circle without a gap larger than ``max_gap`` and the radius varies smoothly
    between angular neighbours (``roughness`` below ``max_roughness``). Chaotic sets fail the
    smoothness test, periodic sets the gap test. Curves that wind around the centroid
    non-monotonically are not recognised (a limitation).
    """
    P = _points(points)
    if P.shape[1] < 20 or not np.all(np.isfinite(P)):
        return CurveTest(False, np.inf, np.inf, 0.0)
    X = (P - P.mean(axis=1, keepdims=True)) / attractor_scale(P)[:, None]
    U, S, _ = np.linalg.svd(X, full_matrices=False)
    if S[0] == 0:
        return CurveTest(False, np.inf, np.inf, 0.0)
    ratio = float(S[1] / S[0]) if S.size > 1 else 0.0
    if S.size < 2 or ratio < 1e-6:
        return CurveTest(False, np.inf, np.inf, ratio)
    Y = U[:, :2].T @ X
    ang = np.arctan2(Y[1], Y[0])
    rad = np.hypot(Y[0], Y[1])
    order = np.argsort(ang)
    a, r = ang[order], rad[order]
    gaps = np.diff(np.concatenate([a, [a[0] + 2 * np.pi]]))
    jumps = np.abs(np.diff(np.concatenate([r, [r[0]]])))
    rough = float(np.percentile(jumps, 90) / max(np.mean(r), 1e-300))
    gap = float(np.max(gaps))
    return CurveTest(bool(gap <= max_gap and rough <= max_roughness), gap, rough, ratio)


