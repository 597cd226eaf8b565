"""Evidence for quasi-periodic motion on a 2-torus, and where Liouville's formula forbids one.

On the Poincare section an attracting 2-torus is an invariant closed curve that the samples
visit with a fixed rotation number rho (turns per forcing period). A spiral onto a fixed
point also turns by a fixed angle per period (arg mu / 2 pi), so the rotation number alone
does not tell the two apart; its shrinking radius does. :func:`torus_test` therefore checks,
on the two halves of a window of samples projected on their two leading principal axes:

- one closed curve (:func:`qvsym.dynamics.poincare.closed_curve_test`);
- the angle about the centroid advances monotonically, with the same rotation number in both
  halves (within ``rotation_tol``);
- the mean radius is the same in both halves (within ``radius_tol``, relative).

:func:`liouville_excludes_torus` gives the reason why a single-DOF model cannot carry a torus
when its damping has the form ``C = df/dq' = a(x) + b(x) x'`` with ``a(x) >= a0 > 0``: then
``tr J = -(a + b x')/m = -a/m - d/dt G(x)`` with ``G' = b/m``, so the area weighted by
``exp(G(x))`` contracts by at least ``exp(-a0 T / m)`` every period. An invariant closed curve
would bound a region the period map sends onto itself, which such a contraction forbids. For
the quarter vehicle (``C = c1 + 2 c2 x'``) this is exact with ``a0 = c1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from qvsym.dynamics.poincare import attractor_scale, closed_curve_test

__all__ = ["TorusTest", "torus_test", "liouville_excludes_torus"]


@dataclass(frozen=True)
class TorusTest:
    """Result of :func:`torus_test`.

    closed, max_gap (rad), roughness: the closed-curve test of the whole window; rotation (2,):
    rotation number (turns per forcing period) in each half; monotone: every angle step has
    the sign of the mean; radius (2,): mean radius of each half (scaled units); rotation_tol,
    radius_tol: the tolerances used.
    """

    closed: bool
    max_gap: float
    roughness: float
    rotation: tuple
    monotone: bool
    radius: tuple
    rotation_tol: float
    radius_tol: float

    @property
    def rotation_stable(self) -> bool:
        return bool(self.monotone and abs(self.rotation[0] - self.rotation[1]) <= self.rotation_tol)

    @property
    def radius_stationary(self) -> bool:
        r0, r1 = self.radius
        return bool(r0 > 0 and abs(r1 - r0) <= self.radius_tol * max(r0, r1))

    @property
    def passed(self) -> bool:
        """Closed curve, stable rotation number and stationary radius."""
        return bool(self.closed and self.rotation_stable and self.radius_stationary)

    def failures(self):
        """The checks that failed, one phrase each."""
        out = []
        if not self.closed:
            out.append(f"not one closed curve (largest angular gap {self.max_gap:.2g} rad, roughness "
                       f"{self.roughness:.2g})")
        if not self.monotone:
            out.append("the angle about the centre does not advance monotonically")
        elif abs(self.rotation[0] - self.rotation[1]) > self.rotation_tol:
            out.append(f"rotation number {self.rotation[0]:.6f} vs {self.rotation[1]:.6f} in the two halves")
        if not self.radius_stationary:
            out.append(f"mean radius {self.radius[0]:.4g} vs {self.radius[1]:.4g} in the two halves "
                       "(the samples still move towards or away from the centre)")
        return out

    def summary(self):
        return {"closed": self.closed, "max_gap": self.max_gap, "roughness": self.roughness,
                "rotation_number": list(self.rotation), "monotone": self.monotone,
                "mean_radius": list(self.radius), "passed": self.passed}


def torus_test(points, rotation_tol=1e-3, radius_tol=0.01):
    """Is the window of Poincare samples ``points`` (d, K) on an attracting invariant circle?

    Parameters
    ----------
    points : array (d, K)
        Consecutive Poincare samples of one trajectory (K >= 40).
    rotation_tol : float
        Largest difference of the rotation numbers (turns per period) of the two halves.
    radius_tol : float
        Largest relative difference of the mean radii of the two halves.

    Returns
    -------
    TorusTest
    """
    P = np.asarray(points, dtype=float)
    curve = closed_curve_test(P)
    nan2 = (float("nan"), float("nan"))
    if P.shape[1] < 40 or not np.all(np.isfinite(P)):
        return TorusTest(False, curve.max_gap, curve.roughness, nan2, False, nan2, rotation_tol, radius_tol)
    X = (P - P.mean(axis=1, keepdims=True)) / attractor_scale(P)[:, None]
    U, S, _ = np.linalg.svd(X, full_matrices=False)
    if S.size < 2 or S[1] <= 1e-12 * S[0]:
        return TorusTest(False, curve.max_gap, curve.roughness, nan2, False, nan2, rotation_tol, radius_tol)
    Y = U[:, :2].T @ X
    angle = np.arctan2(Y[1], Y[0])
    radius = np.hypot(Y[0], Y[1])
    step = np.angle(np.exp(1j * np.diff(angle)))  # in (-pi, pi]
    sign = np.sign(np.mean(step))
    monotone = bool(sign != 0 and np.all(step * sign > 0))
    h = step.size // 2
    rotation = (float(np.mean(step[:h]) / (2 * math.pi)), float(np.mean(step[h:]) / (2 * math.pi)))
    k = radius.size // 2
    radii = (float(np.mean(radius[:k])), float(np.mean(radius[k:])))
    return TorusTest(curve.closed, curve.max_gap, curve.roughness, rotation, monotone, radii,
                     float(rotation_tol), float(radius_tol))


def _polynomial_minimum(values, nodes, degree):
    """Global minimum of the polynomial of ``degree`` through (nodes, values) (-inf if it is
    unbounded below); None if the values are not such a polynomial."""
    poly = np.polynomial.Polynomial.fit(nodes, values, degree).convert()
    size = max(float(np.max(np.abs(values))), 1e-300)
    if np.max(np.abs(poly(nodes) - values)) > 1e-9 * size:
        return None
    coef = poly.coef.copy()
    coef[np.abs(coef) < 1e-12 * max(float(np.max(np.abs(coef))), 1e-300)] = 0.0
    coef = np.trim_zeros(coef, "b")
    if coef.size <= 1:
        return float(coef[0]) if coef.size else 0.0
    if (coef.size - 1) % 2 or coef[-1] < 0:
        return -math.inf
    p = np.polynomial.Polynomial(coef)
    crit = p.deriv().roots()
    crit = crit[np.abs(crit.imag) <= 1e-9 * (1 + np.abs(crit.real))].real
    return float(np.min(p(crit))) if crit.size else float(coef[0])


def liouville_excludes_torus(model):
    """Why ``model`` cannot have an attracting invariant circle on its Poincare section, or None.

    Decided for single-DOF polynomial models from the generated time module: the damping
    derivative ``C = df/dq'`` must not depend on time, must be affine in the velocity,
    ``C = a(x) + b(x) x'``, and ``a`` must be bounded below by a positive constant (checked on
    the exact polynomial ``a``). Returns a one-line reason with the contraction rate, or None
    when the argument does not apply (more DOF, non-polynomial terms, ``a`` not positive).
    """
    from qvsym.codegen.loader import time_domain

    if len(model.coordinates) != 1:
        return None
    tm = time_domain(model)
    degree = getattr(tm, "STATE_DEGREE", None)
    if degree is None:
        return None
    p = np.asarray(model.parameter_vector(), dtype=float)
    m = float(np.asarray(tm.mass(p))[0, 0])
    rng = np.random.default_rng(12345)
    x, v = rng.uniform(-1.0, 1.0, 16), rng.uniform(-1.0, 1.0, 16)

    def C(xx, vv, t):
        xx, vv = np.atleast_1d(xx).astype(float), np.broadcast_to(np.atleast_1d(vv).astype(float), np.shape(xx))
        _, Cm = tm.force_tangents(xx[None, :], vv[None, :], np.full(xx.shape, t), np.ones(xx.shape),
                                  np.repeat(p[:, None], xx.size, axis=1))
        return np.asarray(Cm)[0, 0]

    ref = C(x, v, 0.0)
    size = max(float(np.max(np.abs(ref))), 1e-300)
    if np.max(np.abs(C(x, v, 0.731) - ref)) > 1e-9 * size:
        return None  # the damping depends on time
    a, b = C(x, 0.0, 0.0), C(x, 1.0, 0.0) - C(x, 0.0, 0.0)
    if np.max(np.abs(ref - (a + b * v))) > 1e-9 * size:
        return None  # not affine in the velocity
    deg = max(int(degree) - 1, 0)
    nodes = np.cos(np.pi * (np.arange(2 * deg + 3) + 0.5) / (2 * deg + 3))
    a_min = _polynomial_minimum(C(nodes, 0.0, 0.0), nodes, deg)
    if a_min is None or not a_min > 0:
        return None
    return (f"Liouville: tr J = -(a(x) + b(x) x')/m with a(x) >= {a_min:.6g} > 0, so the area weighted by "
            f"exp(G(x)), G' = b/m, shrinks by at least exp(-{a_min / m:.6g} T) every period: no invariant "
            f"closed curve (torus) exists on {model.name}")
