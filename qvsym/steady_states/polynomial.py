"""The harmonic-balance residual of a polynomial model as an explicit polynomial system.

For a model whose forces are polynomials of total degree d in the state (q, q'), the
closed-form residual R(Q, w; p) at fixed w and p is a polynomial of total degree at most d
in the harmonic coefficients Q (docs/design.md section 4). :func:`polynomial_system`
recovers its monomial coefficients from the generated closed form itself, without SymPy:
R is evaluated (in real arithmetic, batched) on the tensor grid of d + 1 Chebyshev-Lobatto
nodes per unknown, and the one-dimensional Vandermonde inverse applied along every axis gives
the coefficients of every monomial x^a with a_v <= d; those of total degree above d must
vanish, and do to round-off (checked: a model whose residual is not of the declared degree
is refused). The recovered system is then checked against the closed form at random points.

The unknowns are scaled, x = Q / scale, with ``scale`` the amplitude at which the restoring
force balances the forcing (so that the solutions are of order one), and every equation is
divided by its largest coefficient. :class:`PolynomialSystem` evaluates F and its Jacobian
in complex arithmetic, affine or homogenized (x0^(d_i) F_i(x / x0)) for projective tracking.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import GenerationError, InputError

__all__ = ["PolynomialSystem", "polynomial_system", "raw_coefficients", "forcing_amplitude", "state_degree", "MAX_GRID"]

#: largest interpolation grid (d + 1)^n accepted (about 2 s of residual evaluations)
MAX_GRID = 400_000
#: coefficients of total degree above d must be below this share of the largest one
DEGREE_TOLERANCE = 1e-8
#: the recovered polynomial must match the closed form to this (relative) at random points
CHECK_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class PolynomialSystem:
    """F(x) = R(scale x) / row_scale = 0, a square polynomial system in x = Q / scale.

    Attributes
    ----------
    exponents : ndarray, shape (M, n), int
        The monomials x^a (a row each) that occur.
    coefficients : ndarray, shape (n, M), float
        F_i(x) = sum_m coefficients[i, m] x^exponents[m].
    degrees : ndarray, shape (n,), int
        Total degree of each equation.
    scale : float
        Q = scale x (units of the coordinates).
    row_scale : ndarray, shape (n,)
        R_i = row_scale_i F_i (units of the residual).
    """

    exponents: np.ndarray = field(repr=False)
    coefficients: np.ndarray = field(repr=False)
    degrees: np.ndarray
    scale: float
    row_scale: np.ndarray = field(repr=False)

    @property
    def size(self) -> int:
        """n, the number of unknowns (and of equations)."""
        return int(self.exponents.shape[1])

    @property
    def bezout(self) -> int:
        """The Bezout number prod_i d_i: the paths of a total-degree homotopy."""
        return int(np.prod(self.degrees.astype(object)))

    def evaluate(self, x):
        """F and dF/dx at x of shape (n, B) (complex allowed): (F (n, B), J (n, n, B))."""
        x = np.asarray(x)
        X = np.concatenate([np.ones((1,) + x.shape[1:], dtype=x.dtype), x], axis=0)
        F, J = self.homogeneous(X)
        return F, J[:, 1:]

    def homogeneous(self, X):
        """The homogenized system F^h_i(x0, x) = x0^(d_i) F_i(x / x0) and its Jacobian in all
        n + 1 variables at X = (x0, x) of shape (n + 1, B): (F^h (n, B), J^h (n, n + 1, B))."""
        X = np.asarray(X)
        table = self._table
        powers = X[:, None, :] ** np.arange(table.top + 1)[None, :, None]    # (n + 1, d + 1, B)
        m = np.prod(powers[np.arange(X.shape[0])[:, None], table.exponents.T], axis=0)   # (K, B)
        U = table.coefficients.shape[1]
        F = table.coefficients @ m[:U]
        J = np.einsum("ivu,vub->ivb", table.derivatives, m[U:].reshape((X.shape[0], U) + m.shape[1:]))
        return F, J

    @functools.cached_property
    def _table(self):
        """The homogenized monomials and what evaluating F^h and J^h needs of them."""
        E, C, d = self.exponents, self.coefficients, self.degrees
        n = self.size
        lead = d[:, None] - E.sum(axis=1)[None, :]
        rows = {}
        for i in range(n):
            for k in np.flatnonzero(C[i]):
                rows.setdefault((int(lead[i, k]),) + tuple(int(a) for a in E[k]), {})[i] = C[i, k]
        U = np.array(sorted(rows), dtype=int).reshape(-1, n + 1)        # homogeneous exponents (U, n + 1)
        Ch = np.zeros((n, len(U)), dtype=C.dtype)
        for u, key in enumerate(map(tuple, U)):
            for i, c in rows[key].items():
                Ch[i, u] = c
        parts = [U]
        D = np.zeros((n, n + 1, len(U)), dtype=C.dtype)
        for v in range(n + 1):
            Ev = U.copy()
            Ev[:, v] = np.maximum(Ev[:, v] - 1, 0)
            parts.append(Ev)
            D[:, v] = Ch * U[:, v][None, :]
        return _Table(np.concatenate(parts), Ch, D, int(d.max()))

    def perturbed(self, delta, seed=0) -> "PolynomialSystem":
        """The system with every monomial of top degree d_i of equation i given a random complex
        coefficient of size ``delta`` added (the rows are scaled to a largest coefficient of
        one): generic at infinity, so all prod d_i roots are finite and isolated (Sommese and
        Wampler 2005, section 8.4), while a root x of moderate size moves by about
        delta |x|^d_i times its condition number."""
        rng = np.random.default_rng(seed)
        n = self.size
        top = set()
        for d in set(int(v) for v in self.degrees):
            for combo in itertools.combinations_with_replacement(range(n), d):
                top.add(tuple(np.bincount(np.array(combo, dtype=int), minlength=n)))
        exponents = sorted(set(map(tuple, self.exponents.tolist())) | top)
        column = {e: j for j, e in enumerate(exponents)}
        C = np.zeros((n, len(exponents)), dtype=complex)
        C[:, [column[tuple(e)] for e in self.exponents.tolist()]] = self.coefficients
        for i in range(n):
            for e in exponents:
                if sum(e) == self.degrees[i]:
                    C[i, column[e]] += delta * (rng.normal() + 1j * rng.normal())
        return PolynomialSystem(np.array(exponents, dtype=int), C, self.degrees, self.scale, self.row_scale)

    def residual(self, Q):
        """R(Q) = row_scale F(Q / scale) for Q of shape (n, B) (the closed form, rebuilt)."""
        return self.row_scale[:, None] * self.evaluate(np.asarray(Q) / self.scale)[0]


@dataclass(frozen=True, eq=False)
class _Table:
    """Homogenized monomials: ``exponents`` (K, n + 1) holds the U monomials of F^h and then,
    per variable v, those of dF^h/dX_v; ``coefficients`` (n, U); ``derivatives`` (n, n + 1, U)."""

    exponents: np.ndarray
    coefficients: np.ndarray
    derivatives: np.ndarray
    top: int


def polynomial_system(system, omega, params=None, degree=None, scale=None) -> PolynomialSystem:
    """The polynomial system R(Q, ``omega``) = 0 of a closed-form :class:`~qvsym.HarmonicSystem`.

    Parameters
    ----------
    system : HarmonicSystem
        A closed-form system (method "closed-form") of a polynomial model.
    omega : float
        Excitation frequency (rad/s).
    params : ndarray, shape (P,), optional
        Parameter values (default the system's).
    degree : int, optional
        Total degree d of the forces in the state (default the model's ``STATE_DEGREE``).
    scale : float, optional
        The unknowns' scale (default :func:`forcing_amplitude`).

    Raises
    ------
    InputError
        The model is not polynomial, or the interpolation grid (d + 1)^n is too large.
    GenerationError
        The residual is not a polynomial of degree d (it does not match its recovery).
    """
    d = state_degree(system, degree)
    p = system.params if params is None else np.asarray(params, dtype=float)
    omega = float(omega)
    s = forcing_amplitude(system, omega, p, d) if scale is None else float(scale)
    C, E = raw_coefficients(system, omega, p, d, s)
    return _assembled(system, omega, p, C, E, s)


def raw_coefficients(system, omega, params, d, scale):
    """The monomial coefficients of R(scale x, ``omega``) (not row-scaled): (C (n, M), E (M, n)),
    every monomial of total degree at most d (see :func:`polynomial_system`)."""
    n = system.size
    if (d + 1) ** n > MAX_GRID:
        raise InputError(f"the polynomial system has n = {n} unknowns of degree {d}: its interpolation grid "
                         f"({d + 1}^{n} points) is too large; use fewer homotopy harmonics")
    p, s = params, scale
    nodes = np.cos(np.pi * np.arange(d + 1) / d)
    grid = np.stack(np.meshgrid(*([nodes] * n), indexing="ij")).reshape(n, -1)
    R = np.asarray(system.residual(s * grid, omega, p), dtype=float).reshape((n,) + (d + 1,) * n)
    Vinv = np.linalg.inv(nodes[:, None] ** np.arange(d + 1)[None, :])
    C = R
    for axis in range(1, n + 1):
        C = np.moveaxis(np.tensordot(Vinv, C, axes=([1], [axis])), 0, axis)
    C = C.reshape(n, -1)
    E = np.stack(np.meshgrid(*([np.arange(d + 1)] * n), indexing="ij")).reshape(n, -1).T
    total = E.sum(axis=1)
    top = float(np.max(np.abs(C)))
    high = float(np.max(np.abs(C[:, total > d]), initial=0.0))
    if not np.isfinite(top) or high > DEGREE_TOLERANCE * top:
        raise GenerationError(f"the residual of {system.model.name!r} is not a polynomial of degree {d} in Q "
                              f"(terms of higher degree of relative size {high / max(top, 1e-300):.1e}); "
                              "use method='aft' with the deflated multistart")
    return C[:, total <= d], E[total <= d]


def _assembled(system, omega, p, C, E, s):
    """The PolynomialSystem from raw coefficients: tiny coefficients (round-off of exact
    zeros) dropped, rows scaled, degrees read off, and checked against the closed form."""
    row = np.max(np.abs(C), axis=1)
    if np.any(row == 0):
        raise InputError(f"equation {int(np.argmin(row))} of the harmonic-balance system is identically zero")
    C = C / row[:, None]
    C[np.abs(C) < 1e-14] = 0.0
    keep = np.any(C != 0, axis=0)
    C, E = C[:, keep], E[keep]
    degrees = np.array([int(E[C[i] != 0].sum(axis=1).max()) for i in range(C.shape[0])])
    poly = PolynomialSystem(E.astype(int), C, degrees, float(s), row)
    rng = np.random.default_rng(7)
    Q = s * rng.uniform(-1.5, 1.5, size=(system.size, 5))
    R = np.asarray(system.residual(Q, omega, p), dtype=float)
    err = np.max(np.abs(poly.residual(Q) - R) / row[:, None])
    if not err <= CHECK_TOLERANCE * 10 ** max(0, int(degrees.max()) - 3):
        raise GenerationError(f"the recovered polynomial system differs from the closed form of {system.model.name!r} "
                              f"by {err:.1e} (relative); the residual may not be polynomial")
    return poly


def state_degree(system, degree):
    if degree is not None:
        return int(degree)
    if system.method != "closed-form":
        raise InputError("the polynomial system needs the closed form (method='closed-form')")
    d = getattr(system.time, "STATE_DEGREE", None)
    if d is None:
        raise InputError(f"model {system.model.name!r} is not polynomial in the state: no polynomial system "
                         "(its solutions come from the deflated multistart)")
    return max(int(d), 1)


def forcing_amplitude(system, omega, params, degree):
    """The size A of Q at which linear and nonlinear restoring forces together balance the
    forcing: |c_1| A + |c_d| A^d = |R(0)|, with c_1, c_d the linear and degree-d coefficients
    of R along a fixed unit direction (norms over the equations). For an unforced system
    (R(0) = 0) the amplitude where both are equal, (|c_1| / |c_d|)^(1 / (d - 1))."""
    n = system.size
    direction = np.random.default_rng(3).normal(size=n)
    direction /= np.linalg.norm(direction)
    r0 = float(np.linalg.norm(system.residual(np.zeros(n), omega, params)))
    guess = 1.0
    for _ in range(3):   # the fit is exact for any guess; refitting near A keeps it well conditioned
        nodes = guess * np.cos(np.pi * (np.arange(degree + 1) + 0.5) / (degree + 1))
        g = np.asarray(system.residual(direction[:, None] * nodes[None, :], omega, params), dtype=float)
        coef = np.linalg.solve(nodes[:, None] ** np.arange(degree + 1)[None, :], g.T)   # (d + 1, n)
        c1 = float(np.linalg.norm(coef[1])) if degree >= 1 else 0.0
        cd = float(np.linalg.norm(coef[degree])) if degree >= 2 else 0.0
        A = _balance(c1, cd, r0, degree)
        if not math.isfinite(A) or A <= 0:
            return 1.0
        if 0.3 <= A / guess <= 3.0:
            return A
        guess = A
    return A


def _balance(c1, cd, r0, d):
    """The positive root A of c1 A + cd A^d = r0 (or of c1 = cd A^(d - 1) when r0 = 0)."""
    if cd <= 0:
        return r0 / c1 if c1 > 0 else 1.0
    if r0 <= 0:
        return (c1 / cd) ** (1.0 / (d - 1)) if c1 > 0 else 1.0
    lo, hi = 0.0, max((r0 / cd) ** (1.0 / d), r0 / c1 if c1 > 0 else 0.0)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if c1 * mid + cd * mid ** d > r0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)
