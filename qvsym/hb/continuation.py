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
from dataclasses import dataclass, field, replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb import detection
from qvsym.hb.aft import truncation_ratio
from qvsym.hb.branch import (
    BranchPoint,
    ContinuationSettings,
    FixedParamsProblem,
    Problem,
    correct,
    keeps_direction,
    scale_of,
    tangent,
)
from qvsym.hb.curve import Curve, Peak, max_abs
from qvsym.hb.stability import STABILITY_TOLERANCE, floquet_multipliers, floquet_multipliers_batch
from qvsym.hb.system import harmonic_system
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, STOPPED

__all__ = ["frc", "frc_many", "continue_parameter", "continue_branch", "continue_branches", "TraceOptions", "solve_at",
           "point_at", "free_periodic", "warn_truncation", "truncation_of", "TRUNCATION_WARNING"]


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
        c = continue_branch(homotopy, (0.0, 1.0), start_lam=1e-4, max_points=2000, stability=False, locate=False,
                            max_step=0.1)
    except ConvergenceError:
        return None
    if not abs(c.values[-1] - 1.0) < 1e-12:
        return None
    y0 = np.concatenate([c.Q[:, -1], [lam]])
    return correct(problem, y0, y0, None, 0.0, scale_of(y0[:N], 1.0, 1e-300), ContinuationSettings(max_newton=20),
                   fixed_lam=lam)


@dataclass(frozen=True)
class TraceOptions:
    """What to trace and what to compute along a branch (all keyword arguments of
    :func:`continue_branch`).

    Attributes
    ----------
    start : ndarray (N,), optional
        Initial guess of Q at ``start_lam`` (default: the linear solution at the bound).
    start_lam : float, optional
        Value of lam where the branch starts (default: lo for direction > 0, else hi).
    direction : float
        +1 to start towards larger lam, -1 towards smaller.
    dof : int or str
        DOF whose amplitude is used for peaks and reported sizes.
    max_points : int
        Largest number of points; the branch stops there with status STOPPED.
    stability : bool
        Floquet multipliers (Hill's method) at every point.
    progress : bool
        A progress bar (tqdm) on stderr.
    checkpoint : str, optional
        Path where the curve is saved every 200 points and at the end.
    max_step : float, optional
        Largest arclength step in scaled unknowns (default ``ContinuationSettings.ds_max``).
    first_tangent : ndarray (N + 1,), optional
        Unscaled initial direction (Q, lam) (branch switching); overrides ``direction``.
    locate : bool
        Locate bifurcations and peaks exactly after tracing.
    engine : {"auto", "compiled", "python"}
        "compiled": the compiled core (:mod:`qvsym.hb.kernel`) for the standard problems
        (frequency or parameter continuation of a closed-form system), multipliers of all
        points in one stacked eigenvalue call; "python": the reference loop of this module,
        for any :class:`~qvsym.hb.branch.Problem`; "auto" (default) picks the compiled core
        where it applies. Both give the same points (to round-off), bifurcations and peaks.
    """

    start: np.ndarray | None = None
    start_lam: float | None = None
    direction: float = 1.0
    dof: int = 0
    max_points: int = 5000
    stability: bool = True
    progress: bool = False
    checkpoint: str | None = None
    max_step: float | None = None
    first_tangent: np.ndarray | None = None
    locate: bool = True
    engine: str = "auto"


#: the curve is saved to the checkpoint every this many points
CHECKPOINT_EVERY = 200


@dataclass
class _Trace:
    """The state of one trace: its points, counters and the way it ended."""

    problem: Problem
    lo: float
    hi: float
    options: TraceOptions
    settings: ContinuationSettings
    points: list = field(default_factory=list)
    newton: int = 0
    fallbacks: int = 0
    q_floor: float = 1e-300
    status: int = COMPLETE
    message: str = "complete"

    @property
    def lam_scale(self):
        return self.hi - self.lo

    def finish(self, p):
        """Multipliers and test functions of a new point."""
        if self.options.stability:
            w, par = self.problem.omega_params(p.lam)
            p.mu, how = floquet_multipliers(self.problem.system, p.Q, w, par, J_Q=p.J)
            self.fallbacks += how != "hill"
        p.tests = detection.test_functions(p, self.problem, self.options.dof)

    def point(self, y, J, Jl, border, newton, ds, lam=None):
        """A BranchPoint at y = (Q, lam) with its tangent oriented along ``border`` (unscaled)."""
        N = self.problem.system.size
        scale = scale_of(y[:N], self.lam_scale, self.q_floor)
        b = border / scale
        t = tangent(J, Jl, scale, b / np.linalg.norm(b))
        return BranchPoint(y[:N].copy() if lam is None else y[:N], y[-1] if lam is None else lam, J, Jl, t, scale,
                           newton, ds)


def continue_branch(problem, lam_range, **options):
    """Trace the branch of ``problem`` over lam in ``lam_range`` (lo, hi).

    Pseudo-arclength continuation: predictor along the tangent, Newton corrector on the
    hyperplane normal to it, step size from the Newton iteration count; the branch stops
    exactly at the bounds. Keyword arguments are the fields of :class:`TraceOptions`.
    ``problem`` may be any :class:`~qvsym.hb.branch.Problem` (anything with ``system``,
    ``parameter``, ``omega_params(lam)`` and ``evaluate(Q, lam) -> (R, J_Q, dR/dlam)``);
    the standard frequency and parameter problems run on the compiled core.

    Returns
    -------
    Curve
        ``status`` COMPLETE, or STOPPED at ``max_points``.

    Raises
    ------
    ConvergenceError
        The corrector failed after step reduction; ``partial`` holds the traced part.
    """
    opts = TraceOptions(**options)
    settings = ContinuationSettings()
    if opts.max_step is not None:
        settings.ds_max = float(opts.max_step)
    trace = _Trace(problem, float(lam_range[0]), float(lam_range[1]), opts, settings)
    lane = _compiled_lane(problem, opts.engine)
    _start(trace, finish=lane is None)
    with _progress_bar(trace) as bar:
        if lane is None:
            _trace_python(trace, bar)
        else:
            _trace_compiled(trace, lane, bar)
    point_at = None if lane is None else lane.point_at(settings)
    found = detection.locate_all(problem, trace.points, opts.dof, settings, point_at) if opts.locate else []
    curve = _build(trace, found)
    if opts.checkpoint is not None:
        curve.save(opts.checkpoint)
    if trace.status == FAILED:
        raise ConvergenceError(trace.message, partial=curve)
    return curve


def _trace_python(trace, bar):
    """The reference loop: one step at a time, multipliers and test functions per point."""
    opts, settings = trace.options, trace.settings
    ds = _first_step(settings)
    while True:
        if len(trace.points) >= opts.max_points:
            _stopped(trace)
            break
        new, ds = _advance(trace, ds)
        if new is None:
            break
        leaving = new.lam > trace.hi or new.lam < trace.lo
        if leaving:
            new = _land_on_bound(trace, new)
            if new is None:
                break
        trace.finish(new)
        trace.points.append(new)
        ds = _adapt(ds, new.newton, settings)
        bar.update(new.lam)
        if opts.checkpoint is not None and len(trace.points) % CHECKPOINT_EVERY == 0:
            _build(trace, [], in_progress=True).save(opts.checkpoint)
        if leaving:
            break


def _first_step(settings):
    """The first arclength step: ``ds0``, but never above ``ds_max`` (a ``max_step`` below
    ``ds0`` would otherwise give a first step, and every later one, bigger than asked:
    step control only grows a step that is below ``ds_max``)."""
    return min(settings.ds0, settings.ds_max)


def _stopped(trace):
    trace.status = STOPPED
    trace.message = (f"stopped after max_points = {trace.options.max_points} points at "
                     f"{_name(trace.problem)} = {trace.points[-1].lam:.6g}")


class _Lane:
    """What the compiled core needs of a standard problem: addresses, parameters, lam."""

    def __init__(self, problem, compiled):
        system = problem.system
        self.problem = problem
        self.compiled = compiled
        if isinstance(problem, FixedParamsProblem):
            self.lam_index, self.omega, params = -1, 0.0, problem.params
        elif problem.parameter is None:
            self.lam_index, self.omega, params = -1, 0.0, system.params
        else:
            self.lam_index, self.omega, params = problem.index, float(problem.omega), system.params
        self.params = np.ascontiguousarray(params, dtype=float)
        self.addr_rj = compiled.address("residual_jacobian")
        self.addr_jp = compiled.address("jacobian_params") if self.lam_index >= 0 else self.addr_rj

    def point_at(self, settings):
        """``point_at(base, sigma)`` of :func:`qvsym.hb.detection.locate_all` on the compiled core."""
        from qvsym.hb import kernel

        N = self.problem.system.size
        tol, max_newton = float(settings.tol), int(settings.max_newton)

        def run(base, sigma):
            y, J, Jl, t, scale = np.empty(N + 1), np.empty((N, N)), np.empty(N), np.empty(N + 1), np.empty(N + 1)
            base_y = np.concatenate([base.Q, [base.lam]])
            it = kernel.point_on_branch(self.addr_rj, self.addr_jp, self.lam_index, self.omega, self.params, base_y,
                                        np.ascontiguousarray(base.t, dtype=float),
                                        np.ascontiguousarray(base.scale, dtype=float), float(sigma), tol, max_newton,
                                        y, J, Jl, t, scale)
            return BranchPoint(y[:N], y[N], J, Jl, t, scale, int(it), sigma) if it else None

        return run


def _compiled_lane(problem, engine):
    """The compiled core's view of ``problem``, or None for the Python loop."""
    if engine not in ("auto", "compiled", "python"):
        raise InputError(f"unknown engine {engine!r}: use 'auto', 'compiled' or 'python'")
    if engine == "python":
        return None
    why = None
    compiled = getattr(problem.system, "compiled", None)
    if type(problem) not in (Problem, FixedParamsProblem):
        why = f"{type(problem).__name__} is not a standard problem"
    elif compiled is None or not compiled.usable("residual_jacobian") or (
            problem.parameter is not None and not compiled.usable("jacobian_params")):
        why = "the closed form is not compiled (AFT, or no llvmlite/numba)"
    else:
        try:
            from qvsym.hb import kernel  # noqa: F401  (numba)
        except Exception as exc:  # numba missing or broken: the Python loop
            why = f"numba is not usable ({type(exc).__name__})"
    if why is None:
        return _Lane(problem, compiled)
    if engine == "compiled":
        raise InputError(f"engine='compiled' is unavailable: {why}; use engine='auto' or 'python'")
    return None


#: points per call of the compiled core (between progress updates and checkpoints)
CHUNK = CHECKPOINT_EVERY


def _settings_vector(settings):
    return np.array([settings.tol, settings.max_newton, settings.ds_min, settings.ds_max, settings.min_cos,
                     settings.target_newton], dtype=float)


def _trace_compiled(trace, lane, bar):
    """The compiled core: chunks of up to CHUNK points, then multipliers (one stacked
    eigenvalue call) and test functions for all points."""
    from qvsym.hb import kernel

    opts, settings = trace.options, trace.settings
    N = trace.problem.system.size
    first = trace.points[-1]
    state = np.array([[kernel.BUDGET, _first_step(settings), trace.newton, 0]], dtype=float)
    y_last = np.concatenate([first.Q, [first.lam]])[None, :].copy()
    t_last = first.t[None, :].copy()
    qs_last = np.array([first.scale[0]])
    vec = _settings_vector(settings)
    lo, hi = np.array([trace.lo]), np.array([trace.hi])
    lam_scale, q_floor = np.array([trace.lam_scale]), np.array([trace.q_floor])
    while True:
        if len(trace.points) >= opts.max_points:
            _stopped(trace)
            break
        budget = min(CHUNK, opts.max_points - len(trace.points))
        out = _chunk_arrays(1, budget, N)
        kernel.trace(lane.addr_rj, lane.addr_jp, lane.lam_index, np.array([lane.omega]), lane.params[None, :],
                     lo, hi, lam_scale, q_floor, vec, budget, state, y_last, t_last, qs_last, *out)
        _append_points(trace, out, 0, int(state[0, 3]))
        trace.newton = int(state[0, 2])
        status = int(state[0, 0])
        if trace.points:
            bar.update(trace.points[-1].lam)
        if status == kernel.BUDGET:
            if opts.checkpoint is not None and len(trace.points) % CHECKPOINT_EVERY == 0:
                _finish_batch(trace)
                _build(trace, [], in_progress=True).save(opts.checkpoint)
            continue
        if status == kernel.LANDING_FAILED:
            trace.message = (f"complete (the last point is {_name(trace.problem)} = {trace.points[-1].lam:.6g}, "
                             "not exactly the bound)")
        elif status == kernel.FAILED_STEP:
            _fail(trace, trace.points[-1])
        break
    _finish_batch(trace)


def _chunk_arrays(lanes, budget, N):
    """Output arrays of one call of the compiled core: Y, T, QS, J, Jl, newton, ds, branch signs."""
    return (np.empty((lanes, budget, N + 1)), np.empty((lanes, budget, N + 1)), np.empty((lanes, budget)),
            np.empty((lanes, budget, N, N)), np.empty((lanes, budget, N)), np.zeros((lanes, budget), dtype=np.int64),
            np.empty((lanes, budget)), np.zeros((lanes, budget), dtype=np.int64))


def _append_points(trace, out, lane, count):
    """BranchPoints of the first ``count`` new points of ``lane`` in the arrays ``out``."""
    Y, T, QS, JJ, JL, NEWT, DS, BPS = (a[lane, :count].copy() for a in out)
    N = trace.problem.system.size
    scale = np.empty((count, N + 1))
    scale[:, :N] = QS[:, None]
    scale[:, N] = trace.lam_scale
    for k in range(count):
        p = BranchPoint(Y[k, :N], float(Y[k, N]), JJ[k], JL[k], T[k], scale[k], int(NEWT[k]), float(DS[k]))
        p.tests = {"branch-point": float(BPS[k])}
        trace.points.append(p)


def _finish_batch(trace, points=None):
    """Multipliers and test functions of every point that lacks them."""
    _finish_traces([trace], None if points is None else [points])


def _finish_traces(traces, selections=None):
    """:func:`_finish_batch` for several traces of one system layout at once: one call of
    :func:`floquet_multipliers_batch` for all their new points (a branch each)."""
    chosen = []
    for k, trace in enumerate(traces):
        pts = trace.points if selections is None else selections[k]
        chosen.append([p for p in pts if p.tests is None or len(p.tests) <= 1])
    opts = traces[0].options
    if opts.stability and any(chosen):
        flat = [(trace, p) for trace, pts in zip(traces, chosen) for p in pts]
        starts = np.cumsum([0] + [len(pts) for pts in chosen[:-1]])
        Q = np.array([p.Q for _, p in flat]).T
        pairs = [trace.problem.omega_params(p.lam) for trace, p in flat]
        omega = np.array([w for w, _ in pairs])
        params = np.array([par for _, par in pairs]).T
        mu, methods = floquet_multipliers_batch(traces[0].problem.system, Q, omega, params,
                                                np.array([p.J for _, p in flat]), branches=starts)
        for (trace, p), m, how in zip(flat, mu, methods):
            p.mu = m
            trace.fallbacks += how != "hill"
    for trace, pts in zip(traces, chosen):
        signs = [p.tests["branch-point"] if p.tests else None for p in pts]
        for p, t in zip(pts, detection.test_functions_batch(pts, trace.problem, trace.options.dof, signs)):
            p.tests = t


def continue_branches(problems, lam_range, **options):
    """:func:`continue_branch` for several problems over the same range at once.

    With the compiled core (standard problems of one closed-form module, as the members of
    a family of frequency responses that differ in parameter values), one call advances
    every branch, each with its own step control, the multipliers of all points come from
    one batched computation, and each branch gets exactly the points, bifurcations and peaks
    it gets alone. Otherwise the branches are traced one after the other.

    Returns
    -------
    list of Curve or ConvergenceError
        One entry per problem: its curve, or the error of a branch whose corrector failed
        (its ``partial`` holds the traced part). A failed start raises at once, as
        :func:`continue_branch` does.
    """
    opts = TraceOptions(**options)
    lanes = [_compiled_lane(p, opts.engine) for p in problems]
    same = len({(id(getattr(p.system, "compiled", None)), lane.lam_index if lane else None)
                for p, lane in zip(problems, lanes)}) == 1
    if not problems or any(lane is None for lane in lanes) or not same or opts.checkpoint is not None:
        out = []
        for p in problems:
            try:
                out.append(continue_branch(p, lam_range, **options))
            except ConvergenceError as exc:
                if exc.partial is None:
                    raise
                out.append(exc)
        return out
    settings = ContinuationSettings()
    if opts.max_step is not None:
        settings.ds_max = float(opts.max_step)
    traces = [_Trace(p, float(lam_range[0]), float(lam_range[1]), opts, settings) for p in problems]
    for trace in traces:
        _start(trace, finish=False)
    with _progress_bar(traces[0]) as bar:
        _trace_lanes(traces, lanes, bar)
    _finish_traces(traces)
    out = []
    for trace, lane in zip(traces, lanes):
        found = detection.locate_all(trace.problem, trace.points, opts.dof, settings, lane.point_at(settings)) \
            if opts.locate else []
        curve = _build(trace, found)
        out.append(ConvergenceError(trace.message, partial=curve) if trace.status == FAILED else curve)
    return out


def _trace_lanes(traces, lanes, bar):
    """The compiled core on several traces (lanes) at once, in chunks of up to CHUNK points."""
    from qvsym.hb import kernel

    opts, settings = traces[0].options, traces[0].settings
    N = traces[0].problem.system.size
    L = len(traces)
    firsts = [t.points[-1] for t in traces]
    state = np.array([[kernel.BUDGET, _first_step(settings), t.newton, 0] for t in traces], dtype=float)
    y_last = np.array([np.concatenate([p.Q, [p.lam]]) for p in firsts])
    t_last = np.array([p.t for p in firsts])
    qs_last = np.array([p.scale[0] for p in firsts])
    omega = np.array([lane.omega for lane in lanes])
    params = np.ascontiguousarray(np.array([lane.params for lane in lanes]))
    lo, hi = np.array([t.lo for t in traces]), np.array([t.hi for t in traces])
    lam_scale, q_floor = np.array([t.lam_scale for t in traces]), np.array([t.q_floor for t in traces])
    vec = _settings_vector(settings)
    lane = lanes[0]
    while True:
        for b, trace in enumerate(traces):
            if state[b, 0] == kernel.BUDGET and len(trace.points) >= opts.max_points:
                _stopped(trace)
                state[b, 0] = -1
        active = [b for b in range(L) if state[b, 0] == kernel.BUDGET]
        if not active:
            break
        budget = min(CHUNK, min(opts.max_points - len(traces[b].points) for b in active))
        out = _chunk_arrays(L, budget, N)
        kernel.trace(lane.addr_rj, lane.addr_jp, lane.lam_index, omega, params, lo, hi, lam_scale, q_floor, vec, budget,
                     state, y_last, t_last, qs_last, *out)
        for b in active:
            trace = traces[b]
            _append_points(trace, out, b, int(state[b, 3]))
            trace.newton = int(state[b, 2])
            status = int(state[b, 0])
            if status == kernel.LANDING_FAILED:
                trace.message = (f"complete (the last point is {_name(trace.problem)} = "
                                 f"{trace.points[-1].lam:.6g}, not exactly the bound)")
            elif status == kernel.FAILED_STEP:
                _fail(trace, trace.points[-1])
        bar.update(traces[active[0]].points[-1].lam)


def _start(trace, finish=True):
    """The first point: Newton at the starting value, tangent along ``direction`` (its
    multipliers and test functions now when ``finish``, else with the others)."""
    problem, opts = trace.problem, trace.options
    N = problem.system.size
    start_lam = opts.start_lam
    if start_lam is None:
        start_lam = trace.lo if opts.direction > 0 else trace.hi
    y, R, J, Jl, it = _solve_start(problem, opts.start, float(start_lam), trace.settings, trace.q_floor)
    trace.newton = it
    scale = scale_of(y[:N], trace.lam_scale, trace.q_floor)
    trace.q_floor = 1e-8 * scale[0]  # relative steps, but never below 1e-8 of the starting size
    if opts.first_tangent is not None:
        border = np.asarray(opts.first_tangent, dtype=float) / scale
    else:
        border = np.zeros(N + 1)
        border[-1] = math.copysign(1.0, opts.direction)
    t = tangent(J, Jl, scale, border / np.linalg.norm(border))
    first = BranchPoint(y[:N].copy(), y[-1], J, Jl, t, scale, it, 0.0)
    if finish:
        trace.finish(first)
    trace.points.append(first)


def _advance(trace, ds):
    """Predict and correct one step from the last point, halving ``ds`` on failure or on a
    sharp turn. Returns (new point or None, the step used)."""
    settings, cur = trace.settings, trace.points[-1]
    y_cur = np.concatenate([cur.Q, [cur.lam]])
    while ds >= settings.ds_min:
        out = correct(trace.problem, y_cur + ds * cur.t * cur.scale, y_cur, cur.t, ds, cur.scale, settings)
        if out is None:
            trace.newton += settings.max_newton
        else:
            y_new, R, J, Jl, it = out
            trace.newton += it
            try:
                new = trace.point(y_new, J, Jl, cur.t * cur.scale, it, ds)
            except np.linalg.LinAlgError:
                new = None
            if new is not None and keeps_direction(cur, new, settings.min_cos):
                return new, ds
        ds *= 0.5
    _fail(trace, cur)
    return None, ds


def _fail(trace, cur):
    """Record why the corrector gave up at ``cur``."""
    system, dof = trace.problem.system, trace.options.dof
    size, size0 = max_abs(system.layout, cur.Q, dof), max_abs(system.layout, trace.points[0].Q, dof)
    why = "the branch may end or turn sharply here"
    if size > 1e4 * size0:
        why = (f"the amplitude grew {size / size0:.3g} times along the branch: an undamped resonance "
               "or a branch without bound (check the damping of every mode)")
    trace.status = FAILED
    trace.message = (f"Newton did not converge after step reduction at {_name(trace.problem)} = {cur.lam:.6g} "
                     f"(max |{system.layout.coordinates[system.layout.dof(dof)]}| = {size:.4g}); {why}")


def _land_on_bound(trace, new):
    """The point exactly at the bound that ``new`` overshot (None when Newton fails there)."""
    cur = trace.points[-1]
    bound = trace.hi if new.lam > trace.hi else trace.lo
    f = (bound - cur.lam) / (new.lam - cur.lam)
    guess = np.concatenate([cur.Q + f * (new.Q - cur.Q), [bound]])
    out = correct(trace.problem, guess, guess, None, 0.0, new.scale, trace.settings, fixed_lam=bound)
    if out is None:
        trace.message = f"complete (the last point is {_name(trace.problem)} = {cur.lam:.6g}, not exactly the bound)"
        return None
    y_end, R, J, Jl, it = out
    trace.newton += it
    y_cur = np.concatenate([cur.Q, [cur.lam]])
    ds_end = cur.t @ ((y_end - y_cur) / cur.scale)
    return trace.point(y_end, J, Jl, cur.t * cur.scale, it, ds_end, lam=bound)


def _adapt(ds, newton, settings):
    """Next step size from the Newton iterations of the last step."""
    if ds < settings.ds_max:
        if newton <= settings.target_newton - 1:
            ds = min(ds * 1.6, settings.ds_max)
        elif newton == settings.target_newton:
            ds = min(ds * 1.2, settings.ds_max)
    if newton >= settings.target_newton + 3:
        ds *= 0.5
    return ds


class _progress_bar:
    """A tqdm bar over the range of lam (nothing when progress is off)."""

    def __init__(self, trace):
        self.trace, self.bar = trace, None
        if trace.options.progress:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=100, desc=f"continuation in {_name(trace.problem)}", unit="%", leave=False,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}")

    def __enter__(self):
        return self

    def update(self, lam):
        if self.bar is not None:
            done = int(100 * abs(lam - self.trace.points[0].lam) / max(self.trace.lam_scale, 1e-300))
            self.bar.n = min(100, done)
            self.bar.set_postfix_str(f"{_name(self.trace.problem)} = {lam:.5g}, {len(self.trace.points)} points")

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.close()


def _name(problem):
    return "w" if problem.parameter is None else problem.parameter


def _build(trace, bifurcations, in_progress=False):
    """The Curve of a trace (``in_progress``: a checkpoint written while tracing)."""
    problem, points = trace.problem, trace.points
    system = problem.system
    n = system.layout.n_dof
    lam = np.array([p.lam for p in points])
    Q = np.array([p.Q for p in points]).T
    if problem.parameter is None:
        omega = lam.copy()
    else:
        omega = np.full(lam.shape, float(problem.omega_params(lam[0])[0]))
    mu = np.array([p.mu if p.mu is not None else np.full(2 * n, np.nan + 0j) for p in points]).reshape(-1, 2 * n)
    known = np.array([p.mu is not None for p in points], dtype=bool)
    stable = known & np.all(np.abs(mu) <= 1 + STABILITY_TOLERANCE, axis=1)
    status, message = trace.status, trace.message
    if in_progress:
        status, message = STOPPED, f"in progress: checkpoint after {len(points)} points"
    return Curve(model=system.model, harmonics=system.harmonics, subharmonic=system.subharmonic, omega=omega,
                 parameter=problem.parameter, values=lam, Q=Q, stable=stable, multipliers=mu,
                 bifurcations=[b for b in bifurcations if not isinstance(b, Peak)], layout=system.layout,
                 status=status, message=message, method=system.method, dof=system.layout.dof(trace.options.dof),
                 newton_iterations=int(trace.newton), peaks=[b for b in bifurcations if isinstance(b, Peak)],
                 stability_fallbacks=int(trace.fallbacks))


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
        samples=None, *, engine="auto"):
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
    engine : {"auto", "compiled", "python"}
        The continuation core (see :class:`TraceOptions`); "auto" runs the compiled one
        whenever the closed form compiled.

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
    curve = continue_branch(Problem(system), (lo, hi), start=start, start_lam=start_lam, direction=direction, dof=dof,
                            max_points=max_points, stability=stability, progress=progress, checkpoint=checkpoint,
                            max_step=max_step, engine=engine)
    warn_truncation(curve)
    return curve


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


def frc_many(models, omega=(0.2, 6.0), harmonics=5, subharmonic=1, method="closed-form", dof=0, start=None,
             max_points=5000, stability=True, progress=False, max_step=None, direction=1.0, samples=None, *,
             engine="auto"):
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
                                  stability=stability, progress=progress, max_step=max_step, engine=engine)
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


def continue_parameter(model, name, values, omega, harmonics=5, subharmonic=1, method="closed-form", dof=0,
                       start=None, max_points=5000, stability=True, progress=False, checkpoint=None,
                       max_step=None, direction=1.0, samples=None, *, engine="auto"):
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
                           max_step=max_step, engine=engine)
