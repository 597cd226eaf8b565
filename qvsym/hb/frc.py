"""The front doors of harmonic-balance continuation: frequency responses (:func:`frc`), families
of them (:func:`frc_many`), responses against a model parameter (:func:`continue_parameter`),
single solutions (:func:`solve_at`, :func:`point_at`, :func:`free_periodic`) and the warning
when the harmonics are too few (:func:`warn_truncation`).

Each checks its input (one clear :class:`~qvsym.errors.InputError` per problem), builds the
harmonic system and the :class:`~qvsym.hb.branch.Problem`, and hands it to
:func:`qvsym.hb.continuation.continue_branch`.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb.aft import truncation_ratio
from qvsym.hb.branch import ContinuationSettings, FixedParamsProblem, Problem, correct, scale_of
from qvsym.hb.continuation import continue_branch, continue_branches, finish_branch, trace_branch
from qvsym.hb.curve import Bifurcation
from qvsym.hb.system import harmonic_system
from qvsym.hb.undamped import undamped_note
from qvsym.model.catalog import load_model
from qvsym.results import FAILED

__all__ = ["frc", "frc_many", "continue_parameter", "solve_at", "point_at", "free_periodic", "warn_truncation",
           "truncation_of", "TRUNCATION_WARNING", "FAMILY_GROUP"]


def _check_range(rng, what, positive=True):
    try:
        lo, hi = (float(v) for v in rng)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a pair (lo, hi) of numbers, got {rng!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{what} ({lo:g}, {hi:g}) must be finite")
    if hi <= lo:
        raise InputError(f"{what} ({lo:g}, {hi:g}) is empty or inverted: the upper bound must exceed the lower")
    if positive and lo <= 0:
        raise InputError(f"{what} ({lo:g}, {hi:g}) must be positive (rad/s)")
    return lo, hi


def _check_forced(system, omegas, params=None):
    """Refuse a model with no periodic excitation (R(0, w) has no harmonic k >= 1)."""
    Q0 = np.zeros(system.size)
    n = system.layout.n_dof
    for w in omegas:
        R = np.asarray(system.residual(Q0, w, params), dtype=float)
        if np.any(R[n:] != 0.0):
            return
    raise InputError(f"model {system.model.name!r} has no forcing periodic in w t: its response is static (q = 0 "
                     "or a constant); add a force periodic in w t (or set the exciter amplitude nonzero)")


def _check_options(system, dof, max_points):
    system.layout.dof(dof)  # InputError naming the coordinates
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 2:
        raise InputError(f"max_points must be an integer of at least 2, got {max_points!r}")


def solve_at(system, Q, omega, params=None, tol=1e-12, max_iterations=50):
    """Newton at fixed ``omega`` (rad/s) from the guess ``Q`` (N,); returns the converged Q.

    Raises ConvergenceError when Newton does not converge."""
    problem = Problem(system) if params is None else FixedParamsProblem(system, params=np.asarray(params, dtype=float))
    Q = np.asarray(Q, dtype=float)
    y0 = np.concatenate([Q, [float(omega)]])
    out = correct(problem, y0, y0, None, 0.0, scale_of(Q, 1.0, 1e-300),
                  ContinuationSettings(tol=tol, max_newton=max_iterations), fixed_lam=float(omega))
    if out is None:
        raise ConvergenceError(f"Newton did not converge at w = {float(omega):g} rad/s from the given guess")
    return out[0][:-1]


def free_periodic(model, amplitude, omega, harmonics=5, dof=0, method="auto", tol=1e-13,
                  max_iterations=50):
    """A free (unforced, undamped) periodic orbit of given amplitude by harmonic balance.

    Solves R(Q, w) = 0 for Q and the unknown frequency w, with the phase fixed by
    Qs1_dof = 0 and the amplitude by q_dof(t = 0) = ``amplitude`` (Gauss-Newton on the
    N + 2 equations; the autonomous Jacobian has the phase in its null space).

    Parameters
    ----------
    model : Model or str
        A conservative model without forcing (e.g. duffing with c = F = 0).
    amplitude : float
        q_dof(0), units of the coordinate.
    omega : float
        Initial guess of the frequency (rad/s).

    Returns
    -------
    omega : float
        Frequency of the orbit (rad/s); the period is 2 pi / omega.
    Q : ndarray, shape (N,)
    """
    system = harmonic_system(model, harmonics, 1, method)
    layout = system.layout
    i = layout.dof(dof)
    N = system.size
    Q = np.zeros(N)
    Q[layout.index(i, 1, "c")] = float(amplitude)
    w = float(omega)
    at0 = np.zeros(N)
    at0[layout.index(i, 0)] = 1.0
    for k in range(1, harmonics + 1):
        at0[layout.index(i, k, "c")] = 1.0
    js = layout.index(i, 1, "s")
    for _ in range(max_iterations):
        R, J, Jw = (np.asarray(a, dtype=float) for a in system.residual_jacobian(Q, w))
        g = np.concatenate([R, [Q[js], at0 @ Q - amplitude]])
        A = np.zeros((N + 2, N + 1))
        A[:N, :N], A[:N, N] = J, Jw
        A[N, js] = 1.0
        A[N + 1, :N] = at0
        dy = np.linalg.lstsq(A, -g, rcond=None)[0]
        Q, w = Q + dy[:N], w + dy[N]
        if np.max(np.abs(dy[:N])) <= tol * abs(amplitude) and abs(dy[N]) <= tol * abs(w):
            return w, Q
    raise ConvergenceError(f"no free periodic orbit of amplitude {amplitude:g} found near w = {omega:g} rad/s")


def point_at(curve, omega, stable=None, which=0):
    """The exact solution of a frequency-response ``curve`` at ``omega`` (rad/s): the
    ``which``-th crossing of omega along the curve (among stable or unstable points only
    when ``stable`` is given), corrected by Newton. Returns Q (N,)."""
    w = np.asarray(curve.omega)
    hits = []
    for i in range(len(w) - 1):
        if (w[i] - omega) * (w[i + 1] - omega) <= 0 and w[i] != w[i + 1]:
            if stable is None or (curve.stable[i] == stable and curve.stable[i + 1] == stable):
                hits.append(i)
    if len(hits) <= which:
        raise InputError(f"the curve does not cross w = {omega:g} rad/s {which + 1} time(s) "
                         f"{'' if stable is None else ('on a stable part' if stable else 'on an unstable part')}")
    i = hits[which]
    f = (omega - w[i]) / (w[i + 1] - w[i])
    guess = curve.Q[:, i] + f * (curve.Q[:, i + 1] - curve.Q[:, i])
    system = harmonic_system(curve.model, curve.harmonics, curve.subharmonic, curve.method)
    return solve_at(system, guess, omega)


def frc(model, omega=(0.2, 6.0), harmonics=5, subharmonic=1, method="auto", dof=0, start=None,
        max_points=5000, stability=True, progress=False, checkpoint=None, max_step=None, direction=1.0,
        samples=None, *, engine="auto", max_amplitude=None):
    """Amplitude-frequency response curve by IHBM pseudo-arclength continuation in w.

    Parameters
    ----------
    model : Model or str
        A model or a preset name / .toml path.
    omega : (float, float)
        Frequency range (lo, hi), rad/s, lo > 0. The branch starts from the linear solution
        at lo (at hi when ``direction`` < 0) and stops exactly at the bounds.
    harmonics : int
        H, number of harmonics (>= 1).
    subharmonic : int
        v, the ansatz period is v times the forcing period.
    method : {"auto", "closed-form", "piecewise", "aft"}
        "auto" (default): the exact closed form for a polynomial force, the exact piecewise
        projection for one switched by Max, Min, Heaviside, Abs, sign of polynomials (stops,
        clearances, lift-off), AFT otherwise; the curve's ``method`` says which.
    dof : int or str
        DOF whose amplitude is reported for bifurcations and used for the peaks.
    start : ndarray (N,) or (ndarray, float), optional
        Initial guess of Q at the starting bound, or a pair (Q, omega) to start anywhere.
    max_points : int
    stability : bool
        Compute Floquet multipliers (Hill's method) and stable flags.
    progress : bool
        Print the progress on stderr.
    checkpoint : str, optional
        Path (.npz/.json) where the curve is saved as it grows and at the end.
    max_step : float, optional
        Largest arclength step in scaled unknowns (default 0.05).
    direction : float
        +1: start at the lower bound and go up; -1: start at the upper bound and go down.
    samples : int, optional
        AFT phases per period (method "aft"). With AFT, non-smooth terms (Max, abs,
        Piecewise) need many (1024 and more): with too few the residual is piecewise smooth
        and the branch zigzags, which shows as a cluster of spurious folds; "auto" projects
        the switched ones exactly instead.
    engine : {"auto", "compiled", "python"}
        The continuation core (see :class:`TraceOptions`); "auto" runs the compiled one
        whenever the closed form compiled.
    max_amplitude : float, optional
        Largest max |q| of any coordinate (its units) the branch may reach; a branch past it
        runs away and is stopped. Default: :data:`~qvsym.hb.trace.RUNAWAY_GROWTH` times both
        its size at the start and the size of the model linearised at rest at that frequency.

    Returns
    -------
    Curve

    Raises
    ------
    InputError
        Bad range, H < 1, or a model without forcing.
    ConvergenceError
        Newton failed after step reduction, or the branch ran away past ``max_amplitude``;
        ``partial`` holds the computed part.
    """
    lo, hi = _check_range(omega, "omega range")
    system = harmonic_system(model, harmonics, subharmonic, method, samples)
    _check_options(system, dof, max_points)
    _check_forced(system, (lo, 0.5 * (lo + hi), hi))
    undamped = undamped_note(system, (lo, hi))   # named before solving: the branch may run away there
    start_lam = None
    if isinstance(start, tuple) and len(start) == 2 and np.ndim(start[1]) == 0:
        start, start_lam = start[0], float(start[1])
        if not lo <= start_lam <= hi:
            raise InputError(f"start frequency {start_lam:g} is outside the omega range ({lo:g}, {hi:g})")
    trace, found, notes = trace_branch(Problem(system), (lo, hi), start=start, start_lam=start_lam,
                                       direction=direction, dof=dof, max_points=max_points, stability=stability,
                                       progress=progress, checkpoint=checkpoint, max_step=max_step, engine=engine,
                                       max_amplitude=max_amplitude)
    ratio = None
    if trace.status != FAILED:   # a failed trace raises below with its partial curve, estimated by Curve itself
        found, ratio = _truncation_everywhere(trace, found)
    curve = finish_branch(trace, found, notes)
    warn_truncation(curve, ratio)
    return curve if undamped is None else replace(curve, message=f"{curve.message}; {undamped}")


def _truncation_everywhere(trace, found):
    """The truncation estimate at every point of a frequency trace and at its located
    bifurcations in one call of :func:`~qvsym.hb.aft.truncation_ratio`: ``found`` with each
    Bifurcation's ``truncation`` filled in as :class:`~qvsym.hb.curve.Curve` does it (the
    largest at the point and at the curve points on either side), and the curve's
    :func:`truncation_of` (for :func:`warn_truncation`)."""
    from qvsym.codegen.loader import time_domain

    system, points = trace.problem.system, trace.points
    M = len(points)
    if M == 0:
        return found, 0.0
    bifurcations = [b for b in found if isinstance(b, Bifurcation) and b.truncation is None]
    Q = np.column_stack([p.Q for p in points] + [np.asarray(b.Q, dtype=float) for b in bifurcations])
    omega = np.array([p.lam for p in points] + [b.omega for b in bifurcations], dtype=float)
    params = np.repeat(np.asarray(system.model.parameter_vector(), dtype=float)[:, None], Q.shape[1], axis=1)
    est = truncation_ratio(time_domain(system.model), system.layout, Q, omega, params, per_point=True)
    on_curve = est[:M][~np.isnan(est[:M])]
    ratio = float(np.max(on_curve)) if on_curve.size else 0.0
    known = np.where(np.isnan(est), 0.0, est)
    assessed = {}
    for j, b in enumerate(bifurcations):
        near = [min(max(b.index, 0), M - 1), min(max(b.index + 1, 0), M - 1)]
        assessed[id(b)] = float(max(known[M + j], known[near[0]], known[near[1]]))
    return [replace(b, truncation=assessed[id(b)]) if id(b) in assessed else b for b in found], ratio


#: Warn when the neglected harmonics are estimated above this share of the response.
TRUNCATION_WARNING = 1e-2


def truncation_of(curve):
    """:meth:`Curve.truncation` of ``curve`` computed from Fourier coefficients along the
    orbits (:func:`qvsym.hb.aft.truncation_ratio`; same value, a fraction of the cost)."""
    from qvsym.codegen.loader import time_domain

    params = np.repeat(np.asarray(curve.model.parameter_vector(), dtype=float)[:, None], len(curve), axis=1)
    if curve.parameter is not None:
        params[list(curve.model.parameter_names).index(curve.parameter)] = curve.values
    omega = np.asarray(curve.omega, dtype=float)
    return truncation_ratio(time_domain(curve.model), curve.layout, curve.Q, omega, params)


def warn_truncation(curve, ratio=None):
    """Log a warning (and return its text) when H is too small for the response
    (``ratio``: the :func:`truncation_of` the curve if already computed)."""
    ratio = truncation_of(curve) if ratio is None else ratio
    if ratio <= TRUNCATION_WARNING:
        return None
    text = (f"H = {curve.harmonics} may be too small: the harmonics above H are estimated at up to {ratio:.1e} of the "
            f"response on this curve; raise the harmonics (for example to {2 * curve.harmonics + 1})")
    logging.getLogger(__name__).warning("qvsym: %s", text)
    return text


def frc_many(models, omega=(0.2, 6.0), harmonics=5, subharmonic=1, method="auto", dof=0, start=None,
             max_points=5000, stability=True, progress=False, max_step=None, direction=1.0, samples=None, *,
             engine="auto", max_amplitude=None):
    """:func:`frc` for several models that differ only in parameter values (a family), traced
    together, :data:`FAMILY_GROUP` members at a time: one generated module, the branches of a
    batch advanced in the same compiled calls, each with its own step control, the
    multipliers and the truncation estimate of their points in batched calls. Each curve
    equals what :func:`frc` gives for its model alone.

    Parameters
    ----------
    models : sequence of Model
        The members; they must share the equations (``Model.with_params`` of one model).
    omega, harmonics, ... : see :func:`frc` (applied to every member).

    Returns
    -------
    list of Curve or ConvergenceError
        Per member: its curve, or the error of a member whose corrector failed (with the
        traced part in ``partial``).
    """
    lo, hi = _check_range(omega, "omega range")
    models = [load_model(m) for m in models]
    if not models:
        raise InputError("give at least one model")
    if len({m.fingerprint for m in models}) != 1:
        raise InputError("the members of a family must share their equations (use Model.with_params of one model)")
    base = harmonic_system(models[0], harmonics, subharmonic, method, samples)
    _check_options(base, dof, max_points)
    systems = [replace(base, model=m, params=np.array(m.parameter_vector(), dtype=float)) for m in models]
    for system in systems:
        _check_forced(system, (lo, 0.5 * (lo + hi), hi))
    start_lam = None
    if isinstance(start, tuple) and len(start) == 2 and np.ndim(start[1]) == 0:
        start, start_lam = start[0], float(start[1])
    results = []
    for a in range(0, len(systems), FAMILY_GROUP):
        group = continue_branches([Problem(s) for s in systems[a:a + FAMILY_GROUP]], (lo, hi), start=start,
                                  start_lam=start_lam, direction=direction, dof=dof, max_points=max_points,
                                  stability=stability, progress=progress, max_step=max_step, engine=engine,
                                  max_amplitude=max_amplitude)
        curves = [r.partial if isinstance(r, ConvergenceError) else r for r in group]
        for curve, ratio, r in zip(curves, _truncations(curves), group):
            if not isinstance(r, ConvergenceError):
                warn_truncation(curve, ratio)
        results += group
    return results


#: members of a family traced in one batch by :func:`frc_many`; larger batches are slower per
#: point (their stacked arrays, Hill matrices and truncation samples, outgrow the CPU caches:
#: 64 members at once took 5.6 s, four batches of 16 4.7 s, on the quarter vehicle at H = 7)
FAMILY_GROUP = 16


def _truncations(curves):
    """:func:`truncation_of` of several curves of one model in one batched computation."""
    from qvsym.codegen.loader import time_domain

    if not curves:
        return []
    first = curves[0]
    Q = np.concatenate([c.Q for c in curves], axis=1)
    omega = np.concatenate([np.asarray(c.omega, dtype=float) for c in curves])
    params = np.concatenate([np.repeat(np.asarray(c.model.parameter_vector(), dtype=float)[:, None], len(c), axis=1)
                             for c in curves], axis=1)
    per = truncation_ratio(time_domain(first.model), first.layout, Q, omega, params, per_point=True)
    out, a = [], 0
    for c in curves:
        chunk = per[a:a + len(c)]
        a += len(c)
        finite = chunk[~np.isnan(chunk)]
        out.append(float(np.max(finite)) if finite.size else 0.0)
    return out


def continue_parameter(model, name, values, omega, harmonics=5, subharmonic=1, method="auto", dof=0,
                       start=None, max_points=5000, stability=True, progress=False, checkpoint=None,
                       max_step=None, direction=1.0, samples=None, *, engine="auto", max_amplitude=None):
    """Amplitude versus the model parameter ``name`` over ``values`` = (lo, hi), at fixed
    excitation frequency ``omega`` (rad/s); see :func:`frc` for the other arguments.
    The curve's ``values`` hold the parameter, its ``omega`` the fixed frequency."""
    model = load_model(model)
    if name not in model.parameter_names:
        raise InputError(f"unknown parameter {name!r}; the parameters of {model.name} are "
                         f"{', '.join(model.parameter_names)}")
    lo, hi = _check_range(values, f"range of {name}", positive=False)
    try:
        omega = float(omega)
    except (TypeError, ValueError):
        raise InputError(f"omega must be a number (rad/s), got {omega!r}") from None
    if not (math.isfinite(omega) and omega > 0):
        raise InputError(f"omega = {omega!r} must be a positive frequency (rad/s)")
    system = harmonic_system(model, harmonics, subharmonic, method, samples)
    _check_options(system, dof, max_points)
    problem = Problem(system, name, omega)
    _check_forced(system, (omega,), problem.omega_params(lo if direction > 0 else hi)[1])
    start_lam = None
    if isinstance(start, tuple) and len(start) == 2 and np.ndim(start[1]) == 0:
        start, start_lam = start[0], float(start[1])
    return continue_branch(problem, (lo, hi), start=start, start_lam=start_lam, direction=direction, dof=dof,
                           max_points=max_points, stability=stability, progress=progress, checkpoint=checkpoint,
                           max_step=max_step, engine=engine, max_amplitude=max_amplitude)
