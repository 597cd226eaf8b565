"""Real roots of a trigonometric polynomial: the switching instants of a periodic state.

s(theta) = sum_{k=-D}^{D} c_k e^{i k theta} (c_{-k} = conj c_k, s real) is z^{-D} p(z) with
z = e^{i theta} and p(z) = sum_{j=0}^{2D} c_{j-D} z^j an ordinary polynomial of degree 2D. The
real roots of s in [0, 2 pi) are the arguments of the roots of p on the unit circle. They are
found as the eigenvalues of the companion matrix of p (Boyd, "Computing the zeros, maxima and
inflection points of Chebyshev, Legendre and Fourier series", J. Eng. Math. 2006; his
"Fourier companion matrix"), kept when |z| is within a tolerance of 1, refined by Newton on
s(theta), and kept only where s changes sign (a double root, a grazing touch, switches
nothing). Every crossing is found, however close two of them are, down to the resolution of
the eigenvalues near a double root (about sqrt(machine epsilon) in theta), where a contact so
short changes a Fourier coefficient by less than that to the third power.
"""

from __future__ import annotations

import numpy as np

__all__ = ["trig_roots", "evaluate_series", "series_derivative_at"]

#: eigenvalues with | |z| - 1 | below this are candidates for real roots (Newton decides)
UNIT_CIRCLE_TOLERANCE = 1e-3
#: coefficients below this share of the largest are trimmed (they only add roots near 0 and infinity)
TRIM = 1e-14


def evaluate_series(c, theta):
    """s(theta) for one-sided coefficients ``c`` (D + 1,) complex: c_0 + 2 Re sum_{k>=1} c_k e^{ik theta}."""
    theta = np.asarray(theta, dtype=float)
    k = np.arange(c.shape[-1])
    e = np.exp(1j * np.multiply.outer(theta, k))
    return (e @ c).real * 2 - c[0].real


def series_derivative_at(c, theta):
    """ds/dtheta at ``theta`` for one-sided coefficients ``c``."""
    theta = np.asarray(theta, dtype=float)
    k = np.arange(c.shape[-1])
    e = np.exp(1j * np.multiply.outer(theta, k))
    return 2 * (e @ (1j * k * c)).real


def trig_roots(c, newton=8):
    """Sign changes of s in [0, 2 pi), sorted.

    Parameters
    ----------
    c : ndarray (D + 1,) complex
        One-sided coefficients: s(theta) = c_0 + 2 Re sum_{k=1}^{D} c_k e^{i k theta}
        (c_0 real), as ``numpy.fft.rfft(samples) / M`` gives them.
    newton : int
        Newton iterations on each candidate.

    Returns
    -------
    roots : ndarray (r,)
        The instants where s changes sign (r even), radians in [0, 2 pi).
    slopes : ndarray (r,)
        ds/dtheta there.
    """
    c = np.asarray(c, dtype=complex)
    scale = np.max(np.abs(c)) if c.size else 0.0
    big = np.nonzero(np.abs(c) > TRIM * scale)[0]
    D = int(big[-1]) if big.size else 0
    if D == 0:
        return np.zeros(0), np.zeros(0)
    # p(z) = sum_j c_{j-D} z^j; numpy.roots wants the highest power first: c_D, ..., c_0, ..., c_{-D}
    two_sided = np.concatenate([c[D:0:-1], c[:1], np.conj(c[1:D + 1])])
    z = np.roots(two_sided)
    z = z[np.abs(np.abs(z) - 1.0) < UNIT_CIRCLE_TOLERANCE]
    if z.size == 0:
        return np.zeros(0), np.zeros(0)
    theta = np.mod(np.angle(z), 2 * np.pi)
    cD = c[:D + 1]
    for _ in range(newton):
        s = evaluate_series(cD, theta)
        ds = series_derivative_at(cD, theta)
        step = np.where(ds != 0, s / np.where(ds != 0, ds, 1.0), 0.0)
        theta = theta - np.clip(step, -0.1, 0.1)
    theta = np.sort(np.mod(theta, 2 * np.pi))
    theta = _distinct(theta)
    return _crossings(cD, theta)


def _distinct(theta, gap=1e-12):
    """Sorted angles with near-duplicates (Newton landing twice on one root) removed, cyclically."""
    if theta.size <= 1:
        return theta
    keep = np.concatenate([[True], np.diff(theta) > gap])
    theta = theta[keep]
    if theta.size > 1 and theta[0] + 2 * np.pi - theta[-1] <= gap:
        theta = theta[:-1]
    return theta


def _crossings(c, theta):
    """The candidates where Newton converged (|s| at round-off) and s changes sign between
    the neighbouring midpoints (a cyclic test: a lone candidate is a touch, not a crossing)."""
    size = 2 * float(np.sum(np.abs(c)))
    theta = theta[np.abs(evaluate_series(c, theta)) <= 1e-11 * size]
    while theta.size >= 2:
        nxt = np.concatenate([theta[1:], [theta[0] + 2 * np.pi]])
        s_after = evaluate_series(c, 0.5 * (theta + nxt))
        keep = np.sign(s_after) != np.sign(np.roll(s_after, 1))
        if keep.all():
            return theta, series_derivative_at(c, theta)
        theta = theta[keep]
    return np.zeros(0), np.zeros(0)
