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

import math
from dataclasses import dataclass, replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb import detection
from qvsym.hb.branch import ContinuationSettings, Problem, correct, scale_of, tangent, BranchPoint
from qvsym.hb.lanes import compiled_lane, finish_traces, trace_compiled, trace_lanes
from qvsym.hb.trace import (
    CHECKPOINT_EVERY,
    ProgressBar,
    Trace,
    TraceOptions,
    adapt_step,
    advance,
    build_curve,
    first_step,
    land_on_bound,
    stop_at_max_points,
    stop_runaway,
)
from qvsym.results import FAILED

__all__ = ["continue_branch", "continue_branches", "trace_branch", "finish_branch"]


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
    except ConvergenceError:  # fallback: the documented None on failure; the caller raises with a hint
        return None
    if not abs(c.values[-1] - 1.0) < 1e-12:
        return None
    y0 = np.concatenate([c.Q[:, -1], [lam]])
    return correct(problem, y0, y0, None, 0.0, scale_of(y0[:N], 1.0, 1e-300), ContinuationSettings(max_newton=20),
                   fixed_lam=lam)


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
    return finish_branch(*trace_branch(problem, lam_range, **options))


def trace_branch(problem, lam_range, **options):
    """The work of :func:`continue_branch` before its Curve is built: the trace (points,
    multipliers, test functions, status), the located bifurcations and peaks, and the notes
    on what could not be located. Returns (trace, found, notes); :func:`finish_branch` makes
    the Curve of them (a caller may fill in the bifurcations' ``truncation`` in between)."""
    opts = TraceOptions(**options)
    settings = ContinuationSettings()
    if opts.max_step is not None:
        settings.ds_max = float(opts.max_step)
    trace = Trace(problem, float(lam_range[0]), float(lam_range[1]), opts, settings)
    lane = compiled_lane(problem, opts.engine)
    _start(trace, finish=lane is None)
    with ProgressBar(trace) as bar:
        if lane is None:
            _trace_python(trace, bar)
        else:
            trace_compiled(trace, lane, bar)
    point_at = None if lane is None else lane.point_at(settings)
    locate = None if lane is None else lane.locator(settings, opts.dof)
    skipped = []
    found = detection.locate_all(problem, trace.points, opts.dof, settings, point_at, skipped, locate) \
        if opts.locate else []
    return trace, found, skipped


def finish_branch(trace, found, notes):
    """The Curve of :func:`trace_branch`'s result, saved to the checkpoint when asked;
    raises ConvergenceError (with the curve as ``partial``) when the trace failed."""
    curve = _with_notes(build_curve(trace, found), notes)
    if trace.options.checkpoint is not None:
        curve.save(trace.options.checkpoint)
    if trace.status == FAILED:
        raise ConvergenceError(trace.message, partial=curve)
    return curve


def _trace_python(trace, bar):
    """The reference loop: one step at a time, multipliers and test functions per point."""
    opts, settings = trace.options, trace.settings
    ds = first_step(settings)
    while True:
        if len(trace.points) >= opts.max_points:
            stop_at_max_points(trace)
            break
        new, ds = advance(trace, ds)
        if new is None:
            break
        leaving = new.lam > trace.hi or new.lam < trace.lo
        if leaving:
            new = land_on_bound(trace, new)
            if new is None:
                break
        trace.points.append(new)
        if stop_runaway(trace, len(trace.points) - 1):
            trace.finish(new)
            break
        trace.finish(new)
        ds = adapt_step(ds, new.newton, settings)
        bar.update(new.lam)
        if opts.checkpoint is not None and len(trace.points) % CHECKPOINT_EVERY == 0:
            build_curve(trace, [], in_progress=True).save(opts.checkpoint)
        if leaving:
            break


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
    lanes = [compiled_lane(p, opts.engine) for p in problems]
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
    traces = [Trace(p, float(lam_range[0]), float(lam_range[1]), opts, settings) for p in problems]
    for trace in traces:
        _start(trace, finish=False)
    with ProgressBar(traces[0]) as bar:
        trace_lanes(traces, lanes, bar)
    finish_traces(traces)
    out = []
    for trace, lane in zip(traces, lanes):
        skipped = []
        found = detection.locate_all(trace.problem, trace.points, opts.dof, settings, lane.point_at(settings),
                                     skipped, lane.locator(settings, opts.dof)) if opts.locate else []
        curve = _with_notes(build_curve(trace, found), skipped)
        out.append(ConvergenceError(trace.message, partial=curve) if trace.status == FAILED else curve)
    return out


def _with_notes(curve, notes):
    """``curve`` with ``notes`` (what was left out: a bifurcation not located) added to its message."""
    if not notes:
        return curve
    return replace(curve, message="; ".join([curve.message] + list(notes)))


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
