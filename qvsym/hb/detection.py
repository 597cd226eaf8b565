"""Detection and exact location of bifurcations along a continued branch, and branch
switching at a period-doubling point onto the v = 2 branch.

Test functions, evaluated at every point of the branch (t: unit tangent in scaled
unknowns, mu: Floquet multipliers):

==================== ============================================== =====================
kind                 test function                                  zero at
==================== ============================================== =====================
fold                 t_lam (the tangent's lam component)            d lam / ds = 0
branch-point         det [dR/dQ, dR/dlam; t^T]                      a singular bordered
                                                                    Jacobian (rank drop)
period-doubling      Re prod (1 + mu_i) / (1 + |mu_i|)              a multiplier at -1
neimark-sacker       Re prod_(i<j) (mu_i mu_j - 1) / (1 + |.|)      mu_i mu_j = 1, kept
                                                                    when a complex pair
                                                                    lies on the unit circle
peak of a_k          Qck dQck/ds + Qsk dQsk/ds (k = 1, 2, 3)        d a_k / ds = 0
==================== ============================================== =====================

A sign change of a multiplier test function (period-doubling, Neimark-Sacker) between two
points whose multipliers come from different methods (Hill's at one, the monodromy
matrix's at the other), or next to a point whose multipliers are unchecked, is not by
itself a candidate: the two values are not of one function. Both ends are recomputed by
the monodromy matrix (one compiled call for all such steps) and the step is searched only
when the sign change survives. A Neimark-Sacker sign change with as many multipliers
outside the unit circle at both ends is not searched either: no complex pair crosses the
circle (the zero is a real pair with mu_i mu_j = 1, a neutral saddle). The steps dismissed
are counted in the curve's message.

A sign change between two consecutive points is located by Brent's method on the
arclength sigma of the step, every trial point being corrected onto the branch (on the
hyperplane t_i . (y - y_i) = sigma), so the location is exact to the Newton tolerance,
not read off the step grid.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from qvsym.hb.branch import BranchPoint, correct, scale_of, tangent
from qvsym.hb.curve import Bifurcation, Peak, max_abs
from qvsym.hb.monodromy import monodromy_many
from qvsym.hb.stability import UNCHECKED, floquet_multipliers, floquet_multipliers_batch

__all__ = ["test_functions", "test_functions_batch", "locate_all", "PEAK_HARMONICS"]

# peaks of the amplitudes of harmonics 1..PEAK_HARMONICS of theta are located (k >= 2:
# super-harmonic resonances of v = 1 branches)
PEAK_HARMONICS = 3
_TESTS = ("fold", "branch-point", "period-doubling", "neimark-sacker") + \
    tuple(f"peak{k}" for k in range(1, PEAK_HARMONICS + 1))


def test_functions(point, problem, dof=0):
    """Values of the test functions at a branch point, dict kind -> float."""
    system = problem.system
    layout = system.layout
    N = system.size
    t, scale = point.t, point.scale
    dQ = t[:N] * scale[:N]
    out = {"fold": float(t[-1])}
    for k in range(1, min(layout.harmonics, PEAK_HARMONICS) + 1):
        ic, is_ = layout.index(dof, k, "c"), layout.index(dof, k, "s")
        out[f"peak{k}"] = float(point.Q[ic] * dQ[ic] + point.Q[is_] * dQ[is_])
    A = np.vstack([np.column_stack([point.J, point.Jl]) * scale, t])
    sign, logdet = np.linalg.slogdet(A)
    out["branch-point"] = float(sign)  # sign only: located by bisection-safe Brent on a continuous det below
    if point.mu is not None and np.all(np.isfinite(point.mu)):
        out.update(multiplier_tests(point.mu))
    return out


def multiplier_tests(mu):
    """The period-doubling and Neimark-Sacker test functions of the multipliers ``mu`` (2n,)."""
    mu = np.asarray(mu)
    # each factor divided by a positive number: same sign, no overflow
    out = {"period-doubling": float(np.real(np.prod((1.0 + mu) / (1.0 + np.abs(mu)))))}
    m = len(mu)
    prod = 1.0 + 0j
    for i in range(m):
        for j in range(i + 1, m):
            pij = mu[i] * mu[j]
            prod *= (pij - 1.0) / (1.0 + abs(pij))
    out["neimark-sacker"] = float(prod.real)
    return out


def test_functions_batch(points, problem, dof=0, branch_signs=None):
    """:func:`test_functions` of many points at once (list of dicts, one per point).

    ``branch_signs`` (M,), if given, are the signs of the bordered determinant computed
    where the tangent was (the compiled tracer's); entries that are None (or all, without
    it) are computed here.
    """
    system = problem.system
    layout = system.layout
    N = system.size
    count = len(points)
    if count == 0:
        return []
    Q = np.array([p.Q for p in points])                  # (M, N)
    t = np.array([p.t for p in points])                  # (M, N + 1)
    scale = np.array([p.scale for p in points])          # (M, N + 1)
    dQ = t[:, :N] * scale[:, :N]
    cols = {"fold": t[:, -1]}
    for k in range(1, min(layout.harmonics, PEAK_HARMONICS) + 1):
        ic, is_ = layout.index(dof, k, "c"), layout.index(dof, k, "s")
        cols[f"peak{k}"] = Q[:, ic] * dQ[:, ic] + Q[:, is_] * dQ[:, is_]
    signs = np.empty(count)
    for k, p in enumerate(points):
        known = branch_signs is not None and branch_signs[k] is not None
        signs[k] = branch_signs[k] if known else _branch_det(p)[0]
    cols["branch-point"] = signs
    mu = np.ones((count, 2 * layout.n_dof), dtype=complex)
    given = [k for k, p in enumerate(points) if p.mu is not None]
    if given:
        mu[given] = np.array([points[k].mu for k in given])
    with_mu = np.zeros(count, dtype=bool)
    with_mu[given] = np.all(np.isfinite(mu[given]), axis=1)
    mu[~with_mu] = 1.0
    if np.any(with_mu):
        cols["period-doubling"] = np.real(np.prod((1.0 + mu) / (1.0 + np.abs(mu)), axis=1))
        m = mu.shape[1]
        prod = np.ones(count, dtype=complex)
        for i in range(m):
            for j in range(i + 1, m):
                pij = mu[:, i] * mu[:, j]
                prod *= (pij - 1.0) / (1.0 + np.abs(pij))
        cols["neimark-sacker"] = prod.real
    plain = [key for key in cols if key not in ("period-doubling", "neimark-sacker")]
    out = [dict(zip(plain, row)) for row in np.column_stack([cols[key] for key in plain]).tolist()]
    if np.any(with_mu):
        pd, ns = cols["period-doubling"].tolist(), cols["neimark-sacker"].tolist()
        for k in np.flatnonzero(with_mu).tolist():
            out[k]["period-doubling"], out[k]["neimark-sacker"] = pd[k], ns[k]
    return out


def _branch_det(point):
    A = np.vstack([np.column_stack([point.J, point.Jl]) * point.scale, point.t])
    sign, logdet = np.linalg.slogdet(A)
    return sign, logdet


def _point_at(problem, base, sigma, settings, with_mu, point_at=None):
    """The branch point at arclength sigma from ``base`` along its tangent.

    ``point_at(base, sigma)``, if given, replaces the corrector and tangent below (the
    compiled core of the standard problems passes its own; same result)."""
    if point_at is not None:
        p = point_at(base, sigma)
    else:
        p = _corrected_point(problem, base, sigma, settings)
    if p is not None and with_mu:
        _add_multipliers(problem, p)
    return p


def _corrected_point(problem, base, sigma, settings):
    N = problem.system.size
    y0 = np.concatenate([base.Q, [base.lam]])
    out = correct(problem, y0 + sigma * base.t * base.scale, y0, base.t, sigma, base.scale, settings)
    if out is None:
        return None
    y, R, J, Jl, it = out
    scale = scale_of(y[:N], base.scale[-1], 1e-300)
    border = base.t * base.scale / scale
    t = tangent(J, Jl, scale, border / np.linalg.norm(border))
    return BranchPoint(y[:N], y[-1], J, Jl, t, scale, it, sigma)


def _add_multipliers(problem, p):
    w, par = problem.omega_params(p.lam)
    p.mu, p.mu_method = floquet_multipliers(problem.system, p.Q, w, par, J_Q=p.J)


def _add_multipliers_batch(problem, points):
    """:func:`_add_multipliers` of several points in one stacked eigenvalue call (the same
    selection and checks point by point: :func:`floquet_multipliers_batch` without tracking)."""
    pairs = [problem.omega_params(p.lam) for p in points]
    mu, methods = floquet_multipliers_batch(problem.system, np.array([p.Q for p in points]).T,
                                            np.array([w for w, _ in pairs], dtype=float),
                                            np.array([par for _, par in pairs], dtype=float).T,
                                            np.array([p.J for p in points]), track=False)
    for p, m, how in zip(points, mu, methods):
        p.mu, p.mu_method = m, how


def _value(kind, p, problem, dof, ref_logdet=0.0):
    if kind == "branch-point":
        sign, logdet = _branch_det(p)
        return sign * np.exp(np.clip(logdet - ref_logdet, -700, 700))
    if kind == "fold":
        return float(p.t[-1])
    if kind.startswith("peak"):  # the one entry of test_functions that is asked for
        layout, N = problem.system.layout, problem.system.size
        k = int(kind[4:])
        ic, is_ = layout.index(dof, k, "c"), layout.index(dof, k, "s")
        dQ = p.t[:N] * p.scale[:N]
        return float(p.Q[ic] * dQ[ic] + p.Q[is_] * dQ[is_])
    return test_functions(p, problem, dof)[kind]


def _locate(kind, problem, a, b, dof, settings, point_at=None, skipped=None, locate=None):
    """Point where the test function ``kind`` vanishes between branch points a and b.

    Multipliers are computed at the trial points only for the kinds whose test function
    uses them; the located point gets them whenever the branch has them. A sign change that
    cannot be located (the corrector fails on the way, or the root finder) is noted in
    ``skipped`` (a list) and None returned."""
    with_mu = a.mu is not None  # multipliers at the located point too
    found = NotImplemented if locate is None else locate(kind, a, b.ds)
    if found is not NotImplemented:   # the whole root search in one compiled call (no multipliers on the way)
        p, why = found
        if why is not None:
            _record_missed(skipped, kind, problem, a, b, why)
        return p
    trial_mu = with_mu and kind in ("period-doubling", "neimark-sacker")
    ref = _branch_det(a)[1] if kind == "branch-point" else 0.0
    cache = {}

    def g(sigma):
        if sigma <= 0.0:
            return _value(kind, a, problem, dof, ref)
        p = _point_at(problem, a, sigma, settings, trial_mu, point_at)
        if p is None:
            raise _Failed
        cache[sigma] = p
        return _value(kind, p, problem, dof, ref)

    ds = b.ds
    try:
        ga, gb = g(0.0), g(ds)
        if not ga * gb < 0:
            return None
        sigma = brentq(g, 0.0, ds, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=100)
    except (_Failed, ValueError, RuntimeError) as exc:
        why = "the corrector failed on the way" if isinstance(exc, _Failed) else \
            (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        _record_missed(skipped, kind, problem, a, b, why)
        return None
    p = cache.get(sigma) or _point_at(problem, a, sigma, settings, trial_mu, point_at)
    if p is None:
        _record_missed(skipped, kind, problem, a, b, "the corrector failed at the root")
    return p   # the multipliers of a located fold or branch point follow, all in one call (locate_all)


def _record_missed(skipped, kind, problem, a, b, why):
    """One line in ``skipped`` (when given) for a sign change of ``kind`` between a and b not located."""
    if skipped is not None:
        name = getattr(problem, "parameter", None) or "w"
        skipped.append(f"a {kind.replace('peak', 'peak of a')} between {name} = {a.lam:.6g} and {b.lam:.6g} "
                       f"was not located ({why}) and is left out")


class _Failed(Exception):
    pass



def _accept(kind, p):
    """Reject spurious zeros of the multiplier test functions."""
    if kind not in ("period-doubling", "neimark-sacker"):
        return True
    mu = np.asarray(p.mu)
    if kind == "period-doubling":
        return bool(np.min(np.abs(mu + 1.0)) < 1e-4)
    on_circle = (np.abs(np.abs(mu) - 1.0) < 1e-4) & (np.abs(mu.imag) > 1e-6)
    # A conservative system (zero damping: |prod mu| = 1 by Liouville) keeps its complex
    # pairs on the unit circle all along the branch; mu_i mu_j - 1 then vanishes identically
    # and its sign flips are round-off, not Neimark-Sacker points.
    if abs(np.sum(np.log(np.abs(mu)))) < 1e-8:
        return False
    return bool(np.count_nonzero(on_circle) >= 2)


#: the multiplier methods that give one function of the branch: Hill's selections that pass
#: Liouville's check, or the monodromy matrix (compiled or scipy's)
_FAMILY = {"hill": "hill", "hill-imaginary": "hill", "monodromy": "monodromy", "monodromy-scipy": "monodromy"}
_MULTIPLIER_KINDS = ("period-doubling", "neimark-sacker")


def _mixed(a, b):
    """True when the multipliers of a and b come from different methods or either is unchecked."""
    how = (a.mu_method, b.mu_method)
    if UNCHECKED in how:
        return True
    return None not in how and _FAMILY.get(how[0]) != _FAMILY.get(how[1])


def _confirmed(problem, points, steps, notes):
    """The sign changes ``steps`` [(i, test index), ...] worth a search.

    A multiplier test's sign change between points i and i + 1 whose multipliers are
    :func:`_mixed` is decided by the monodromy matrices of both ends (one compiled call for
    all such steps): dismissed when the recomputed values agree in sign, or when the
    integration fails at an end (the orbit diverges within a period: the test function is
    not known there). A Neimark-Sacker sign change is dismissed, too, when as many
    multipliers lie outside the unit circle at both ends: no complex pair crosses it (the
    zero is a real pair with mu_i mu_j = 1, a neutral saddle, which :func:`_accept` would
    reject after the search). The dismissed ones are counted in ``notes``."""
    multiplier = [(i, j) for i, j in steps if _TESTS[j] in _MULTIPLIER_KINDS]
    if not multiplier:
        return steps
    doubtful = [(i, j) for i, j in multiplier if _mixed(points[i], points[i + 1])]
    by_monodromy = {}   # point index -> its multipliers by the monodromy matrix (None: the integration failed)
    if doubtful:
        ends = sorted({k for i, _ in doubtful for k in (i, i + 1)})
        pairs = [problem.omega_params(points[k].lam) for k in ends]
        out = monodromy_many(problem.system, np.array([points[k].Q for k in ends]).T,
                             np.array([w for w, _ in pairs], dtype=float),
                             np.array([par for _, par in pairs], dtype=float).T)
        by_monodromy = {k: None if o is None else o.multipliers for k, o in zip(ends, out)}
    recomputed = set(doubtful)
    agree, unknown, no_pair = [], [], []
    for i, j in multiplier:
        kind = _TESTS[j]
        mu_a, mu_b = (by_monodromy[i], by_monodromy[i + 1]) if (i, j) in recomputed else (points[i].mu, points[i + 1].mu)
        if (i, j) in recomputed and (mu_a is None or mu_b is None):
            unknown.append((i, j))
        elif (i, j) in recomputed and not multiplier_tests(mu_a)[kind] * multiplier_tests(mu_b)[kind] < 0:
            agree.append((i, j))
        elif kind == "neimark-sacker" and _outside(mu_a) == _outside(mu_b):
            no_pair.append((i, j))
    if notes is not None:
        name = getattr(problem, "parameter", None) or "w"
        if agree:
            notes.append(f"{_count(agree)} between Hill and monodromy multipliers (or unchecked ones) dismissed "
                         f"after recomputing both ends by monodromy ({_where(points, agree, name)})")
        if unknown:
            notes.append(f"{_count(unknown)} next to points with unchecked multipliers dismissed: the monodromy "
                         f"integration fails at an end, the test function is not known there "
                         f"({_where(points, unknown, name)})")
        if no_pair:
            notes.append(f"{_count(no_pair)} dismissed: as many multipliers outside the unit circle at both ends, "
                         f"no complex pair crosses it (a neutral saddle, real multipliers with mu_i mu_j = 1: "
                         f"{_where(points, no_pair, name)})")
    dropped = set(agree) | set(unknown) | set(no_pair)
    return [(i, j) for i, j in steps if (i, j) not in dropped]


def _outside(mu):
    return int(np.count_nonzero(np.abs(np.asarray(mu)) > 1.0))


def _count(steps):
    kinds = sorted({_TESTS[j] for _, j in steps})
    return f"{len(steps)} {' and '.join(kinds)} test-function sign change{'s' if len(steps) > 1 else ''}"


def _where(points, steps, name):
    return ", ".join(f"{name} {points[i].lam:.4g}-{points[i + 1].lam:.4g}" for i, _ in steps)


def locate_all(problem, points, dof, settings, point_at=None, skipped=None, locate=None):
    """Locate every bifurcation and amplitude peak along ``points``.

    ``point_at(base, sigma)``: the branch point at arclength sigma from the point ``base``
    along its tangent, corrected, with its tangent (a BranchPoint without multipliers), or
    None; the compiled core passes its own, the default is the Python corrector.
    ``locate(kind, base, ds)``, if given, does the whole search of a sign change of ``kind``
    in the step ``ds`` after ``base`` (the compiled core's, for folds and peaks): it returns
    (point or None, why not located or None), or NotImplemented for a kind it leaves to
    Brent's method here. A sign change of a test function that cannot be located is noted in
    ``skipped`` (a list of str), and so are the multiplier sign changes dismissed by
    :func:`_confirmed` (their count).

    Returns
    -------
    list of Bifurcation and Peak, in order along the branch
    """
    system = problem.system
    layout = system.layout
    located = []
    # peaks of harmonics that are round-off (symmetric models: even harmonics ~1e-19) are noise
    floor = 1e-12 * float(np.max(np.abs(np.array([p.Q for p in points]))))
    # the sign changes of every test between consecutive points, in order along the branch
    # and in the order of _TESTS at one step (nan: a test a point does not have)
    values = np.array([[p.tests.get(kind, np.nan) for kind in _TESTS] for p in points]).reshape(len(points), -1)
    peak = np.array([kind.startswith("peak") for kind in _TESTS])
    with np.errstate(invalid="ignore"):
        change = np.where(peak, (values[:-1] > 0) & (values[1:] < 0), values[:-1] * values[1:] < 0)
    steps = _confirmed(problem, points, np.argwhere(change).tolist(), skipped)
    for i, j in steps:
        kind, a, b = _TESTS[j], points[i], points[i + 1]
        p = _locate(kind, problem, a, b, dof, settings, point_at, skipped, locate)
        if p is None or not _accept(kind, p):
            continue
        if kind.startswith("peak") and float(layout.amplitudes(p.Q, dof)[int(kind[4:])]) <= floor:
            continue
        located.append((kind, i, p))
    if not located:
        return []
    # multipliers of the located points that lack them (a Peak carries none), in one call
    todo = [p for kind, i, p in located if points[i].mu is not None and p.mu is None and not kind.startswith("peak")]
    if todo:
        _add_multipliers_batch(problem, todo)
    sizes = np.atleast_1d(max_abs(layout, np.array([p.Q for _, _, p in located]).T, dof))  # one call for all
    found = []
    for (kind, i, p), size in zip(located, sizes):
        w, _ = problem.omega_params(p.lam)
        if kind.startswith("peak"):
            k = int(kind[4:])
            found.append(Peak(w, float(p.lam), k, float(layout.amplitudes(p.Q, dof)[k]), float(size), i, p.Q))
        else:
            found.append(Bifurcation(kind, w, float(size), i, p.Q, float(p.lam), p.mu))
    return found
