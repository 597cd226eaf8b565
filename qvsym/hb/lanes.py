"""The continuation loop on the compiled core (:mod:`qvsym.hb.kernel`), for one branch or
several at once (lanes).

A :class:`Lane` is what the compiled core needs of a standard problem (frequency or
parameter continuation of a closed-form system): the addresses of the compiled residual and
Jacobians, the parameters and the index of lam. :func:`trace_compiled` advances one trace in
chunks of up to :data:`CHUNK` points without a Python round trip per step;
:func:`trace_lanes` advances several traces of one module in the same calls, each with its
own step control. Multipliers and test functions of the new points follow in one batched
call (:func:`finish_traces`).
"""

from __future__ import annotations

import numpy as np

from qvsym.errors import InputError
from qvsym.hb import detection
from qvsym.hb.branch import BranchPoint, FixedParamsProblem, Problem
from qvsym.hb.stability import UNCHECKED, floquet_multipliers_batch
from qvsym.hb.trace import (CHECKPOINT_EVERY, build_curve, fail_at, first_step, parameter_name, stop_at_max_points,
                            stop_runaway)

__all__ = ["Lane", "compiled_lane", "CHUNK", "trace_compiled", "trace_lanes", "finish_traces"]


class Lane:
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

    def locator(self, settings, dof):
        """``locate(kind, base, ds)`` of :func:`qvsym.hb.detection.locate_all`: folds and peaks
        located in one compiled call each (:func:`qvsym.hb.location.locate_root`)."""
        from qvsym.hb import location

        layout = self.problem.system.layout
        N = layout.size
        tol, max_newton = float(settings.tol), int(settings.max_newton)
        columns = {"fold": (-1, -1)}
        for k in range(1, layout.harmonics + 1):
            columns[f"peak{k}"] = (layout.index(dof, k, "c"), layout.index(dof, k, "s"))

        def locate(kind, base, ds):
            if kind not in columns:
                return NotImplemented
            y, J, Jl, t, scale = np.empty(N + 1), np.empty((N, N)), np.empty(N), np.empty(N + 1), np.empty(N + 1)
            base_y = np.concatenate([base.Q, [base.lam]])
            status, sigma, it = location.locate_root(
                self.addr_rj, self.addr_jp, self.lam_index, self.omega, self.params, base_y,
                np.ascontiguousarray(base.t, dtype=float), np.ascontiguousarray(base.scale, dtype=float), float(ds),
                *columns[kind], tol, max_newton, y, J, Jl, t, scale)
            if status == location.LOCATED:
                return BranchPoint(y[:N], y[N], J, Jl, t, scale, int(it), sigma), None
            if status == location.NO_SIGN_CHANGE:
                return None, None
            if status == location.NOT_CONVERGED:   # scipy's words on the Python path
                return None, f"Failed to converge after {location.MAXITER} iterations, value is {sigma!r}."
            return None, ("the corrector failed on the way" if status == location.FAILED_ON_THE_WAY
                          else "the corrector failed at the root")

        return locate


def compiled_lane(problem, engine):
    """The compiled core's view of ``problem``, or None for the Python loop."""
    if engine not in ("auto", "compiled", "python"):
        raise InputError(f"unknown engine {engine!r}: use 'auto', 'compiled' or 'python'")
    if engine == "python":
        return None
    why = None
    compiled = getattr(problem.system, "compiled", None)
    if hasattr(compiled, "prepare"):   # machine code built on first use (the piecewise projection)
        compiled.prepare()
    if type(problem) not in (Problem, FixedParamsProblem):
        why = f"{type(problem).__name__} is not a standard problem"
    elif compiled is None or not compiled.usable("residual_jacobian") or (
            problem.parameter is not None and not compiled.usable("jacobian_params")):
        why = "the closed form is not compiled (AFT, or no llvmlite/numba)"
    else:
        try:
            from qvsym.hb import kernel  # noqa: F401  (numba)
        except Exception as exc:  # fallback: numba missing or broken: the Python loop (or the error below)
            why = f"numba is not usable ({type(exc).__name__})"
    if why is None:
        return Lane(problem, compiled)
    if engine == "compiled":
        raise InputError(f"engine='compiled' is unavailable: {why}; use engine='auto' or 'python'")
    return None


#: points per call of the compiled core (between progress updates and checkpoints)
CHUNK = CHECKPOINT_EVERY


def _settings_vector(settings):
    return np.array([settings.tol, settings.max_newton, settings.ds_min, settings.ds_max, settings.min_cos,
                     settings.target_newton], dtype=float)


def trace_compiled(trace, lane, bar):
    """The compiled core: chunks of up to CHUNK points, then multipliers (one stacked
    eigenvalue call) and test functions for all points."""
    from qvsym.hb import kernel

    opts, settings = trace.options, trace.settings
    N = trace.problem.system.size
    first = trace.points[-1]
    state = np.array([[kernel.BUDGET, first_step(settings), trace.newton, 0]], dtype=float)
    y_last = np.concatenate([first.Q, [first.lam]])[None, :].copy()
    t_last = first.t[None, :].copy()
    qs_last = np.array([first.scale[0]])
    vec = _settings_vector(settings)
    lo, hi = np.array([trace.lo]), np.array([trace.hi])
    lam_scale, q_floor = np.array([trace.lam_scale]), np.array([trace.q_floor])
    while True:
        if len(trace.points) >= opts.max_points:
            stop_at_max_points(trace)
            break
        budget = min(CHUNK, opts.max_points - len(trace.points))
        out = _chunk_arrays(1, budget, N)
        kernel.trace(lane.addr_rj, lane.addr_jp, lane.lam_index, np.array([lane.omega]), lane.params[None, :],
                     lo, hi, lam_scale, q_floor, vec, budget, state, y_last, t_last, qs_last, *out)
        before = len(trace.points)
        _append_points(trace, out, 0, int(state[0, 3]))
        trace.newton = int(state[0, 2])
        status = int(state[0, 0])
        if trace.points:
            bar.update(trace.points[-1].lam)
        if stop_runaway(trace, before):   # before the multipliers of the points past the limit
            break
        if status == kernel.BUDGET:
            if opts.checkpoint is not None and len(trace.points) % CHECKPOINT_EVERY == 0:
                _finish_batch(trace)
                build_curve(trace, [], in_progress=True).save(opts.checkpoint)
            continue
        if status == kernel.LANDING_FAILED:
            trace.message = (f"complete (the last point is {parameter_name(trace.problem)} = {trace.points[-1].lam:.6g}, "
                             "not exactly the bound)")
        elif status == kernel.FAILED_STEP:
            fail_at(trace, trace.points[-1])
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
    finish_traces([trace], None if points is None else [points])


def finish_traces(traces, selections=None):
    """:func:`_finish_batch` for several traces of one system layout at once: one call of
    :func:`floquet_multipliers_batch` for all their new points (a branch each)."""
    chosen = []
    for k, trace in enumerate(traces):
        pts = trace.points if selections is None else selections[k]
        chosen.append([p for p in pts if p.tests is None or len(p.tests) <= 1])
    opts = traces[0].options
    for runaway in (False, True):   # no monodromy fallback on a branch that ran away: it failed anyway
        group = [(trace, pts) for trace, pts in zip(traces, chosen) if trace.runaway == runaway and pts]
        if opts.stability and group:
            _multipliers(group, check=not runaway, progress=opts.progress)
    for trace, pts in zip(traces, chosen):
        signs = [p.tests["branch-point"] if p.tests else None for p in pts]
        for p, t in zip(pts, detection.test_functions_batch(pts, trace.problem, trace.options.dof, signs)):
            p.tests = t


def _multipliers(group, check, progress):
    """Multipliers of the points of several traces [(trace, points), ...] in one batched call."""
    flat = [(trace, p) for trace, pts in group for p in pts]
    starts = np.cumsum([0] + [len(pts) for _, pts in group[:-1]])
    Q = np.array([p.Q for _, p in flat]).T
    pairs = [trace.problem.omega_params(p.lam) for trace, p in flat]
    omega = np.array([w for w, _ in pairs])
    params = np.array([par for _, par in pairs]).T
    mu, methods = floquet_multipliers_batch(group[0][0].problem.system, Q, omega, params,
                                            np.array([p.J for _, p in flat]), branches=starts, check=check,
                                            progress=progress)
    for (trace, p), m, how in zip(flat, mu, methods):
        p.mu, p.mu_method = m, how
        trace.fallbacks += how != "hill"
        trace.unchecked += how == UNCHECKED


def trace_lanes(traces, lanes, bar):
    """The compiled core on several traces (lanes) at once, in chunks of up to CHUNK points."""
    from qvsym.hb import kernel

    opts, settings = traces[0].options, traces[0].settings
    N = traces[0].problem.system.size
    L = len(traces)
    firsts = [t.points[-1] for t in traces]
    state = np.array([[kernel.BUDGET, first_step(settings), t.newton, 0] for t in traces], dtype=float)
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
                stop_at_max_points(trace)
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
            before = len(trace.points)
            _append_points(trace, out, b, int(state[b, 3]))
            trace.newton = int(state[b, 2])
            status = int(state[b, 0])
            if stop_runaway(trace, before):
                state[b, 0] = -1
            elif status == kernel.LANDING_FAILED:
                trace.message = (f"complete (the last point is {parameter_name(trace.problem)} = "
                                 f"{trace.points[-1].lam:.6g}, not exactly the bound)")
            elif status == kernel.FAILED_STEP:
                fail_at(trace, trace.points[-1])
        bar.update(traces[active[0]].points[-1].lam)
