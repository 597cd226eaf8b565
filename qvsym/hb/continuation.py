"""Incremental harmonic balance with pseudo-arclength continuation.

The branch R(Q, lam) = 0 (lam = w for a frequency response, or a model parameter at fixed
w) is traced in scaled unknowns z = (Q / q_s, lam / lam_s): q_s is the size of Q at the
current point (so branches of 1e-6 m and of 0.1 m are traced alike) and lam_s the width
of the range. Each step:

1. tangent t: null vector of [dR/dQ, dR/dlam] (bordered by the previous tangent, which
   keeps its orientation);
2. predictor y_i + ds t;
3. IHBM Newton corrector on [R(y); t . (y - y_i) - ds] = 0 with the generated
   closed-form Jacobians (dR/dQ dQ + dR/dlam dlam = -R);
4. step size from the Newton iteration count (halved on failure; a ConvergenceError
   carrying the computed part of the curve when it falls below the minimum);
5. Floquet multipliers by Hill's method (qvsym.hb.stability) and the test functions of
   qvsym.hb.detection; a sign change is located exactly (Brent's method on the arclength,
   each trial point corrected onto the branch).

The branch starts from the linear solution at the lower bound (one Newton step from
Q = 0, then corrected) and stops exactly at the bounds.
"""

from __future__ import annotations

import logging
import math
import sys
from dataclasses import dataclass

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb import detection
from qvsym.hb.branch import (
    BranchPoint,
    ContinuationSettings,
    FixedParamsProblem,
    Problem,
    correct,
    scale_of,
    tangent,
)
from qvsym.hb.curve import Curve, Peak, max_abs
from qvsym.hb.stability import STABILITY_TOLERANCE, floquet_multipliers
from qvsym.hb.system import harmonic_system
from qvsym.model.catalog import load_model

__all__ = ["frc", "continue_parameter", "continue_branch", "solve_at", "point_at", "free_periodic",
           "warn_truncation", "TRUNCATION_WARNING"]


@dataclass(frozen=True, eq=False)
class _ForcingHomotopy:
    """G(Q, h) = R(Q, lam0) - (1 - h) R(0, lam0): Q = 0 at h = 0, the true problem at h = 1.

    For a model whose only Q-independent terms are the excitation this scales the forcing
    by h, so a branch in h leads from the trivial solution to a solution at lam0 even when
    Newton from the linear solution fails (a strongly nonlinear start)."""

    base: Problem
    lam0: float
    R0: np.ndarray

    @property
    def system(self):
        return self.base.system

    parameter = "forcing homotopy"

    def omega_params(self, h):
        return self.base.omega_params(self.lam0)

    def evaluate(self, Q, h):
        R, J, _ = self.base.evaluate(Q, self.lam0)
        return R - (1.0 - h) * self.R0, J, self.R0


def _solve_start(problem, Q, lam, settings, q_floor):
    """Newton at fixed lam from Q (the linear solution when Q is None)."""
    N = problem.system.size
    linear = Q is None
    if Q is None:
        R, J, _ = problem.evaluate(np.zeros(N), lam)
        try:
            Q = np.linalg.solve(J, -R)
        except np.linalg.LinAlgError:
            raise InputError(f"the linearized system is singular at the start value {lam:g}; "
                             "start the range slightly off the resonance") from None
    Q = np.asarray(Q, dtype=float)
    if Q.shape != (N,):
        raise InputError(f"start must have shape ({N},) (the harmonic coefficients), got {Q.shape}")
    y0 = np.concatenate([Q, [lam]])
    scale = scale_of(Q, 1.0, q_floor)
    out = correct(problem, y0, y0, None, 0.0, scale, ContinuationSettings(tol=settings.tol, max_newton=50), fixed_lam=lam)
    if out is None and linear and not isinstance(problem, _ForcingHomotopy):
        out = _homotopy_start(problem, lam)
    if out is None:
        raise ConvergenceError(f"no periodic solution found at the start value {lam:g}: Newton from the "
                               "linear solution did not converge; give start= or another lower bound")
    return out


def _homotopy_start(problem, lam):
    """Solution at lam by continuation in the forcing from 1e-4 of it (None on failure)."""
    N = problem.system.size
    R0 = problem.evaluate(np.zeros(N), lam)[0]
    homotopy = _ForcingHomotopy(problem, lam, R0)
    try:
        c = continue_branch(homotopy, (0.0, 1.0), None, 1e-4, 1.0, 0, 2000, False, locate=False, max_step=0.1)
    except ConvergenceError:
        return None
    if not abs(c.values[-1] - 1.0) < 1e-12:
        return None
    y0 = np.concatenate([c.Q[:, -1], [lam]])
    return correct(problem, y0, y0, None, 0.0, scale_of(y0[:N], 1.0, 1e-300), ContinuationSettings(max_newton=20),
                   fixed_lam=lam)


def continue_branch(problem, lam_range, start=None, start_lam=None, direction=1.0, dof=0,
                    max_points=5000, stability=True, progress=False, checkpoint=None,
                    max_step=None, first_tangent=None, locate=True):
    """Trace the branch of ``problem`` over lam in ``lam_range`` (lo, hi).

    Parameters
    ----------
    problem : Problem
    lam_range : (float, float)
        Bounds of the continuation variable; the branch stops exactly at them.
    start : ndarray (N,), optional
        Initial guess of Q at ``start_lam`` (default: the linear solution at the bound).
    start_lam : float, optional
        Value of lam where the branch starts (default: lo for direction > 0, else hi).
    direction : float
        +1 to start towards larger lam, -1 towards smaller.
    first_tangent : ndarray (N + 1,), optional
        Unscaled initial direction (Q, lam) (branch switching); overrides ``direction``.

    Returns
    -------
    Curve
    """
    system = problem.system
    lo, hi = float(lam_range[0]), float(lam_range[1])
    settings = ContinuationSettings()
    lam_scale = hi - lo
    if max_step is not None:
        settings.ds_max = float(max_step)
    if start_lam is None:
        start_lam = lo if direction > 0 else hi
    N = system.size
    q_floor = 1e-300

    y, R, J, Jl, it = _solve_start(problem, start, float(start_lam), settings, q_floor)
    total_newton = it
    scale = scale_of(y[:N], lam_scale, q_floor)
    q_floor = 1e-8 * scale[0]  # relative steps, but never below 1e-8 of the starting size
    if first_tangent is not None:
        border = np.asarray(first_tangent, dtype=float) / scale
    else:
        border = np.zeros(N + 1)
        border[-1] = math.copysign(1.0, direction)
    t = tangent(J, Jl, scale, border / np.linalg.norm(border))
    points = [BranchPoint(y[:N].copy(), y[-1], J, Jl, t, scale, it, 0.0)]
    ds = settings.ds0
    status = "complete"
    failure = None
    omega_of = problem.omega_params

    fallbacks = [0]

    def finish_point(p):
        if stability:
            w, par = omega_of(p.lam)
            p.mu, how = floquet_multipliers(system, p.Q, w, par, J_Q=p.J)
            fallbacks[0] += how != "hill"
        p.tests = detection.test_functions(p, problem, dof)

    finish_point(points[0])
    last_progress = -1
    while True:
        if len(points) >= max_points:
            status = f"stopped after max_points = {max_points} points at {_name(problem)} = {points[-1].lam:.6g}"
            break
        cur = points[-1]
        y_cur = np.concatenate([cur.Q, [cur.lam]])
        accepted = None
        while ds >= settings.ds_min:
            pred = y_cur + ds * cur.t * cur.scale
            out = correct(problem, pred, y_cur, cur.t, ds, cur.scale, settings)
            if out is not None:
                y_new, R, J, Jl, it = out
                total_newton += it
                scale_new = scale_of(y_new[:N], lam_scale, q_floor)
                border = cur.t * cur.scale / scale_new
                try:
                    t_new = tangent(J, Jl, scale_new, border / np.linalg.norm(border))
                except np.linalg.LinAlgError:
                    t_new = None
                if t_new is not None:
                    t_old = cur.t * cur.scale / scale_new
                    cosang = t_old @ t_new / np.linalg.norm(t_old)
                    if cosang >= settings.min_cos:
                        accepted = BranchPoint(y_new[:N], y_new[-1], J, Jl, t_new, scale_new, it, ds)
                        break
            else:
                total_newton += settings.max_newton
            ds *= 0.5
        if accepted is None:
            size, size0 = max_abs(system.layout, cur.Q, dof), max_abs(system.layout, points[0].Q, dof)
            why = "the branch may end or turn sharply here"
            if size > 1e4 * size0:
                why = (f"the amplitude grew {size / size0:.3g} times along the branch: an undamped resonance "
                       "or a branch without bound (check the damping of every mode)")
            failure = (f"Newton did not converge after step reduction at {_name(problem)} = {cur.lam:.6g} "
                       f"(max |{system.layout.coordinates[system.layout.dof(dof)]}| = {size:.4g}); {why}")
            break
        new = accepted
        leaving = new.lam > hi or new.lam < lo
        if leaving:
            bound = hi if new.lam > hi else lo
            f = (bound - cur.lam) / (new.lam - cur.lam)
            guess = np.concatenate([cur.Q + f * (new.Q - cur.Q), [bound]])
            out = correct(problem, guess, guess, None, 0.0, new.scale, settings, fixed_lam=bound)
            if out is None:
                status = f"complete (the last point is {_name(problem)} = {cur.lam:.6g}, not exactly the bound)"
                break
            y_end, R, J, Jl, it = out
            total_newton += it
            scale_end = scale_of(y_end[:N], lam_scale, q_floor)
            border = cur.t * cur.scale / scale_end
            t_end = tangent(J, Jl, scale_end, border / np.linalg.norm(border))
            ds_end = cur.t @ ((y_end - y_cur) / cur.scale)
            new = BranchPoint(y_end[:N], bound, J, Jl, t_end, scale_end, it, ds_end)
        finish_point(new)
        points.append(new)
        if ds < settings.ds_max:
            if new.newton <= settings.target_newton - 1:
                ds = min(ds * 1.6, settings.ds_max)
            elif new.newton == settings.target_newton:
                ds = min(ds * 1.2, settings.ds_max)
        if new.newton >= settings.target_newton + 3:
            ds *= 0.5
        if progress:
            pct = int(100 * (new.lam - lo) / (hi - lo))
            if pct // 5 != last_progress:
                last_progress = pct // 5
                print(f"\r{_name(problem)} = {new.lam:.5g} ({len(points)} points)", end="", file=sys.stderr)
        if checkpoint is not None and len(points) % 200 == 0:
            _build(problem, points, [], "running", dof, total_newton, fallbacks[0]).save(checkpoint)
        if leaving:
            break
    if progress:
        print(file=sys.stderr)
    found = detection.locate_all(problem, points, dof, settings) if locate else []
    curve = _build(problem, points, found, status if failure is None else failure, dof, total_newton, fallbacks[0])
    if checkpoint is not None:
        curve.save(checkpoint)
    if failure is not None:
        raise ConvergenceError(failure, partial=curve)
    return curve


def _name(problem):
    return "w" if problem.parameter is None else problem.parameter


def _build(problem, points, bifurcations, status, dof, newton, fallbacks=0):
    system = problem.system
    n = system.layout.n_dof
    lam = np.array([p.lam for p in points])
    Q = np.array([p.Q for p in points]).T
    if problem.parameter is None:
        omega = lam.copy()
    else:
        omega = np.full(lam.shape, float(problem.omega_params(lam[0])[0]))
    mu = np.array([p.mu if p.mu is not None else np.full(2 * n, np.nan + 0j) for p in points])
    stable = np.array([bool(np.all(np.abs(m) <= 1 + STABILITY_TOLERANCE)) if p.mu is not None else False
                       for m, p in zip(mu, points)])
    bifs = [b for b in bifurcations if not isinstance(b, Peak)]
    peaks = [b for b in bifurcations if isinstance(b, Peak)]
    return Curve(system.model, system.harmonics, system.subharmonic, omega, problem.parameter, lam, Q, stable,
                 mu, bifs, system.layout, status, system.method, system.layout.dof(dof), int(newton), peaks,
                 int(fallbacks))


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
    problem = Problem(system) if params is None else FixedParamsProblem(system, np.asarray(params, dtype=float))
    Q = np.asarray(Q, dtype=float)
    y0 = np.concatenate([Q, [float(omega)]])
    out = correct(problem, y0, y0, None, 0.0, scale_of(Q, 1.0, 1e-300),
                  ContinuationSettings(tol=tol, max_newton=max_iterations), fixed_lam=float(omega))
    if out is None:
        raise ConvergenceError(f"Newton did not converge at w = {float(omega):g} rad/s from the given guess")
    return out[0][:-1]


def free_periodic(model, amplitude, omega, harmonics=5, dof=0, method="closed-form", tol=1e-13,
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


def frc(model, omega=(0.2, 6.0), harmonics=5, subharmonic=1, method="closed-form", dof=0, start=None,
        max_points=5000, stability=True, progress=False, checkpoint=None, max_step=None, direction=1.0,
        samples=None):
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
    method : {"closed-form", "aft"}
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
        AFT phases per period (method "aft"). Non-smooth terms (Max, abs, Piecewise) need
        many (1024 and more): with too few the residual is piecewise smooth and the branch
        zigzags, which shows as a cluster of spurious folds.

    Returns
    -------
    Curve

    Raises
    ------
    InputError
        Bad range, H < 1, or a model without forcing.
    ConvergenceError
        Newton failed after step reduction; ``partial`` holds the computed part.
    """
    lo, hi = _check_range(omega, "omega range")
    system = harmonic_system(model, harmonics, subharmonic, method, samples)
    _check_options(system, dof, max_points)
    _check_forced(system, (lo, 0.5 * (lo + hi), hi))
    start_lam = None
    if isinstance(start, tuple) and len(start) == 2 and np.ndim(start[1]) == 0:
        start, start_lam = start[0], float(start[1])
        if not lo <= start_lam <= hi:
            raise InputError(f"start frequency {start_lam:g} is outside the omega range ({lo:g}, {hi:g})")
    curve = continue_branch(Problem(system), (lo, hi), start, start_lam, direction, dof, max_points,
                            stability, progress, checkpoint, max_step)
    warn_truncation(curve)
    return curve


#: Warn when the neglected harmonics are estimated above this share of the response.
TRUNCATION_WARNING = 1e-2


def warn_truncation(curve):
    """Log a warning (and return its text) when H is too small for the response."""
    ratio = curve.truncation()
    if ratio <= TRUNCATION_WARNING:
        return None
    text = (f"H = {curve.harmonics} may be too small: the harmonics above H are estimated at up to {ratio:.1e} of the "
            f"response on this curve; raise the harmonics (for example to {2 * curve.harmonics + 1})")
    logging.getLogger("qvsym").warning("qvsym: %s", text)
    return text


def continue_parameter(model, name, values, omega, harmonics=5, subharmonic=1, method="closed-form", dof=0,
                       start=None, max_points=5000, stability=True, progress=False, checkpoint=None,
                       max_step=None, direction=1.0, samples=None):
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
    return continue_branch(problem, (lo, hi), start, start_lam, direction, dof, max_points, stability,
                           progress, checkpoint, max_step)
