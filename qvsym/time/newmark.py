"""Newmark-beta time integration of M q'' + f(q, q', t, w; p) = 0, batched over trajectories.

The scheme (Newmark 1959; Hughes, *The Finite Element Method*, section 9.1)::

    q_{n+1}  = q_n + dt q'_n + dt^2 ((1/2 - beta) q''_n + beta q''_{n+1})
    q'_{n+1} = q'_n + dt ((1 - gamma) q''_n + gamma q''_{n+1})
    M q''_{n+1} + f(q_{n+1}, q'_{n+1}, t_{n+1}) = 0

is solved for q_{n+1} at every step by Newton-Raphson with the consistent tangent
K* = df/dq + gamma / (beta dt) df/dq' + M / (beta dt^2), all taken from the model's generated
time-domain module. beta = 1/4, gamma = 1/2 (average acceleration, unconditionally stable,
no amplitude decay, period error O(dt^2)) is the default; beta = 1/6 is linear acceleration;
gamma > 1/2 adds numerical damping (first-order accurate).

Each trajectory b of a batch has its own w_b and parameters p_b, and the step is
dt_b = 2 pi / (w_b S) with an integer S = ``steps_per_period``, so that Poincare samples
q(k T) fall exactly on steps. A trajectory whose state becomes NaN/inf, exceeds ``bound`` in
|q|, or whose Newton iteration fails is stopped and reported (batch index, time, reason);
the others continue.

Two engines run the same scheme: a compiled per-model kernel (numba, when installed and the
model's scalar force kernel compiles; see :mod:`qvsym.time.kernel`) and a batched numpy
loop (always available). ``backend="auto"`` picks the kernel when it is available.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.results import COMPLETE, FAILED, PARTIAL, StatusMixin
from qvsym.time.plan import RECORDS, NewmarkPlan, empty_outputs

__all__ = ["Simulation", "simulate", "integrate", "NewmarkPlan", "NewmarkSettings", "BACKENDS", "RECORDS"]

log = logging.getLogger(__name__)

BACKENDS = ("auto", "numba", "numpy")

#: largest dense history (t, q, q') that simulate allocates, in GB
MAX_STORE_GB = 2.0

#: failure codes of a trajectory (``Simulation.failure``)
OK, NONFINITE, BOUND, NEWTON = 0, 1, 2, 3
_REASONS = {NONFINITE: "state became NaN or infinite", BOUND: "|q| exceeded the bound",
            NEWTON: "Newton iteration did not converge"}


@dataclass(frozen=True)
class Simulation(StatusMixin):
    """Result of :func:`simulate`: B trajectories of an n-DOF model.

    Attributes
    ----------
    model : Model
    omega : ndarray, shape (B,)
        Exciter frequency of each trajectory (rad/s).
    params : ndarray, shape (P, B)
        Parameter values per trajectory, in ``model.parameter_names`` order.
    steps_per_period, periods, transient : int
        S steps per forcing period T = 2 pi / w; ``periods`` integrated in all; the first
        ``transient`` periods are discarded before the steady-state results.
    beta, gamma : float
        Newmark parameters.
    t : ndarray, shape (S', B)
        Times of the stored samples (s): every ``decimate``-th step from t = 0 to the end
        (S' = periods S / decimate + 1); empty (S' = 0) when nothing was stored.
    q, qd : ndarray, shape (n, S', B)
        Stored coordinates and velocities (SI).
    poincare : ndarray, shape (2n, K, B)
        [q, q'] at t = k T for k = transient, transient + 1, ..., periods
        (K = periods - transient + 1).
    harmonics : ndarray, shape (n, Hmax + 1, B)
        Steady-state amplitudes of q at the frequencies k w / v (k = 0 is |mean|), by a DFT
        over the last whole multiple of v periods after the transient (these are exactly
        the FFT bins at the harmonics of w / v; S samples per period, so k < S / 2).
    coefficients : ndarray, shape (n, 2 Hmax + 1, B)
        The same DFT as Fourier coefficients in the IHBM layout [Q0, Qc1, Qs1, ..., QcH, QsH]
        of theta = w t / v, directly comparable with a harmonic-balance solution Q.
    subharmonic : int
        v of ``harmonics`` / ``coefficients``.
    max_abs : ndarray, shape (n, B)
        max |q(t)| over the steady state (all steps after the transient).
    final_q, final_qd : ndarray, shape (n, B)
        State at t = periods T (NaN for diverged trajectories); it continues a sweep
        (the forcing phase there is again 0).
    diverged : ndarray of bool, shape (B,)
    diverged_time : ndarray, shape (B,)
        Time of the failing step (s), NaN when the trajectory did not diverge.
    failure : ndarray of int, shape (B,)
        0 ok, 1 NaN/inf, 2 |q| above the bound, 3 Newton failure.
    newton_iterations : int
        Total Newton iterations over all steps and trajectories.
    steps : int
        Total steps taken over all trajectories (diverged ones count to their failure).
    backend : str
        ``"numba"`` or ``"numpy"``.
    messages : list of str
        One line per diverged trajectory (batch index, time, reason) and other notes.

    Diverged trajectories have NaN in every result recorded after their failure.
    """

    model: object
    omega: np.ndarray
    params: np.ndarray
    steps_per_period: int
    periods: int
    transient: int
    beta: float
    gamma: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    poincare: np.ndarray
    harmonics: np.ndarray
    coefficients: np.ndarray
    subharmonic: int
    max_abs: np.ndarray
    final_q: np.ndarray
    final_qd: np.ndarray
    diverged: np.ndarray
    diverged_time: np.ndarray
    failure: np.ndarray
    newton_iterations: int
    steps: int
    backend: str
    messages: list = field(default_factory=list)

    @property
    def status(self) -> int:
        """COMPLETE; PARTIAL when some trajectories diverged; FAILED when all did."""
        count = int(np.count_nonzero(self.diverged))
        return COMPLETE if count == 0 else FAILED if count == self.batch else PARTIAL

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.diverged))
        if count == 0:
            return "complete"
        return f"{count} of {self.batch} trajectories diverged: " + "; ".join(self.messages[:3])

    @property
    def batch(self) -> int:
        """B, the number of trajectories."""
        return int(self.omega.shape[0])

    @property
    def period(self) -> np.ndarray:
        """Forcing period T = 2 pi / w of each trajectory (s), shape (B,)."""
        return 2 * np.pi / self.omega

    def steady_state(self, b=0, dof=None):
        """Stored steady-state samples of trajectory ``b``: (t (S'',), q (n, S'') or (S'',))."""
        if self.t.shape[0] == 0:
            raise InputError("no samples were stored; run simulate with record='all' or 'steady'")
        keep = self.t[:, b] >= self.transient * self.period[b] - 0.5 * self.period[b] / self.steps_per_period
        q = self.q[:, keep, b]
        return self.t[keep, b], (q if dof is None else q[self.model.dof_index(dof)])

    def output(self, name):
        """Steady-state output, input or coordinate ``name`` of every trajectory as a
        :class:`~qvsym.hb.response.Response`: from ``coefficients`` when the motion has the
        declared period, else from the stored time series, else an InputError
        (:mod:`qvsym.time.series`)."""
        from qvsym.time.series import simulation_output

        return simulation_output(self, name)

    def to_json(self, dof=None):
        """The documented ``simulate --json`` fields (lists), one entry per trajectory if B > 1."""
        out = []
        for b in range(self.batch):
            d = {
                "omega": float(self.omega[b]),
                "poincare": self.poincare[:, :, b].T.tolist(),
                "harmonics": (self.harmonics[:, :, b] if dof is None
                              else self.harmonics[self.model.dof_index(dof), :, b]).tolist(),
                "max_abs": self.max_abs[:, b].tolist(),
                "diverged": bool(self.diverged[b]),
                "diverged_time": None if not self.diverged[b] else float(self.diverged_time[b]),
                "status": FAILED if self.diverged[b] else COMPLETE,
                "message": next((m for m in self.messages if m.startswith(f"trajectory {b} ")), "diverged")
                if self.diverged[b] else "complete",
                "success": not bool(self.diverged[b]),
            }
            out.append(d)
        return out[0] if self.batch == 1 else out

    def plot(self, b=0, dof=0, ax=None):
        """Time history of ``dof`` with the Poincare samples marked; returns the axes."""
        from qvsym.plotting.signals import plot_simulation

        return plot_simulation(self, b=b, dof=dof, ax=ax)


# ----------------------------------------------------------------------------- front door

@dataclass(frozen=True)
class NewmarkSettings:
    """Settings of :func:`simulate` beyond the batch (all keyword arguments of it).

    Attributes
    ----------
    beta, gamma : float
        Newmark parameters (0 < beta <= 1/2, gamma >= 1/2); 1/4, 1/2 is average acceleration.
    tol, max_iter : float, int
        Newton stops when |dq|_inf <= tol (|q|_inf + dt |q'|_inf); failing after max_iter is
        divergence.
    bound : float, optional
        |q| above this is divergence (default 1e6 in the model's units).
    decimate : int
        With a recorded history: keep every ``decimate``-th step.
    max_harmonic : int, optional
        Hmax of ``harmonics``/``coefficients`` (default 10, fewer if S is small; 0 keeps
        only the mean).
    subharmonic : int
        v: the DFT is taken at k w / v over a whole multiple of v periods.
    parallel : bool
        Spread the trajectories of the kernel over all cores (numba threads; a separate
        compiled kernel). Leave False inside process pools.
    progress : bool
        Show a progress bar (numpy engine).
    """

    beta: float = 0.25
    gamma: float = 0.5
    tol: float = 1e-10
    max_iter: int = 20
    bound: float | None = None
    decimate: int = 1
    max_harmonic: int | None = None
    subharmonic: int = 1
    parallel: bool = False
    progress: bool = False


def simulate(model, omega, *, periods=300, steps_per_period=256, transient=None, x0=None, v0=None, params=None,
             record="summary", backend="auto", raise_on_divergence=False, store=None, **settings) -> Simulation:
    """Integrate a batch of trajectories of ``model`` by the Newmark-beta method.

    Parameters
    ----------
    model : Model or str
        Preset name, .toml path or :class:`qvsym.Model`.
    omega : float or array_like, shape (B,)
        Exciter frequency w (rad/s) of each trajectory.
    periods : int
        Number of forcing periods T = 2 pi / w to integrate.
    steps_per_period : int
        S, the integer number of steps per period (dt = T / S).
    transient : int, optional
        Periods discarded before steady-state results (default periods // 2).
    x0, v0 : None, float or array_like, shape (n,), (n, B) or, for n = 1, (B,)
        Initial coordinates and velocities at t = 0 (default rest).
    params : dict, optional
        Parameter overrides, name -> scalar or (B,) array.
    record : {"summary", "all", "steady"}
        What is kept of the time history. "summary" (default): nothing but what the result
        reports (Poincare samples, harmonics and coefficients of the steady state, max |q|,
        final states), so memory grows with the outputs, not with the steps; "all": every
        ``decimate``-th step from t = 0 in ``t``, ``q``, ``qd``; "steady": the same from the end
        of the transient on.
    backend : {"auto", "numba", "numpy"}
        Engine: the compiled kernel ("auto" uses it when numba is available and the model's
        force kernel compiles) or the batched numpy loop.
    raise_on_divergence : bool
        Raise ConvergenceError (with the Simulation in ``partial``) if any trajectory diverged.
    store : bool, optional
        Older spelling of ``record``: True is "all", False is "summary".
    **settings
        The fields of :class:`NewmarkSettings` (beta, gamma, tol, max_iter, bound, decimate,
        max_harmonic, subharmonic, parallel, progress).

    Returns
    -------
    Simulation
    """
    from qvsym.codegen.loader import time_domain
    from qvsym.model.catalog import load_model

    opts = _settings(settings)
    if store is not None:
        record = "all" if store else "summary"
    model = load_model(model)
    tm = time_domain(model)
    plan = _plan(periods, steps_per_period, transient, record, opts)
    omega, q0, v0, p = _batch(model, omega, x0, v0, params, plan)
    raw, used, note = _dispatch(model, tm, plan, omega, q0, v0, p, backend, opts.progress, bool(opts.parallel))
    sim = _assemble(model, plan, omega, p, raw, used)
    if note:
        sim.messages.append(note)
    if raise_on_divergence and sim.diverged.any():
        raise ConvergenceError(f"{int(sim.diverged.sum())} of {sim.batch} trajectories diverged: "
                               f"{sim.messages[0]}", partial=sim)
    return sim


def integrate(model, omega, x0=None, v0=None, params=None, *, periods, steps_per_period=128,
              transient=0, max_harmonic=0, backend="auto", **settings) -> Simulation:
    """Summary-only Newmark run: Poincare samples, final states, max |q|, divergence.

    The same engine and arguments as :func:`simulate` (``record="summary"``), with no
    harmonics beyond the mean by default (``max_harmonic=0``), for sweeps, bifurcation
    diagrams and basins where B is large. A sweep continues from ``final_q``/``final_qd``
    (they are at a forcing phase of 0). Returns a :class:`Simulation` whose ``t``, ``q``,
    ``qd`` are empty.
    """
    return simulate(model, omega, periods=periods, steps_per_period=steps_per_period, x0=x0, v0=v0, params=params,
                    transient=transient, record="summary", max_harmonic=max_harmonic, backend=backend, **settings)


# ----------------------------------------------------------------------------- input checks

def _settings(settings):
    try:
        return NewmarkSettings(**settings)
    except TypeError:
        known = ", ".join(NewmarkSettings.__dataclass_fields__)
        bad = ", ".join(sorted(set(settings) - set(NewmarkSettings.__dataclass_fields__)))
        raise InputError(f"unknown simulate setting(s) {bad}; the settings are {known}") from None


def _int_arg(value, name, low):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"{name} must be an integer of at least {low}, got {value!r}")
    return int(value)


def _state(value, n, what):
    if value is None:
        return np.zeros((n, 1))
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full((n, 1), float(a))
    elif a.ndim == 1:
        if a.shape[0] == n:
            a = a[:, None]
        elif n == 1:
            a = a[None, :]
        else:
            raise InputError(f"{what} has {a.shape[0]} values; give one per coordinate ({n}) "
                             f"or an array of shape ({n}, B)")
    elif a.ndim != 2 or a.shape[0] != n:
        raise InputError(f"{what} must have shape ({n},) or ({n}, B), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what} must be finite")
    return a


def _plan(periods, steps_per_period, transient, record, opts):
    """The checked NewmarkPlan of a run."""
    periods = _int_arg(periods, "periods", 1)
    S = _int_arg(steps_per_period, "steps_per_period", 2)
    decimate = _int_arg(opts.decimate, "decimate", 1)
    subharmonic = _int_arg(opts.subharmonic, "subharmonic", 1)
    max_harmonic = min(10, (S * subharmonic - 1) // 2) if opts.max_harmonic is None else opts.max_harmonic
    max_harmonic = _int_arg(max_harmonic, "max_harmonic", 0)
    max_iter = _int_arg(opts.max_iter, "max_iter", 1)
    transient = periods // 2 if transient is None else _int_arg(transient, "transient", 0)
    if record not in RECORDS:
        raise InputError(f"unknown record {record!r}: use one of {', '.join(RECORDS)}")
    if transient >= periods:
        raise InputError(f"transient = {transient} must be below periods = {periods}")
    if periods - transient < subharmonic:
        raise InputError(f"need at least subharmonic = {subharmonic} periods after the transient")
    if 2 * max_harmonic >= S * subharmonic:
        raise InputError(f"max_harmonic = {max_harmonic} needs more than {2 * max_harmonic} "
                         f"steps per period of theta; raise steps_per_period")
    beta, gamma = float(opts.beta), float(opts.gamma)
    if not (0 < beta <= 0.5) or gamma < 0.5 or not math.isfinite(gamma):
        raise InputError(f"Newmark needs 0 < beta <= 1/2 and gamma >= 1/2, got beta={beta}, gamma={gamma}")
    tol = float(opts.tol)
    if not (0 < tol < 1):
        raise InputError(f"tol must be in (0, 1), got {tol}")
    bound = 1e6 if opts.bound is None else float(opts.bound)
    if not bound > 0:
        raise InputError(f"bound must be positive, got {bound}")
    return NewmarkPlan(S, periods, transient, beta, gamma, bound, tol, max_iter, decimate, record, max_harmonic,
                       subharmonic)


def _batch(model, omega, x0, v0, params, plan):
    """(omega (B,), q0 (n, B), v0 (n, B), p (P, B)) of a run, broadcast and checked."""
    n = model.n_dof
    om = np.atleast_1d(np.asarray(omega, dtype=float))
    if om.ndim != 1:
        raise InputError(f"omega must be a scalar or a 1-D array, got shape {om.shape}")
    if not np.all(np.isfinite(om)) or np.any(om <= 0):
        raise InputError("omega must be positive and finite (rad/s)")
    q0 = _state(x0, n, "x0")
    v0 = _state(v0, n, "v0")
    names = model.parameter_names
    base = np.array(model.parameter_vector(), dtype=float)
    cols = {}
    for name, value in (params or {}).items():
        if name not in names:
            raise InputError(f"unknown parameter {name!r}; the model has {', '.join(names)}")
        a = np.atleast_1d(np.asarray(value, dtype=float))
        if a.ndim != 1 or not np.all(np.isfinite(a)):
            raise InputError(f"parameter {name} must be a finite scalar or 1-D array")
        cols[name] = a
    try:
        B = np.broadcast_shapes(om.shape, q0.shape[1:], v0.shape[1:], *[a.shape for a in cols.values()])[0]
    except ValueError:
        raise InputError("omega, x0, v0 and parameter arrays have incompatible batch sizes "
                         f"({om.shape[0]}, {q0.shape[1]}, {v0.shape[1]}, "
                         f"{', '.join(str(a.shape[0]) for a in cols.values())})") from None
    p = np.repeat(base[:, None], B, axis=1)
    for name, a in cols.items():
        p[names.index(name)] = np.broadcast_to(a, (B,))
    gigabytes = plan.n_stored * B * (2 * n + 1) * 8 / 1e9
    if gigabytes > MAX_STORE_GB:
        raise InputError(f"recording {plan.n_stored} samples of {B} trajectories needs {gigabytes:.1f} GB; "
                         f"raise decimate, or record='steady' or 'summary'")
    return (np.array(np.broadcast_to(om, (B,))), np.array(np.broadcast_to(q0, (n, B))),
            np.array(np.broadcast_to(v0, (n, B))), p)


# ----------------------------------------------------------------------------- engines

def _dispatch(model, tm, plan, omega, q0, v0, p, backend, progress, parallel=False):
    if backend not in BACKENDS:
        raise InputError(f"unknown backend {backend!r}: use one of {', '.join(BACKENDS)}")
    if backend in ("auto", "numba"):
        from qvsym.time import kernel as newmark_kernel

        kernel, why = newmark_kernel.get_kernel(model, tm, parallel=parallel)
        if kernel is not None:
            return newmark_kernel.run(kernel, tm, plan, omega, q0, v0, p), "numba", None
        if backend == "numba":
            raise InputError(f"the numba backend is unavailable: {why}; use backend='numpy'")
        log.debug("qvsym: numpy Newmark engine (%s)", why)
        note = f"numpy engine used: {why}"
    else:
        note = None
    return _run_numpy(tm, plan, omega, q0, v0, p, progress), "numpy", note


def _run_numpy(tm, plan, omega, q0, v0, p, progress=False):
    """The batched numpy engine: all live trajectories advance together, step by step."""
    run = _NumpyRun(tm, plan, omega, q0, v0, p)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=plan.total_steps, desc="Newmark", unit="step", leave=False)
    for s in range(1, plan.total_steps + 1):
        run.step(s)
        if run.alive.size == 0:
            break
        run.record(s)
        if bar is not None and s % 64 == 0:
            bar.update(64)
    if bar is not None:
        bar.close()
    return run.finish(q0)


class _NumpyRun:
    """State of the numpy engine: the live trajectories, their Newmark state and the
    accumulated outputs (the arrays of :func:`qvsym.time.plan.empty_outputs`)."""

    def __init__(self, tm, plan, omega, q0, v0, p):
        n, B = q0.shape
        self.tm, self.plan = tm, plan
        self.out = empty_outputs(n, B, plan)
        self.cos_t, self.sin_t = plan.trig_table()
        self.alive = np.arange(B)
        self.q, self.v = q0.copy(), v0.copy()
        self.w, self.p = omega.copy(), p.copy()
        S, beta, gamma = plan.steps_per_period, plan.beta, plan.gamma
        self.dt = 2 * np.pi / (self.w * S)
        self.M = tm.mass(self.p)
        f = tm.force(self.q, self.v, np.zeros(B), self.w, self.p)
        self.a = _solve(self.M, -f)
        self.c0 = 1.0 / (beta * self.dt * self.dt)
        self.c1 = gamma / (beta * self.dt)
        # the DFT window summed by phase j = s mod vS (one add per step); the DFT of these sums
        # at the end (finish) equals the DFT of the samples, with fewer roundings. Without
        # harmonics (H = 0: the mean only) one bin, so a large batch needs no (n, vS, B) array
        self.bins = np.zeros((n, plan.subharmonic * plan.steps_per_period if plan.max_harmonic else 1, B))
        self.mx = np.zeros((n, B))
        self.iters = self.steps = 0
        self.record(0)

    def step(self, s):
        """Advance every live trajectory to step s; retire the ones that fail."""
        plan, beta, gamma = self.plan, self.plan.beta, self.plan.gamma
        q, v, a, dt, c0 = self.q, self.v, self.a, self.dt, self.c0
        qs = q + dt * v + (dt * dt * (0.5 - beta)) * a
        vs = v + (dt * (1 - gamma)) * a
        qn, conv = self._newton(q + dt * v + 0.5 * dt * dt * a, qs, vs, s * dt)  # predictor: constant acceleration
        an = (qn - qs) * c0
        vn = vs + (gamma * dt) * an
        self.q, self.v, self.a = qn, vn, an
        self.steps += qn.shape[1]
        finite = np.all(np.isfinite(qn), axis=0) & np.all(np.isfinite(vn), axis=0)
        code = np.where(~finite, NONFINITE, np.where(~conv, NEWTON,
                        np.where(np.max(np.abs(np.where(finite, qn, 0.0)), axis=0) > plan.bound, BOUND, OK)))
        if s > plan.transient * plan.steps_per_period:
            self.mx = np.maximum(self.mx, np.abs(qn))
        if np.any(code != OK):
            self._retire(s, code)

    def _newton(self, qn, qs, vs, t):
        """Newton on the step equation from the predictor ``qn``; returns (q, converged)."""
        plan, tm, gamma = self.plan, self.tm, self.plan.gamma
        n = qn.shape[0]
        conv = np.zeros(qn.shape[1], dtype=bool)
        act = None  # indices still iterating (None: all of them, no gathering)
        for _ in range(plan.max_iter):
            if act is None:
                qa, qsa, vsa, c0a, c1a, dta, wa, pa, Ma, ta = qn, qs, vs, self.c0, self.c1, self.dt, self.w, self.p, \
                    self.M, t
            else:
                qa, qsa, vsa = qn[:, act], qs[:, act], vs[:, act]
                c0a, c1a, dta, wa, ta = self.c0[act], self.c1[act], self.dt[act], self.w[act], t[act]
                pa, Ma = self.p[:, act], self.M[..., act]
            an = (qa - qsa) * c0a
            vn = vsa + (gamma * dta) * an
            f, K, C = tm.force_and_tangents(qa, vn, ta, wa, pa)
            r = np.einsum("ijb,jb->ib", Ma, an) + f if n > 1 else Ma[0] * an + f
            dq = _solve(K + c1a * C + c0a * Ma, -r)
            qa = qa + dq
            self.iters += qa.shape[1]
            scale = np.max(np.abs(qa), axis=0) + dta * np.max(np.abs(vn), axis=0)
            ok = np.max(np.abs(dq), axis=0) <= plan.tol * scale
            # a NaN stops only its own trajectory (reported as non-finite / Newton failure)
            done = ok | ~np.all(np.isfinite(dq), axis=0)
            if act is None:
                qn, conv, act = qa, ok, np.flatnonzero(~done)
            else:
                qn[:, act] = qa
                conv[act] = ok
                act = act[~done]
            if act.size == 0:
                break
        return qn, conv

    def _retire(self, s, code):
        bad = code != OK
        gone = self.alive[bad]
        self.out["fail_step"][gone] = s
        self.out["failure"][gone] = code[bad]
        self.out["max_abs"][:, gone] = np.nan
        keep = ~bad
        self.alive = self.alive[keep]
        for name in ("q", "v", "a", "w", "p", "dt", "c0", "c1", "M", "bins", "mx"):
            setattr(self, name, getattr(self, name)[..., keep])

    def record(self, s):
        """The DFT phase sums, the dense history and the Poincare samples at step s."""
        plan, out, q = self.plan, self.out, self.q
        S, n = plan.steps_per_period, q.shape[0]
        dft_first = plan.dft_start * S
        if dft_first <= s < dft_first + (plan.periods - plan.dft_start) * S:
            self.bins[:, s % (plan.subharmonic * S) if plan.max_harmonic else 0] += q
        if plan.store and s >= plan.store_first and (s - plan.store_first) % plan.decimate == 0:
            k = (s - plan.store_first) // plan.decimate
            out["dense_q"][:, k, self.alive] = q
            out["dense_qd"][:, k, self.alive] = self.v
        if s % S == 0 and s >= plan.transient * S:
            k = s // S - plan.transient
            out["poincare"][:n, k, self.alive] = q
            out["poincare"][n:, k, self.alive] = self.v

    def finish(self, q0):
        """The raw output dict (coefficients scaled, final states)."""
        plan, out, alive = self.plan, self.out, self.alive
        H, B = plan.max_harmonic, q0.shape[1]
        n_dft = (plan.periods - plan.dft_start) * plan.steps_per_period
        coef = np.zeros((q0.shape[0], 2 * H + 1, alive.size))
        for j in range(self.bins.shape[1]):  # the order of the kernel's sum, phase by phase
            bj = self.bins[:, j]
            coef[:, 0] += bj
            if H:
                coef[:, 1::2] += bj[:, None, :] * self.cos_t[j, 1:, None]
                coef[:, 2::2] += bj[:, None, :] * self.sin_t[j, 1:, None]
        scale = np.full(2 * H + 1, 2.0 / n_dft)
        scale[0] = 1.0 / n_dft
        out["coef"][:, :, alive] = coef * scale[None, :, None]
        out["coef"][:, :, np.setdiff1d(np.arange(B), alive)] = np.nan
        out["max_abs"][:, alive] = self.mx
        out["q"][:, alive] = self.q
        out["qd"][:, alive] = self.v
        out["iterations"] = self.iters
        out["steps"] = self.steps
        return out


def _solve(A, b):
    """Solve A x = b for stacked small systems: A (n, n, B), b (n, B)."""
    if A.shape[0] == 1:
        return b / A[0]
    return np.linalg.solve(np.moveaxis(A, -1, 0), np.moveaxis(b, -1, 0)[..., None])[..., 0].T


# ----------------------------------------------------------------------------- results

#: Fewer steps than this per period of the highest harmonic that matters lose accuracy:
#: average acceleration then errs by more than 0.8 % in that harmonic's period
#: (docs/references.md: T_b/T = 1.008171 at dt/T = 0.05).
MIN_STEPS_PER_HARMONIC = 20


def step_warning(amplitudes, steps_per_period, subharmonic=1, significant=1e-3):
    """A warning text when the step is too large for the response, else None.

    ``amplitudes`` (n, Hmax + 1, B) are the steady-state harmonic amplitudes at k w / v. The
    highest harmonic k whose amplitude exceeds ``significant`` times the largest one has
    S v / k steps per period; below :data:`MIN_STEPS_PER_HARMONIC` accuracy is lost.
    """
    amp = np.nan_to_num(np.asarray(amplitudes, dtype=float)[:, 1:], nan=0.0)  # diverged runs: no content
    S = int(steps_per_period) * int(subharmonic)
    if amp.shape[1] == 0:
        return (f"{steps_per_period} steps per forcing period lose accuracy even for the fundamental; use at least "
                f"{MIN_STEPS_PER_HARMONIC}") if S < MIN_STEPS_PER_HARMONIC else None
    ref = np.max(amp, axis=(0, 1))                                 # (B,)
    big = (amp > significant * ref[None, None, :]) & (ref[None, None, :] > 0)
    k = np.arange(1, amp.shape[1] + 1)
    kmax = np.max(np.where(big.any(axis=0), k[:, None], 0), axis=0)  # (B,)
    worst = int(kmax.max()) if kmax.size else 0
    if worst == 0 or S / worst >= MIN_STEPS_PER_HARMONIC:
        return None
    order = f"{worst}/{subharmonic}" if subharmonic > 1 else str(worst)
    return (f"accuracy lost: harmonic {order} of the exciter frequency carries more than {significant:g} of the "
            f"response but gets only {S / worst:.1f} steps per its period; use steps_per_period >= "
            f"{int(np.ceil(MIN_STEPS_PER_HARMONIC * worst / subharmonic))}")


def _assemble(model, plan, omega, p, raw, backend):
    n, B = raw["q"].shape
    S = plan.steps_per_period
    dt = 2 * np.pi / (omega * S)
    fail = raw["fail_step"]
    diverged = fail >= 0
    dtime = np.where(diverged, fail * dt, np.nan)
    poincare = raw["poincare"]
    messages = []
    for b in np.flatnonzero(diverged):
        s = int(fail[b])
        messages.append(f"trajectory {b} (omega = {omega[b]:.6g} rad/s) diverged at t = {s * dt[b]:.6g} s "
                        f"(period {s / S:.2f}): {_REASONS[int(raw['failure'][b])]}")
        kk = np.arange(poincare.shape[1])
        poincare[:, (kk + plan.transient) * S >= s, b] = np.nan
        if plan.store:
            dense = plan.store_first + np.arange(plan.n_stored) * plan.decimate >= s
            raw["dense_q"][:, dense, b] = np.nan
            raw["dense_qd"][:, dense, b] = np.nan
    coef = raw["coef"]
    H = plan.max_harmonic
    amp = np.empty((n, H + 1, B))
    amp[:, 0] = np.abs(coef[:, 0])
    amp[:, 1:] = np.hypot(coef[:, 1::2], coef[:, 2::2])
    if plan.store:
        t = (plan.store_first + np.arange(plan.n_stored) * plan.decimate)[:, None] * dt[None, :]
    else:
        t = np.zeros((0, B))
    for arr in (raw["q"], raw["qd"], raw["max_abs"], amp, coef):
        arr[..., diverged] = np.nan
    # the harmonics are those of a steady periodic response only: judge the step on
    # trajectories whose Poincare samples repeat with the period v
    pc = np.nan_to_num(poincare[:, -min(poincare.shape[1], 17):])
    scale = np.max(np.abs(pc), axis=(0, 1)) if pc.size else np.ones(B)
    periodic = np.zeros(B, dtype=bool)
    for lag in range(1, min(8, pc.shape[1] - 1) + 1):   # period-1 .. period-8 responses
        spread = np.max(np.abs(pc[:, lag:] - pc[:, :-lag]), axis=(0, 1))
        periodic |= spread <= 1e-3 * np.maximum(scale, 1e-300)
    periodic &= ~diverged
    warning = step_warning(amp[..., periodic], S, plan.subharmonic) if np.any(periodic) else None
    if warning:
        log.warning("qvsym: %s", warning)
        messages.append(warning)
    return Simulation(model=model, omega=omega, params=p, steps_per_period=S, periods=plan.periods,
                      transient=plan.transient, beta=plan.beta, gamma=plan.gamma, t=t,
                      q=raw["dense_q"], qd=raw["dense_qd"], poincare=poincare, harmonics=amp,
                      coefficients=coef, subharmonic=plan.subharmonic, max_abs=raw["max_abs"],
                      final_q=raw["q"], final_qd=raw["qd"], diverged=diverged, diverged_time=dtime,
                      failure=raw["failure"], newton_iterations=int(raw["iterations"]),
                      steps=int(raw["steps"]), backend=backend, messages=messages)
