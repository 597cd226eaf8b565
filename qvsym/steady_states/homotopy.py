"""All isolated complex solutions of a polynomial system by a total-degree homotopy.

Start system G_i(x) = x_i^(d_i) - 1 (d_i the degree of equation i), with the prod d_i known
solutions (roots of unity); homotopy H(x, t) = (1 - t) gamma G(x) + t F(x) with a random
complex gamma: for all but finitely many gamma on the unit circle no path meets a singular
point for t in [0, 1) (the "gamma trick", Sommese and Wampler, *The Numerical Solution of
Systems of Polynomials*, 2005, section 8.4), so every isolated solution of F is the end of a
path. The paths are tracked in projective space (X = (x0, x) with a random affine patch
a . X = 1, the homogenized F^h and G^h), where paths that go to infinity in C^n converge to a
point with x0 = 0; the geometric endgame of :func:`_endpoints` decides where each ends.

Every path is accounted for: finite nonsingular, finite singular (a multiple root), at
infinity, or failed (lost by the tracker, or not decided by 1 - t = 5e-12). Two paths ending
at one nonsingular solution have jumped (path crossing); they and the lost paths are tracked
again with smaller steps, and what stays wrong is counted as failed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np

from qvsym.steady_states.tracker import TrackerSettings, real_segment, track

__all__ = ["TotalDegreeHomotopy", "HomotopySolve", "solve_polynomial", "solve_once", "newton_refine", "INFINITY_TOLERANCE", "REAL_TOLERANCE"]

#: an endpoint with |x0| below this share of |X| is at infinity
INFINITY_TOLERANCE = 1e-7
#: a finite solution whose imaginary part is below this share of its size is real
REAL_TOLERANCE = 1e-8
#: a finite endpoint with a Jacobian condition number above this is singular
SINGULAR_CONDITION = 1e10
#: an undecided path whose affine point moves less than this (relative) between two endgame
#: levels has converged to a singular endpoint
SINGULAR_AGREEMENT = 1e-5
#: ... and whose |x| grows by increments that do not shrink below this ratio diverges (a path to
#: a finite end approaches it by increments shrinking as 10^(-1/c) per level, c its winding number)
GROWTH_RATIO = 0.95
#: a path whose residual falls by less than this per endgame level (tenfold is a finite end) diverges
FINITE_FALL = 0.2
#: sizes of the random complex top-degree perturbation tried in turn (rows scaled to a largest
#: coefficient of one)
PERTURBATIONS = (1e-9, 1e-7, 1e-5)
#: Newton on the exact system from a perturbed root must stay this close (relative) to it
PERTURBED_DISTANCE = 0.05
#: Newton's solution ends a path only when the path's point at the level is this close to it
#: (relative; Newton from far would land in any basin)
ENDPOINT_DISTANCE = 1e-3


@dataclass(frozen=True, eq=False)
class TotalDegreeHomotopy:
    """H(X, t) = [(1 - t) gamma G^h(X) + t F^h(X); a . X - 1] for X = (x0, x) in C^(n + 1)."""

    poly: object
    gamma: complex
    patch: np.ndarray

    def evaluate(self, X, t):
        """(H (n + 1, B), dH/dX (n + 1, n + 1, B), dH/dt (n + 1, B)) at X (n + 1, B), t (B,)."""
        d = self.poly.degrees[:, None]
        x0, x = X[0], X[1:]
        G = x ** d - x0[None, :] ** d
        n = x.shape[0]
        dG = np.zeros((n, n + 1) + X.shape[1:], dtype=complex)
        dG[:, 0] = -d * x0[None, :] ** (d - 1)
        dG[np.arange(n), np.arange(1, n + 1)] = d * x ** (d - 1)
        F, JF = self.poly.homogeneous(X)
        a, b = (1.0 - t) * self.gamma, t
        H = np.concatenate([a * G + b * F, (self.patch @ X - 1.0)[None, :]])
        J = np.concatenate([a * dG + b * JF, np.broadcast_to(self.patch[:, None], X.shape)[None]], axis=0)
        Ht = np.concatenate([F - self.gamma * G, np.zeros((1,) + X.shape[1:])])
        return H, J, Ht

    def start_points(self):
        """The prod d_i solutions of the start system on the patch, shape (n + 1, paths)."""
        roots = [np.exp(2j * np.pi * np.arange(d) / d) for d in self.poly.degrees]
        x = np.array(list(itertools.product(*roots)), dtype=complex).T
        X = np.concatenate([np.ones((1, x.shape[1]), dtype=complex), x])
        return X / (self.patch @ X)[None, :]


@dataclass(frozen=True, eq=False)
class HomotopySolve:
    """Every path of a total-degree homotopy, accounted for.

    Attributes
    ----------
    paths : int
        Paths tracked (the Bezout number prod d_i).
    solutions : ndarray, shape (n, S), complex
        The finite nonsingular solutions in the scaled unknowns x (Q = scale x).
    singular : ndarray, shape (n, K), complex
        Finite singular endpoints (multiple roots), distinct.
    at_infinity, failed : int
        Paths that ended at infinity, paths that failed (after the second tracking).
    crossings : int
        Paths that had jumped onto another's endpoint in the first tracking (tracked again).
    steps : int
        Accepted tracker steps, summed over all paths.
    infinity_reach : float
        The smallest max |x| at which a path judged at infinity was left (at 1 - t = 5e-12 or
        where it was lost): a finite solution beyond it could be among those paths, one below
        it would have been reached (inf when no path went to infinity).
    gamma : complex
    perturbation : float
        The size of the top-degree perturbation of the run kept (0: the exact system).
    attempts : tuple of (float, int)
        Every perturbation tried and the paths that failed with it.
    other_runs : int
        Roots in ``solutions`` that only an earlier (smaller) perturbation found: the run kept
        counts their paths at infinity (its perturbation moved them too far for Newton).
    """

    paths: int
    solutions: np.ndarray = field(repr=False)
    singular: np.ndarray = field(repr=False)
    at_infinity: int
    failed: int
    crossings: int
    steps: int
    gamma: complex
    infinity_reach: float = np.inf
    perturbation: float = 0.0
    attempts: tuple = ()
    other_runs: int = 0

    @property
    def finite(self) -> int:
        """Finite endpoints (nonsingular solutions and singular points)."""
        return int(self.solutions.shape[1] + self.singular.shape[1])

    def real_solutions(self, tolerance=REAL_TOLERANCE):
        """The real ones among ``solutions``: shape (n, R), float."""
        x = self.solutions
        size = np.maximum(np.max(np.abs(x), axis=0), 1.0)
        real = np.max(np.abs(x.imag), axis=0) <= tolerance * size
        return x[:, real].real


def solve_polynomial(poly, seed=0, settings=TrackerSettings(), perturbations=PERTURBATIONS) -> HomotopySolve:
    """Every isolated solution of the :class:`~qvsym.steady_states.polynomial.PolynomialSystem` ``poly``.

    Runs :func:`solve_once` with each of ``perturbations`` in turn until one leaves no path
    failed (the last is kept otherwise); every root of ``poly`` that any run found is kept
    (each is a root of ``poly``, by Newton on it), the path accounting and ``infinity_reach``
    are those of the run kept, and ``attempts`` lists (perturbation, failed paths) of each.
    A larger perturbation brings the roots from infinity nearer (a smaller reach) and lets the
    endgame separate them; the smallest that decides every path is used.
    """
    attempts, found = [], []
    for delta in perturbations:
        result = solve_once(poly, seed=seed, settings=settings, perturbation=delta)
        attempts.append((float(delta), result.failed))
        found.append(result.solutions)
        if result.failed == 0:
            break
    kept = result.solutions
    extra = [x[:, [not any(_same(x[:, j], kept[:, k]) for k in range(kept.shape[1])) for j in range(x.shape[1])]]
             for x in found[:-1]]
    extra = _distinct(np.concatenate(extra, axis=1)) if extra else kept[:, :0]
    return replace(result, solutions=np.concatenate([kept, extra], axis=1), attempts=tuple(attempts),
                   other_runs=int(extra.shape[1]))


def solve_once(poly, seed=0, settings=TrackerSettings(), perturbation=PERTURBATIONS[0]) -> HomotopySolve:
    """One total-degree homotopy for ``poly``.

    ``seed`` fixes gamma, the patch and the perturbation (a result is reproducible);
    ``settings`` the tracker. With ``perturbation`` > 0 (default) the homotopy solves the
    perturbed system (:meth:`PolynomialSystem.perturbed`), whose prod d_i roots are all finite,
    and Newton on ``poly`` from each decides: a root of ``poly`` when it converges, well
    conditioned, within PERTURBED_DISTANCE; otherwise the perturbed root is one the
    perturbation brought in from infinity (counted at infinity; ``infinity_reach`` is the
    smallest of them). Without it, paths to infinity meet the degenerate top-degree part of a
    harmonic-balance system (a power of a1^2 + b1^2 at the points a1 = +-i b1), where round-off
    of the coefficients leaves clusters of roots no endgame separates in double precision.
    """
    rng = np.random.default_rng(seed)
    n = poly.size
    gamma = complex(np.exp(2j * np.pi * rng.uniform()))
    patch = rng.normal(size=n + 1) + 1j * rng.normal(size=n + 1)
    patch /= np.linalg.norm(patch)
    exact = poly
    if perturbation:
        poly = exact.perturbed(perturbation, seed=int(rng.integers(1 << 31)))
    hom = TotalDegreeHomotopy(poly, gamma, patch)
    starts = hom.start_points()
    # the perturbed system has no root at infinity: the growth heuristic (_diverging) is not
    # needed there, and an undecided path stays failed
    heuristic = not perturbation
    kind, x, steps, reach = _endpoints(hom, starts, settings, heuristic)
    crossed = _crossings(kind, x)
    # retracked with smaller steps: paths lost before the endgame and paths that jumped (a path
    # the endgame could not decide is not retracked: smaller steps do not move t closer to 1)
    again = np.flatnonzero((kind == "lost") | crossed)
    if again.size:
        fine = replace(settings, max_step=settings.max_step / 8, tol=settings.tol / 100,
                       first_step=settings.first_step / 8)
        k2, x2, more, r2 = _endpoints(hom, starts[:, again], fine, heuristic)
        steps += more
        kind[again], x[:, again], reach[again] = k2, x2, r2
        still = _crossings(kind, x)
        kind[still & (kind == "regular")] = "failed"
    kind[kind == "lost"] = "failed"
    if perturbation:
        _to_exact(exact, kind, x, reach)
        # two perturbed roots at one root of the exact system: a jump, or a multiple root
        # split by the perturbation (which Newton then finds singular): not decided
        kind[_crossings(kind, x)] = "failed"
    regular = _distinct(x[:, kind == "regular"])
    singular = _distinct(x[:, kind == "singular"])
    return HomotopySolve(paths=int(starts.shape[1]), solutions=regular, singular=singular,
                         at_infinity=int(np.sum(kind == "infinity")), failed=int(np.sum(kind == "failed")),
                         crossings=int(np.sum(crossed)), steps=int(steps), gamma=gamma,
                         infinity_reach=float(np.min(reach[kind == "infinity"], initial=np.inf)),
                         perturbation=float(perturbation), attempts=((float(perturbation), int(np.sum(kind == "failed"))),))


def _to_exact(exact, kind, x, reach):
    """Newton on the exact system from every regular (or singular) root of the perturbed one (in place):
    "regular" when it converges well conditioned within PERTURBED_DISTANCE, "infinity"
    otherwise (reach: its size)."""
    reg = np.flatnonzero((kind == "regular") | (kind == "singular"))
    if reg.size == 0:
        return
    xf, conv, cond = newton_refine(exact, x[:, reg])
    size = np.max(np.abs(x[:, reg]), axis=0)
    # relative to the root Newton found: a huge perturbed root must not count as near a small one
    near = np.max(np.abs(xf - x[:, reg]), axis=0) <= PERTURBED_DISTANCE * np.maximum(np.max(np.abs(xf), axis=0), 1.0)
    # an ill-conditioned end is not told apart from the perturbation's roots near infinity
    # (a multiple root of the exact system too: it then sets infinity_reach)
    good = conv & near & (cond < SINGULAR_CONDITION)
    x[:, reg[good]] = xf[:, good]
    kind[reg[~good]] = "infinity"
    reach[reg[~good]] = size[~good]


def _endpoints(hom, starts, settings, diverging=True):
    """Track from t = 0 to 1 - r, then the geometric endgame: on to t = 1 - r 10^-k, k = 1, 2,
    ..., and at every level Newton on F(x) = 0 from the affine point. A path is "regular" when
    Newton converges to a well-conditioned solution within ENDPOINT_DISTANCE of the point,
    "infinity" when |x0| / |X| falls below INFINITY_TOLERANCE or the residual |F(x(t))| stops
    falling with 1 - t (:func:`_diverging`), "singular" when the affine point converges to a solution Newton cannot make
    well-conditioned (a multiple root), "lost" when the tracker lost it before the endgame,
    "failed" otherwise: (kind (B,), x (n, B), steps, reach (B,): max |x| where a path at
    infinity was left, nan for the others)."""
    poly = hom.poly
    r = settings.endgame_radius
    X, ok, steps = track(hom, starts, real_segment(0.0, 1.0 - r), settings)
    B = X.shape[1]
    kind = np.where(ok, "failed", "lost").astype(object)
    x = np.full((poly.size, B), np.nan + 0j)
    residual = np.full((settings.endgame_levels + 1, B), np.nan)
    sizes = np.full((settings.endgame_levels + 1, B), np.nan)
    prev = np.full((poly.size, B), np.nan + 0j)
    active = ok.copy()
    for level in range(settings.endgame_levels + 1):
        if level:
            idx = np.flatnonzero(active)
            t0, t1 = 1.0 - r * 10.0 ** (1 - level), 1.0 - r * 10.0 ** -level
            X[:, idx], moved, more = track(hom, X[:, idx], real_segment(t0, t1), settings)
            steps += more
            # a path lost this close to t = 1 is judged on the levels it reached
            active[idx[~moved]] = False
        idx = np.flatnonzero(active)
        if idx.size == 0:
            break
        size = np.max(np.abs(X[:, idx]), axis=0)
        with np.errstate(all="ignore"):
            guess = X[1:, idx] / X[0, idx][None, :]
        fin = np.isfinite(guess).all(axis=0) & (np.abs(X[0, idx]) > INFINITY_TOLERANCE * size)
        with np.errstate(all="ignore"):
            residual[level, idx[fin]] = np.max(np.abs(poly.evaluate(guess[:, fin])[0]), axis=0)
            sizes[level, idx[fin]] = np.max(np.abs(guess[:, fin]), axis=0)
        xf, conv, cond = newton_refine(poly, np.where(fin[None, :], guess, 0.0))
        near_end = np.max(np.abs(xf - guess), axis=0) <= ENDPOINT_DISTANCE * np.maximum(np.max(np.abs(xf), axis=0), 1.0)
        good = fin & conv & near_end & (cond < SINGULAR_CONDITION) & \
            (np.max(np.abs(xf), axis=0) < 1.0 / INFINITY_TOLERANCE)
        kind[idx[good]], x[:, idx[good]] = "regular", xf[:, good]
        kind[idx[~fin]] = "infinity"
        active[idx[good | ~fin]] = False
        rest = ~(good | ~fin)
        still = idx[rest]
        if level >= 2:
            g = guess[:, rest]
            near = np.max(np.abs(g - prev[:, still]), axis=0) <= \
                SINGULAR_AGREEMENT * np.maximum(np.max(np.abs(g), axis=0), 1.0)
            kind[still[near]], x[:, still[near]] = "singular", g[:, near]
            active[still[near]] = False
        prev[:, idx] = guess
    undecided = np.flatnonzero(kind == "failed")
    with np.errstate(all="ignore"):
        size = np.max(np.abs(X[1:]), axis=0) / np.abs(X[0])
    if diverging:
        kind[undecided[_diverging(residual[:, undecided], sizes[:, undecided])]] = "infinity"
    reach = np.where(kind == "infinity", size, np.nan)
    return kind, x, steps, np.where(np.isfinite(reach) | (kind != "infinity"), reach, np.inf)


def _diverging(residual, sizes):
    """True for every column of |F(x(t))| and |x(t)| at the endgame levels (rows; nan where
    not reached) that shows a path going to infinity. On a path to a finite endpoint x*,
    F(x(t)) = -(1 - t) gamma G(x(t)) / t with G(x(t)) -> G(x*) falls tenfold per level, and
    |x(t)| approaches |x*| by increments that shrink geometrically. A path whose residual fell
    by less than FINITE_FALL at each of the last two levels while |x| grew by increments that
    did not shrink (ratio at least GROWTH_RATIO) at the last two goes to infinity."""
    out = np.zeros(residual.shape[1], dtype=bool)
    for j in range(residual.shape[1]):
        ok = np.isfinite(residual[:, j]) & np.isfinite(sizes[:, j])
        r, x = residual[ok, j], sizes[ok, j]
        if r.size < 4:
            continue
        step = np.diff(x[-4:])
        slow = bool(np.all(r[-2:] >= FINITE_FALL * r[-3:-1]))
        growing = bool(np.all(step > 0) and np.all(step[1:] >= GROWTH_RATIO * step[:-1]))
        out[j] = slow and growing
    return out


def newton_refine(poly, x, iterations=12):
    """Complex Newton on F(x) = 0 from x (n, B): (x, converged, condition number of dF/dx
    with its rows and columns scaled: rows to a largest entry of one, columns by max(1, |x_j|),
    so that a large solution is not called singular for its size alone)."""
    x = np.array(x, dtype=complex)
    conv = np.zeros(x.shape[1], dtype=bool)
    for _ in range(iterations):
        F, J = poly.evaluate(x)
        try:
            dx = np.moveaxis(np.linalg.solve(np.moveaxis(J, -1, 0), np.moveaxis(F, -1, 0)[..., None])[..., 0], 0, -1)
        except np.linalg.LinAlgError:  # fallback: a singular Jacobian in the batch; the points stay unconverged (not regular)
            break
        x = x - dx
        conv = np.max(np.abs(dx), axis=0) <= 1e-11 * np.maximum(np.max(np.abs(x), axis=0), 1.0)
        if np.all(conv):
            break
    F, J = poly.evaluate(x)
    Js = np.moveaxis(J * np.maximum(np.abs(x), 1.0)[None, :, :], -1, 0)
    with np.errstate(all="ignore"):
        Js = Js / np.maximum(np.max(np.abs(Js), axis=2, keepdims=True), 1e-300)
        cond = np.linalg.cond(Js)
    size = np.maximum(np.max(np.abs(x), axis=0), 1.0) ** poly.degrees.max()
    conv &= np.max(np.abs(F), axis=0) <= 1e-10 * size
    return x, conv, np.where(np.isfinite(cond), cond, np.inf)


def _crossings(kind, x):
    """True for every regular endpoint that another path reached too."""
    reg = np.flatnonzero(kind == "regular")
    out = np.zeros(kind.shape, dtype=bool)
    for a, b in itertools.combinations(reg, 2):
        if _same(x[:, a], x[:, b]):
            out[a] = out[b] = True
    return out


def _same(u, v, tol=1e-7):
    return bool(np.max(np.abs(u - v)) <= tol * max(1.0, float(np.max(np.abs(u)))))


def _distinct(x):
    keep = []
    for j in range(x.shape[1]):
        if not any(_same(x[:, j], x[:, k]) for k in keep):
            keep.append(j)
    return x[:, keep]
