"""A parameter homotopy in the excitation frequency: one complete solve, every frequency after.

The coefficients of the harmonic-balance polynomial system are polynomials in w (stiffness
terms w^0, damping w^1, inertia w^2, a force in q'^k brings w^k): F(x; w) = sum_k w^k F_k(x)
for unknowns scaled by one fixed ``scale``. :func:`frequency_family` recovers the F_k by
interpolating the monomial coefficients (:func:`~qvsym.steady_states.polynomial.raw_coefficients`)
at max(2, d) + 1 frequencies and checks the fit at one more.

For all w off a finite set (the discriminant locus) the system has the same number of
isolated complex solutions, and they move analytically with w. So the total-degree homotopy
runs once, at a generic complex frequency w* (where, by the same argument, no path of the
parameter homotopy meets a singular point: the segment from a random complex w* to a real w
misses the finitely many bad frequencies with probability one; Sommese and Wampler 2005,
theorem 7.1.1 and section 7.5 "coefficient-parameter homotopy"), and every finite solution at
w* is tracked along w(t) = w* + t (w - w*) to each real sample frequency.

The family tracked is the perturbed one (:meth:`FrequencyFamily.perturbed`, as in
:func:`~qvsym.steady_states.homotopy.solve_once`): the exact family's finite roots are mostly
huge complex ones near its degenerate points at infinity, which double precision does not
resolve, so its finite count cannot be the start set; the perturbed family has all prod d_i
roots finite at every w, and Newton on the exact system at each target decides which ends are
solutions. The gain over a homotopy per frequency is that no endgame runs per frequency.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from qvsym.errors import GenerationError
from qvsym.steady_states.homotopy import (INFINITY_TOLERANCE, PERTURBATIONS, PERTURBED_DISTANCE, SINGULAR_CONDITION,
                                          newton_refine, solve_once)
from qvsym.steady_states.polynomial import (PolynomialSystem, forcing_amplitude, polynomial_system, raw_coefficients,
                                            state_degree)
from qvsym.steady_states.tracker import TrackerSettings, track

__all__ = ["FrequencyFamily", "frequency_family", "FrequencyHomotopy", "FrequencyStart", "frequency_start",
           "FrequencyTracks", "track_frequencies"]

#: the fitted family must reproduce the coefficients at an extra frequency to this (relative)
FIT_TOLERANCE = 1e-9



@dataclass(frozen=True, eq=False)
class FrequencyFamily:
    """F(x; w) = sum_k w^k F_k(x), x = Q / scale.

    Attributes
    ----------
    exponents : ndarray, shape (M, n), int
    coefficients : ndarray, shape (K + 1, n, M), float
        coefficients[k] are those of F_k (rows divided by ``row_scale``).
    degrees : ndarray, shape (n,), int
        Total degree of each equation over all k (the homogenization degree).
    scale : float
        Q = scale x.
    row_scale : ndarray, shape (n,)
    """

    exponents: np.ndarray
    coefficients: np.ndarray
    degrees: np.ndarray
    scale: float
    row_scale: np.ndarray

    @property
    def size(self) -> int:
        return int(self.exponents.shape[1])

    @functools.cached_property
    def parts(self):
        """The F_k as PolynomialSystems (all with the family's degrees)."""
        return [PolynomialSystem(self.exponents, C, self.degrees, self.scale, self.row_scale)
                for C in self.coefficients]

    def perturbed(self, delta, seed=0) -> "FrequencyFamily":
        """The family with the random complex top-degree perturbation of
        :meth:`PolynomialSystem.perturbed` added to F_0 (the same for every w)."""
        base = self.parts[0].perturbed(delta, seed)
        column = {tuple(e): j for j, e in enumerate(base.exponents.tolist())}
        cols = [column[tuple(e)] for e in self.exponents.tolist()]
        C = np.zeros((self.coefficients.shape[0],) + base.coefficients.shape, dtype=complex)
        C[:, :, cols] = self.coefficients
        C[0] = base.coefficients
        return FrequencyFamily(base.exponents, C, self.degrees, self.scale, self.row_scale)

    def at(self, omega) -> PolynomialSystem:
        """The system at one (real or complex) frequency."""
        C = sum(omega ** k * Ck for k, Ck in enumerate(self.coefficients))
        return PolynomialSystem(self.exponents, C, self.degrees, self.scale, self.row_scale)


def frequency_family(system, omega_range, params=None, degree=None) -> FrequencyFamily:
    """The family F(x; w) of the closed-form ``system`` for frequencies around ``omega_range``
    = (lo, hi) rad/s (the fit is exact for every w; the range sets the nodes and the scale).

    Raises
    ------
    GenerationError
        The coefficients are not polynomials in w of degree max(2, d).
    """
    d = state_degree(system, degree)
    p = system.params if params is None else np.asarray(params, dtype=float)
    lo, hi = (float(v) for v in omega_range)
    mid = 0.5 * (lo + hi)
    scale = forcing_amplitude(system, mid, p, d)
    K = max(2, d)
    half = max(0.5 * (hi - lo), 0.25 * mid)
    nodes = mid + half * np.cos(np.pi * (np.arange(K + 1) + 0.5) / (K + 1))
    raw = [raw_coefficients(system, w, p, d, scale) for w in nodes]
    E = raw[0][1]
    V = nodes[:, None] ** np.arange(K + 1)[None, :]
    C = np.linalg.solve(V, np.stack([c for c, _ in raw]).reshape(K + 1, -1)).reshape((K + 1,) + raw[0][0].shape)
    check = mid + 0.37 * half
    C_check, _ = raw_coefficients(system, check, p, d, scale)
    fitted = sum(check ** k * C[k] for k in range(K + 1))
    row = np.max(np.abs(C_check), axis=1)
    err = float(np.max(np.abs(fitted - C_check) / row[:, None]))
    if not err <= FIT_TOLERANCE * 10 ** max(0, d - 3):
        raise GenerationError(f"the harmonic-balance coefficients of {system.model.name!r} are not polynomials of "
                              f"degree {K} in w (fit error {err:.1e}); no parameter homotopy")
    row_scale = np.max(np.abs(C), axis=(0, 2))
    C = C / row_scale[None, :, None]
    # exact zeros come out of the fit as round-off, amplified by the Vandermonde matrix in w
    C[np.abs(C) < 100 * FIT_TOLERANCE] = 0.0
    keep = np.any(C != 0, axis=(0, 1))
    C, E = C[:, :, keep], E[keep]
    degrees = np.array([int(E[np.any(C[:, i] != 0, axis=0)].sum(axis=1).max()) for i in range(C.shape[1])])
    return FrequencyFamily(E.astype(int), C, degrees, float(scale), row_scale)


@dataclass(frozen=True, eq=False)
class FrequencyHomotopy:
    """H(X, t) = [F^h(X; w(t)); a . X - 1] with w(t) = w0 + t (w1 - w0), w1 one per path (B,)."""

    family: FrequencyFamily
    omega0: complex
    omega1: np.ndarray
    patch: np.ndarray

    def restrict(self, idx):
        """The homotopy of the paths ``idx`` (the tracker's active ones)."""
        return FrequencyHomotopy(self.family, self.omega0, self.omega1[idx], self.patch)

    def evaluate(self, X, t):
        """(H, dH/dX, dH/dt) at X (n + 1, B), t (B,)."""
        dw = self.omega1 - self.omega0
        w = self.omega0 + t * dw
        F = J = Ft = 0
        for k, part in enumerate(self.family.parts):
            Fk, Jk = part.homogeneous(X)
            F = F + w ** k * Fk
            J = J + w ** k * Jk
            if k:
                Ft = Ft + k * w ** (k - 1) * dw * Fk
        H = np.concatenate([F, (self.patch @ X - 1.0)[None, :]])
        JX = np.concatenate([J, np.broadcast_to(self.patch[:, None], X.shape)[None]], axis=0)
        Ht = np.concatenate([Ft, np.zeros((1,) + X.shape[1:])])
        return H, JX, Ht


@dataclass(frozen=True, eq=False)
class FrequencyTracks:
    """The finite solutions at w* tracked to each target frequency.

    Attributes
    ----------
    omegas : ndarray, shape (T,)
        The target frequencies (rad/s).
    solutions : list of ndarray (n, S_j), complex
        The distinct finite regular endpoints at each target (scaled unknowns x).
    paths, failed, at_infinity : ndarray of int, shape (T,)
        Paths per target (the finite count at w*), those lost or ending singular, those whose
        endpoint has |x0| / |X| below INFINITY_TOLERANCE (a solution that left to infinity
        exactly at that frequency).
    start : HomotopySolve
        The total-degree solve at w*.
    omega_star : complex
    steps : int
    family : FrequencyFamily
    infinity_reach : ndarray, shape (T,)
        At each target, the smallest max |x| of an end that is not a root of the exact system:
        every well-conditioned root below it is among ``solutions``.
    """

    omegas: np.ndarray
    solutions: list
    paths: np.ndarray
    failed: np.ndarray
    at_infinity: np.ndarray
    start: object
    omega_star: complex
    steps: int
    family: FrequencyFamily
    infinity_reach: np.ndarray = None

    def real_solutions(self, j, tolerance=1e-8):
        """The real ones among ``solutions[j]``: shape (n, R), float."""
        x = self.solutions[j]
        size = np.maximum(np.max(np.abs(x), axis=0), 1.0)
        return x[:, np.max(np.abs(x.imag), axis=0) <= tolerance * size].real


@dataclass(frozen=True, eq=False)
class FrequencyStart:
    """The total-degree solve at a generic complex frequency, from which every real frequency of
    the range is reached by the parameter homotopy.

    Attributes
    ----------
    family : FrequencyFamily
        The exact family.
    perturbed : FrequencyFamily
        The family with the top-degree perturbation (:meth:`FrequencyFamily.perturbed`) that
        the paths follow: generic at infinity, all its prod d_i roots finite.
    omega_star : complex
        The start frequency (rad/s), w* = mid + span (u + i v), u in (-0.3, 0.3), v in (0.3, 0.6).
    start : HomotopySolve
        Every path of the total-degree homotopy of the perturbed family at w*, accounted for.
    patch : ndarray, shape (n + 1,), complex
    system : HarmonicSystem
        The closed form at H0 (the ends are refined on its exact recovery at each target).
    attempts : tuple of (float, int)
        Every perturbation tried and the paths that failed at w* with it (the smallest that
        leaves none failed is kept).
    """

    family: FrequencyFamily
    perturbed: FrequencyFamily
    omega_star: complex
    start: object
    patch: np.ndarray
    attempts: tuple = ()
    system: object = None


def frequency_start(system, omega_range, seed=0, settings=TrackerSettings()) -> FrequencyStart:
    """The :class:`FrequencyStart` of the closed-form ``system`` (at its H0) for frequencies in
    ``omega_range`` = (lo, hi) rad/s; ``seed`` fixes w*, gamma, the patches and the perturbation."""
    lo, hi = (float(v) for v in omega_range)
    family = frequency_family(system, (lo, hi))
    rng = np.random.default_rng(seed)
    mid, span = 0.5 * (lo + hi), max(hi - lo, 0.25 * (lo + hi))
    omega_star = complex(mid + span * (rng.uniform(-0.3, 0.3) + 1j * rng.uniform(0.3, 0.6)))
    attempts = []
    for delta in PERTURBATIONS:
        perturbed = family.perturbed(delta, seed=int(rng.integers(1 << 31)))
        start = solve_once(perturbed.at(omega_star), seed=seed, settings=settings, perturbation=0.0)
        attempts.append((float(delta), start.failed))
        if start.failed == 0:
            break
    patch = rng.normal(size=family.size + 1) + 1j * rng.normal(size=family.size + 1)
    return FrequencyStart(family, perturbed, omega_star, start, patch / np.linalg.norm(patch), tuple(attempts),
                          system)


def track_frequencies(start, omegas, settings=TrackerSettings()) -> FrequencyTracks:
    """The roots of the perturbed family at w* tracked to each of ``omegas`` (rad/s), all paths
    in one batch, and Newton on the exact system at each end (as in
    :func:`~qvsym.steady_states.homotopy.solve_once`: a root of the exact system when it
    converges, well conditioned, within PERTURBED_DISTANCE; otherwise at infinity, and
    ``infinity_reach`` the smallest such end). Returns :class:`FrequencyTracks`."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    family, patch = start.family, start.patch
    x = start.start.solutions
    S, T = x.shape[1], omegas.size
    X = np.concatenate([np.ones((1, S), dtype=complex), x])
    X = np.tile(X / (patch @ X)[None, :], (1, T))
    steps = 0
    end = np.full_like(X, np.nan)
    ok = np.zeros(S * T, dtype=bool)
    if S:
        hom = FrequencyHomotopy(start.perturbed, start.omega_star, np.repeat(omegas, S).astype(complex), patch)
        end, ok, steps = track(hom, X, _unit_path, settings)
    solutions, failed, infinite = [], np.zeros(T, dtype=int), np.zeros(T, dtype=int)
    reach = np.full(T, np.inf)
    for j, w in enumerate(omegas):
        cols = slice(j * S, (j + 1) * S)
        E, good = end[:, cols], ok[cols]
        size = np.max(np.abs(E), axis=0)
        inf = good & (np.abs(E[0]) <= INFINITY_TOLERANCE * size)
        fin = good & ~inf
        with np.errstate(all="ignore"):
            guess = E[1:, fin] / E[0, fin][None, :]
        # Newton on the recovery at w itself (exact to round-off; the fit in w is not as good)
        xf, conv, cond = newton_refine(polynomial_system(start.system, w, scale=family.scale), guess)
        near = np.max(np.abs(xf - guess), axis=0) <= PERTURBED_DISTANCE * np.maximum(np.max(np.abs(xf), axis=0), 1.0)
        exact = conv & near & (cond < SINGULAR_CONDITION)
        kept = _distinct(xf[:, exact])
        solutions.append(kept)
        far = int(np.sum(~exact))
        infinite[j] = int(np.sum(inf)) + far
        # two ends at one root of the exact system: a jump (or a multiple root): not decided
        failed[j] = int(np.sum(~good)) + int(np.sum(exact)) - kept.shape[1]
        sizes = np.concatenate([np.max(np.abs(guess[:, ~exact]), axis=0), np.full(int(np.sum(inf)), np.inf)])
        reach[j] = float(np.min(sizes, initial=np.inf))
    return FrequencyTracks(omegas, solutions, np.full(T, S), failed, infinite, start.start, start.omega_star,
                           int(steps), family, reach)


def _unit_path(s):
    return s, np.ones(np.shape(s), dtype=complex)


def _distinct(x, tol=1e-7):
    keep = []
    for j in range(x.shape[1]):
        if not any(np.max(np.abs(x[:, j] - x[:, k])) <= tol * max(1.0, float(np.max(np.abs(x[:, j]))))
                   for k in keep):
            keep.append(j)
    return x[:, keep]
