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

A sign change between two consecutive points is located by Brent's method on the
arclength sigma of the step, every trial point being corrected onto the branch (on the
hyperplane t_i . (y - y_i) = sigma), so the location is exact to the Newton tolerance,
not read off the step grid.
"""

from __future__ import annotations

import numpy as np

from .curve import Bifurcation, Peak

__all__ = ["test_functions", "locate_all", "switch_to_period_doubled", "embed_subharmonic"]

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
        mu = np.asarray(point.mu)
        # each factor divided by a positive number: same sign, no overflow
        out["period-doubling"] = float(np.real(np.prod((1.0 + mu) / (1.0 + np.abs(mu)))))
        m = len(mu)
        prod = 1.0 + 0j
        for i in range(m):
            for j in range(i + 1, m):
                pij = mu[i] * mu[j]
                prod *= (pij - 1.0) / (1.0 + abs(pij))
        out["neimark-sacker"] = float(prod.real)
    return out


def _branch_det(point):
    A = np.vstack([np.column_stack([point.J, point.Jl]) * point.scale, point.t])
    sign, logdet = np.linalg.slogdet(A)
    return sign, logdet


def _point_at(problem, base, sigma, settings, with_mu):
    """The branch point at arclength sigma from ``base`` along its tangent."""
    from .continuation import _Point, _newton, _scale_of, _tangent

    N = problem.system.size
    y0 = np.concatenate([base.Q, [base.lam]])
    out = _newton(problem, y0 + sigma * base.t * base.scale, y0, base.t, sigma, base.scale, settings)
    if out is None:
        return None
    y, R, J, Jl, it = out
    scale = _scale_of(y[:N], base.scale[-1], 1e-300)
    border = base.t * base.scale / scale
    t = _tangent(J, Jl, scale, border / np.linalg.norm(border))
    p = _Point(y[:N], y[-1], J, Jl, t, scale, it, sigma)
    if with_mu:
        from .stability import floquet_multipliers

        w, par = problem.omega_params(p.lam)
        p.mu = floquet_multipliers(problem.system, p.Q, w, par, J_Q=J)[0]
    return p


def _value(kind, p, problem, dof, ref_logdet=0.0):
    if kind == "branch-point":
        sign, logdet = _branch_det(p)
        return sign * np.exp(np.clip(logdet - ref_logdet, -700, 700))
    return test_functions(p, problem, dof)[kind]


def _locate(kind, problem, a, b, dof, settings):
    """Point where the test function ``kind`` vanishes between branch points a and b."""
    from scipy.optimize import brentq

    with_mu = a.mu is not None  # multipliers at the located point too
    ref = _branch_det(a)[1] if kind == "branch-point" else 0.0
    cache = {}

    def g(sigma):
        if sigma <= 0.0:
            return _value(kind, a, problem, dof, ref)
        p = _point_at(problem, a, sigma, settings, with_mu)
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
    except (_Failed, ValueError, RuntimeError):
        return None
    p = cache.get(sigma) or _point_at(problem, a, sigma, settings, with_mu)
    return p


class _Failed(Exception):
    pass


def _max_abs(layout, Q, dof, samples=256):
    from .curve import max_abs

    return max_abs(layout, Q, dof, samples)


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


def locate_all(problem, points, dof, settings):
    """Locate every bifurcation and amplitude peak along ``points``.

    Returns
    -------
    list of Bifurcation and Peak, in order along the branch
    """
    system = problem.system
    layout = system.layout
    found = []
    # peaks of harmonics that are round-off (symmetric models: even harmonics ~1e-19) are noise
    floor = 1e-12 * max(float(np.max(np.abs(p.Q))) for p in points)
    for i in range(len(points) - 1):
        a, b = points[i], points[i + 1]
        for kind in _TESTS:
            if kind not in a.tests or kind not in b.tests:
                continue
            if kind.startswith("peak"):
                if not (a.tests[kind] > 0 > b.tests[kind]):
                    continue
            elif not a.tests[kind] * b.tests[kind] < 0:
                continue
            p = _locate(kind, problem, a, b, dof, settings)
            if p is None or not _accept(kind, p):
                continue
            w, _ = problem.omega_params(p.lam)
            if kind.startswith("peak"):
                k = int(kind[4:])
                amp = float(layout.amplitudes(p.Q, dof)[k])
                if amp <= floor:
                    continue
                found.append(Peak(w, float(p.lam), k, amp, _max_abs(layout, p.Q, dof), i, p.Q))
            else:
                found.append(Bifurcation(kind, w, _max_abs(layout, p.Q, dof), i, p.Q, float(p.lam), p.mu))
    return found


def embed_subharmonic(Q, layout, subharmonic):
    """Coefficients Q of a branch with order v (layout) written in the ansatz of order
    ``subharmonic`` = m v with m H harmonics: harmonic k -> harmonic m k.

    Returns
    -------
    Q_new : ndarray, shape (n (2 m H + 1),)
    """
    from .layout import Layout

    m = subharmonic // layout.subharmonic
    if m * layout.subharmonic != subharmonic:
        from .errors import InputError

        raise InputError(f"subharmonic {subharmonic} is not a multiple of {layout.subharmonic}")
    new = Layout(layout.coordinates, m * layout.harmonics, subharmonic)
    out = np.zeros(new.size)
    for i in range(layout.n_dof):
        out[new.index(i, 0)] = Q[layout.index(i, 0)]
        for k in range(1, layout.harmonics + 1):
            out[new.index(i, m * k, "c")] = Q[layout.index(i, k, "c")]
            out[new.index(i, m * k, "s")] = Q[layout.index(i, k, "s")]
    return out, new


def switch_to_period_doubled(curve, bifurcation, omega=None, harmonics=None, direction=None,
                             method=None, max_points=5000, stability=True, amplitude=None):
    """Branch switching at a period-doubling point onto the period-2 (v = 2) branch.

    The period-1 solution at the bifurcation is written in the v = 2 ansatz with 2H
    harmonics; there its extended Jacobian [dR/dQ, dR/dw] has a two-dimensional null
    space: the embedded period-1 tangent and the period-doubled mode (odd harmonics of
    theta = w t / 2). The new branch starts along the latter.

    Parameters
    ----------
    curve : Curve
        A v = 1 frequency response.
    bifurcation : Bifurcation
        One of ``curve.bifurcations`` of kind "period-doubling".
    omega : (float, float), optional
        Range of the new branch (default: that of ``curve``).
    harmonics : int, optional
        H of the v = 2 branch (default 2 H of the curve).
    direction : float, optional
        +1 or -1: the side of the null vector to start on (default: +1, else -1). The
        two sides give the same orbit shifted by one forcing period.
    amplitude : float, optional
        Size of the first step along the period-doubled mode (default 1e-2 of the orbit).

    Returns
    -------
    Curve
        The v = 2 branch, from the bifurcation (its first point, listed as a
        "branch-point") to a bound of ``omega``.
    """
    from .continuation import Problem, _newton, _Settings, continue_branch
    from .errors import ConvergenceError, InputError
    from .harmonic import harmonic_system

    if bifurcation.kind != "period-doubling":
        raise InputError(f"branch switching onto v = 2 needs a period-doubling point, got a {bifurcation.kind}")
    if curve.parameter is not None or curve.subharmonic != 1:
        raise InputError("branch switching onto v = 2 starts from a v = 1 frequency response")
    H2 = harmonics or 2 * curve.harmonics
    system = harmonic_system(curve.model, H2, 2, method or curve.method)
    Q2, _ = embed_subharmonic(bifurcation.Q, curve.layout, 2)
    if H2 != 2 * curve.harmonics:
        Qfull = np.zeros(system.size)
        n = curve.layout.n_dof
        m = min(Q2.size, Qfull.size)
        Qfull[:m] = Q2[:m]
        Q2 = Qfull
        del n
    w0 = float(bifurcation.omega)
    R, J, Jw = system.residual_jacobian(Q2, w0)
    A = np.column_stack([np.asarray(J), np.asarray(Jw)])
    scale = np.concatenate([np.full(system.size, max(np.max(np.abs(Q2)), 1e-300)), [1.0]])
    _, sv, Vt = np.linalg.svd(A * scale)
    # the period-doubled mode lives in the odd harmonics of theta = w t / 2
    odd = np.zeros(system.size + 1, dtype=bool)
    for i in range(curve.layout.n_dof):
        for k in range(1, H2 + 1, 2):
            odd[system.layout.index(i, k, "c")] = odd[system.layout.index(i, k, "s")] = True
    cands = Vt[-2:]
    weights = [np.linalg.norm(v[odd]) for v in cands]
    phi = cands[int(np.argmax(weights))] * scale
    size = amplitude if amplitude is not None else 1e-2 * max(np.max(np.abs(Q2)), 1e-300)
    phi = phi / np.max(np.abs(phi[:-1]))
    lo, hi = (float(curve.omega.min()), float(curve.omega.max())) if omega is None else omega
    problem = Problem(system)
    settings = _Settings()
    y = None
    for sgn in ((direction,) if direction else (1.0, -1.0)):
        y0 = np.concatenate([Q2, [w0]]) + sgn * size * phi
        # correct at fixed w: the period-doubled branch leaves transversally to w
        out = _newton(problem, y0, y0, None, 0.0, scale, _Settings(tol=1e-10, max_newton=50), fixed_lam=y0[-1])
        if out is not None and np.linalg.norm(out[0][:-1][odd[:-1]]) >= 1e-3 * size:
            y, phi = out[0], sgn * phi
            break
    if y is None:
        raise ConvergenceError(f"no period-doubled branch found next to w = {w0:.6g} rad/s; try another amplitude")
    # trace away from the bifurcation only: the other side is the same orbit shifted by
    # one forcing period (theta -> theta + pi), not a new branch
    try:
        half = continue_branch(problem, (lo, hi), y[:-1], float(y[-1]), 1.0, curve.dof, max_points, stability,
                               first_tangent=phi)
    except ConvergenceError as exc:
        half = exc.partial
    from dataclasses import replace

    from .stability import floquet_multipliers

    mu0 = floquet_multipliers(system, Q2, w0, J_Q=np.asarray(J))[0] if stability else \
        np.full(2 * curve.layout.n_dof, np.nan + 0j)
    start = Bifurcation("branch-point", w0, _max_abs(system.layout, Q2, curve.dof), 0, Q2, w0, mu0)
    shift = [replace(x, index=x.index + 1) for x in half.bifurcations]
    return replace(half, Q=np.column_stack([Q2, half.Q]), omega=np.concatenate([[w0], half.omega]),
                   values=np.concatenate([[w0], half.values]),
                   stable=np.concatenate([half.stable[:1], half.stable]),  # mu0 is on the unit circle
                   multipliers=np.vstack([mu0[None, :], half.multipliers]),
                   bifurcations=[start] + shift, peaks=[replace(x, index=x.index + 1) for x in half.peaks])
