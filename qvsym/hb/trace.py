"""One trace of a branch: its options, its state and the pieces of a continuation step.

A :class:`Trace` holds the points of a branch as they are found, its counters and the way it
ended; :func:`advance` predicts and corrects one pseudo-arclength step (halving the step on
failure or on a sharp turn), :func:`land_on_bound` puts the last point exactly on the bound,
:func:`adapt_step` sets the next step from the Newton iterations, and :func:`build_curve`
turns the trace into a :class:`~qvsym.hb.curve.Curve`. The loops that drive these pieces are
in :mod:`qvsym.hb.continuation` (one step at a time, in Python) and :mod:`qvsym.hb.lanes` (the
compiled core).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.hb import detection
from qvsym.hb.branch import BranchPoint, ContinuationSettings, Problem, correct, keeps_direction, scale_of, tangent
from qvsym.hb.curve import Curve, Peak, max_abs
from qvsym.hb.stability import STABILITY_TOLERANCE, UNCHECKED, floquet_multipliers
from qvsym.errors import InputError
from qvsym.results import COMPLETE, FAILED, STOPPED

__all__ = ["TraceOptions", "Trace", "CHECKPOINT_EVERY", "RUNAWAY_GROWTH", "first_step", "stop_at_max_points", "advance",
           "fail_at", "stop_runaway", "land_on_bound", "adapt_step", "ProgressBar", "parameter_name", "build_curve"]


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
    max_amplitude : float, optional
        Largest amplitude (max over a period of |q| of any coordinate, in the coordinates'
        units) the branch may reach; past it the branch is stopped as running away (status
        FAILED, the points up to there kept). Default: :data:`RUNAWAY_GROWTH` times both the
        size at the start and the size of the model linearised at rest at the same lam.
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
    max_amplitude: float | None = None
    engine: str = "auto"

    def __post_init__(self):
        a = self.max_amplitude
        if a is not None and not (isinstance(a, (int, float, np.floating)) and np.isfinite(a) and a > 0):
            raise InputError(f"max_amplitude = {a!r}: give a positive number (the largest max |q| a branch may "
                             "reach, in the coordinates' units), or None for the runaway check alone")


#: the curve is saved to the checkpoint every this many points
CHECKPOINT_EVERY = 200

#: a branch whose amplitude grows this many times both its size at the start and the linearised
#: response at the same frequency runs away: an amplification of 1e4 (that of a linear mode with
#: 5e-5 of critical damping) is an undamped resonance or a branch without bound, and is stopped
#: before any stability work (its multipliers at ever larger amplitudes cost without end)
RUNAWAY_GROWTH = 1e4


@dataclass
class Trace:
    """The state of one trace: its points, counters and the way it ended."""

    problem: Problem
    lo: float
    hi: float
    options: TraceOptions
    settings: ContinuationSettings
    points: list = field(default_factory=list)
    newton: int = 0
    fallbacks: int = 0
    unchecked: int = 0
    runaway: bool = False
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
            p.mu, how = floquet_multipliers(self.problem.system, p.Q, w, par, J_Q=p.J, check=not self.runaway)
            p.mu_method = how
            self.fallbacks += how != "hill"
            self.unchecked += how == UNCHECKED
        p.tests = detection.test_functions(p, self.problem, self.options.dof)

    def point(self, y, J, Jl, border, newton, ds, lam=None):
        """A BranchPoint at y = (Q, lam) with its tangent oriented along ``border`` (unscaled)."""
        N = self.problem.system.size
        scale = scale_of(y[:N], self.lam_scale, self.q_floor)
        b = border / scale
        t = tangent(J, Jl, scale, b / np.linalg.norm(b))
        return BranchPoint(y[:N].copy() if lam is None else y[:N], y[-1] if lam is None else lam, J, Jl, t, scale,
                           newton, ds)


def first_step(settings):
    """The first arclength step: ``ds0``, but never above ``ds_max`` (a ``max_step`` below
    ``ds0`` would otherwise give a first step, and every later one, bigger than asked:
    step control only grows a step that is below ``ds_max``)."""
    return min(settings.ds0, settings.ds_max)


def stop_at_max_points(trace):
    trace.status = STOPPED
    trace.message = (f"stopped after max_points = {trace.options.max_points} points at "
                     f"{parameter_name(trace.problem)} = {trace.points[-1].lam:.6g}")


def advance(trace, ds):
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
            except np.linalg.LinAlgError:  # fallback: no tangent at this point: the step is halved and retried
                new = None
            if new is not None and keeps_direction(cur, new, settings.min_cos):
                return new, ds
        ds *= 0.5
    fail_at(trace, cur)
    return None, ds


def fail_at(trace, cur):
    """Record why the corrector gave up at ``cur``."""
    system, dof = trace.problem.system, trace.options.dof
    size, size0 = max_abs(system.layout, cur.Q, dof), max_abs(system.layout, trace.points[0].Q, dof)
    why = "the branch may end or turn sharply here"
    if size > 1e4 * size0:
        why = (f"the amplitude grew {size / size0:.3g} times along the branch: an undamped resonance "
               "or a branch without bound (check the damping of every mode)")
    trace.status = FAILED
    trace.message = (f"Newton did not converge after step reduction at {parameter_name(trace.problem)} = {cur.lam:.6g} "
                     f"(max |{system.layout.coordinates[system.layout.dof(dof)]}| = {size:.4g}); {why}")


def _size_bound(layout, Q):
    """Upper bound of max over theta of |q_i| per point, the largest over the coordinates:
    |Q0| + sum_k sqrt(Qc_k^2 + Qs_k^2). Q (N, M) -> (M,)."""
    c = layout.blocks(Q)                                     # (2H + 1, n, M)
    return np.max(np.abs(c[0]) + np.sum(np.hypot(c[1::2], c[2::2]), axis=0), axis=0)


def _linear_size(trace, lam):
    """max |q| of the model linearised at rest, at lam (one Newton step from Q = 0; inf at a
    singular linearisation: an undamped resonance)."""
    problem = trace.problem
    layout = problem.system.layout
    R, J, _ = problem.evaluate(np.zeros(layout.size), lam)
    try:
        Q = np.linalg.solve(J, -np.asarray(R, dtype=float))
    except np.linalg.LinAlgError:  # fallback: a singular linearisation (an undamped resonance) limits nothing
        return np.inf
    return float(np.max(_size_bound(layout, Q[:, None])))


def stop_runaway(trace, first=0):
    """Stop the trace at the first point from index ``first`` that runs away (that point
    kept, later ones dropped, status FAILED with the message); True when it did.

    A point runs away past ``max_amplitude`` when given; by default when its max |q| exceeds
    :data:`RUNAWAY_GROWTH` times both its size at the start and the size of the model
    linearised at rest at the same lam (a forcing that grows with w, as an unbalance
    me w^2, grows the response with it: that is no runaway)."""
    points = trace.points[first:]
    if not points:
        return False
    layout = trace.problem.system.layout
    given = trace.options.max_amplitude
    size0 = max(max_abs(layout, trace.points[0].Q, i) for i in range(layout.n_dof))
    limit = float(given) if given is not None else RUNAWAY_GROWTH * size0
    over = np.flatnonzero(_size_bound(layout, np.array([p.Q for p in points]).T) > limit)
    for k in over:
        p = points[int(k)]
        sizes = [max_abs(layout, p.Q, i) for i in range(layout.n_dof)]
        if max(sizes) <= limit:
            continue   # the bound exceeds the true maximum
        if given is None:
            linear = _linear_size(trace, p.lam)
            if max(sizes) <= RUNAWAY_GROWTH * linear:
                continue
        break
    else:
        return False
    del trace.points[first + int(k) + 1:]
    trace.runaway = True
    i = int(np.argmax(sizes))
    why = (f"past max_amplitude = {limit:.4g}" if given is not None else
           f"{max(sizes) / max(size0, 1e-300):.3g} times its size at the start and {max(sizes) / linear:.3g} times "
           f"the linearised response there (the limit is {RUNAWAY_GROWTH:g} times both)")
    trace.status = FAILED
    trace.message = (f"the branch runs away: max |{layout.coordinates[i]}| = {max(sizes):.4g} at "
                     f"{parameter_name(trace.problem)} = {p.lam:.6g}, {why}; an undamped resonance or a branch "
                     f"without bound (check the damping of every mode); stopped after {len(trace.points)} points")
    return True


def land_on_bound(trace, new):
    """The point exactly at the bound that ``new`` overshot (None when Newton fails there)."""
    cur = trace.points[-1]
    bound = trace.hi if new.lam > trace.hi else trace.lo
    f = (bound - cur.lam) / (new.lam - cur.lam)
    guess = np.concatenate([cur.Q + f * (new.Q - cur.Q), [bound]])
    out = correct(trace.problem, guess, guess, None, 0.0, new.scale, trace.settings, fixed_lam=bound)
    if out is None:
        trace.message = f"complete (the last point is {parameter_name(trace.problem)} = {cur.lam:.6g}, not exactly the bound)"
        return None
    y_end, R, J, Jl, it = out
    trace.newton += it
    y_cur = np.concatenate([cur.Q, [cur.lam]])
    ds_end = cur.t @ ((y_end - y_cur) / cur.scale)
    return trace.point(y_end, J, Jl, cur.t * cur.scale, it, ds_end, lam=bound)


def adapt_step(ds, newton, settings):
    """Next step size from the Newton iterations of the last step."""
    if ds < settings.ds_max:
        if newton <= settings.target_newton - 1:
            ds = min(ds * 1.6, settings.ds_max)
        elif newton == settings.target_newton:
            ds = min(ds * 1.2, settings.ds_max)
    if newton >= settings.target_newton + 3:
        ds *= 0.5
    return ds


class ProgressBar:
    """A tqdm bar over the range of lam (nothing when progress is off)."""

    def __init__(self, trace):
        self.trace, self.bar = trace, None
        if trace.options.progress:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=100, desc=f"continuation in {parameter_name(trace.problem)}", unit="%", leave=False,
                            bar_format="{desc}: {percentage:3.0f}%|{bar}| {postfix}")

    def __enter__(self):
        return self

    def update(self, lam):
        if self.bar is not None:
            done = int(100 * abs(lam - self.trace.points[0].lam) / max(self.trace.lam_scale, 1e-300))
            self.bar.n = min(100, done)
            self.bar.set_postfix_str(f"{parameter_name(self.trace.problem)} = {lam:.5g}, {len(self.trace.points)} points")

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.close()


def parameter_name(problem):
    return "w" if problem.parameter is None else problem.parameter


def build_curve(trace, bifurcations, in_progress=False):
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
    if trace.unchecked:
        message += (f"; stability unchecked at {trace.unchecked} of {len(points)} points: Hill's multipliers fail "
                    "Liouville's check there and " + ("the monodromy check was skipped (the branch ran away)"
                                                       if trace.runaway else "the monodromy integration failed"))
    if in_progress:
        status, message = STOPPED, f"in progress: checkpoint after {len(points)} points"
    return Curve(model=system.model, harmonics=system.harmonics, subharmonic=system.subharmonic, omega=omega,
                 parameter=problem.parameter, values=lam, Q=Q, stable=stable, multipliers=mu,
                 bifurcations=[b for b in bifurcations if not isinstance(b, Peak)], layout=system.layout,
                 status=status, message=message, method=system.method, dof=system.layout.dof(trace.options.dof),
                 newton_iterations=int(trace.newton), peaks=[b for b in bifurcations if isinstance(b, Peak)],
                 stability_fallbacks=int(trace.fallbacks))
