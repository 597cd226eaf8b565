"""IHBM verified by Newmark: the periodic solutions of a frequency-response curve, integrated.

:func:`verify` traces the FRC (or takes one), picks points on every stable branch (the located
peaks, points spread along each branch and, for every multi-valued range, one frequency with
a point on each coexisting stable branch),
starts a Newmark run on each from the harmonic-balance state at t = 0, integrates until the
start-up mismatch has decayed, and compares the steady-state harmonic amplitudes, the
Fourier coefficients (phase included) and max |q| with the IHBM solution.

The gap has two sources: the time step (Newmark's period error is O(dt^2), about
(w dt)^2 / 12) and the harmonic truncation H of the IHBM solution. :func:`refinement`
measures the gap at one point for a sequence of steps per period: it falls 4x per halving of
dt until it reaches the truncation floor of H.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields

__all__ = ["Verification", "Refinement", "verify", "sample_points", "output_errors"]

#: documented agreement at S = 512 steps per period and H = 7 (relative, see Verification)
TOLERANCE = 1e-3


@dataclass(frozen=True)
class Refinement:
    """Gap between Newmark and IHBM at one point for several steps per period.

    ``error`` (len(steps_per_period),) is the relative coefficient error (see
    :class:`Verification`); ``order`` the observed orders log2(e(S) / e(2 S)) between
    successive entries when S doubles (2 means dt^2). ``floors`` maps a lower H' to the
    coefficient errors of the same Newmark runs against the H' solution at the same point:
    they fall as dt^2 until they level off at the truncation error of H'."""

    omega: float
    branch: int
    harmonics: int
    steps_per_period: tuple
    error: np.ndarray
    max_abs_error: np.ndarray
    floors: dict = field(default_factory=dict)

    @property
    def order(self) -> np.ndarray:
        S = np.asarray(self.steps_per_period, dtype=float)
        return np.log(self.error[:-1] / self.error[1:]) / np.log(S[1:] / S[:-1])

    def to_json(self):
        return {"omega": self.omega, "branch": self.branch, "harmonics": self.harmonics,
                "steps_per_period": list(self.steps_per_period), "error": self.error.tolist(),
                "max_abs_error": self.max_abs_error.tolist(), "order": self.order.tolist(),
                "floors": {str(h): e.tolist() for h, e in self.floors.items()}}


@dataclass(frozen=True)
class Verification(StatusMixin):
    """Newmark against IHBM at K points of a frequency-response curve.

    Attributes
    ----------
    curve : Curve
        The IHBM curve (H = ``harmonics``).
    omega : ndarray, shape (K,)
        Frequencies of the checked points (rad/s).
    branch : ndarray of int, shape (K,)
        Index of the stable branch (contiguous stable part of the curve) of each point.
    Q : ndarray, shape (N, K)
        IHBM solutions.
    hb_harmonics, newmark_harmonics : ndarray, shape (K, H + 1)
        Amplitudes of harmonics k = 0..H of ``dof`` (k = 0 is |mean|).
    hb_max_abs, newmark_max_abs : ndarray, shape (K,)
        max |q_dof(t)| over a period.
    harmonic_error : ndarray, shape (K,)
        max_k |a_k(Newmark) - a_k(IHBM)| / a_1(IHBM) (amplitude of the fundamental as scale).
    coefficient_error : ndarray, shape (K,)
        ||Q(Newmark) - Q(IHBM)||_inf / max_k a_k(IHBM) over all DOFs, cosine and sine parts,
        so phase errors count too.
    max_abs_error : ndarray, shape (K,)
        |max|q|(Newmark) - max|q|(IHBM)| / max|q|(IHBM).
    diverged : ndarray of bool, shape (K,)
        The Newmark run left the branch (diverged or jumped: coefficient error above 10 %).
    steps_per_period, periods, transient : int
        The Newmark settings.
    tolerance : float
        Each of the three errors must stay below it for a point to pass.
    refinement : Refinement or None
    point_steps : ndarray of int, shape (K,)
        Steps per period of the Newmark run each point's errors come from: ``steps_per_period``,
        or more where the gap at ``steps_per_period`` fell as dt^2 when the step was halved
        (see :func:`verify`, ``max_steps_per_period``).
    output_error : dict name -> ndarray (K,)
        For every output of the model: max_k |O_k(Newmark) - O_k(IHBM)| / max_k |O_k(IHBM)| over
        the cosine and sine coefficients k = 0..H (closed-form IHBM output harmonics against
        those of the Newmark run's Fourier coefficients). Reported, not part of ``passed``.
    """

    curve: object = field(repr=False)
    harmonics: int
    dof: int
    omega: np.ndarray
    branch: np.ndarray
    Q: np.ndarray = field(repr=False)
    hb_harmonics: np.ndarray = field(repr=False)
    newmark_harmonics: np.ndarray = field(repr=False)
    hb_max_abs: np.ndarray
    newmark_max_abs: np.ndarray
    harmonic_error: np.ndarray
    coefficient_error: np.ndarray
    max_abs_error: np.ndarray
    diverged: np.ndarray
    steps_per_period: int
    periods: int
    transient: int
    tolerance: float
    refinement: Refinement | None = None
    notes: list = field(default_factory=list)
    output_error: dict = field(default_factory=dict)
    point_steps: np.ndarray | None = None

    def __post_init__(self):
        if self.point_steps is None:
            object.__setattr__(self, "point_steps", np.full(np.shape(self.omega), int(self.steps_per_period)))

    @property
    def model(self):
        """The Model of the verified curve."""
        return self.curve.model

    @property
    def status(self) -> int:
        """PARTIAL when some Newmark runs diverged, else COMPLETE (agreement is :attr:`passed`)."""
        return PARTIAL if np.any(self.diverged) else COMPLETE

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.diverged))
        if count:
            return f"{count} of {self.diverged.size} Newmark runs diverged"
        return f"complete: {int(self.passed.sum())} of {self.passed.size} points agree"

    @property
    def errors(self) -> np.ndarray:
        """Worst of the three relative errors per point, shape (K,)."""
        return np.maximum.reduce([self.harmonic_error, self.coefficient_error, self.max_abs_error])

    @property
    def passed(self) -> np.ndarray:
        """Point-wise agreement within ``tolerance``, shape (K,) bool."""
        return ~self.diverged & (self.errors <= self.tolerance)

    def table(self, hz=False) -> str:
        """A text table, one line per point (frequencies in rad/s, or Hz with ``hz``)."""
        name = self.curve.layout.coordinates[self.dof]
        per = 2 * np.pi if hz else 1.0
        column, unit = ("f (Hz)", "Hz") if hz else ("omega", "rad/s")
        lines = [f"IHBM (H = {self.harmonics}) vs Newmark (S = {self.steps_per_period} steps/period, "
                 f"{self.periods} periods, last {self.periods - self.transient} for the DFT), dof {name}",
                 f"{column:>10s} {'branch':>6s} {'a1 IHBM':>11s} {'a1 Newmark':>11s} {'max|q| IHBM':>12s} "
                 f"{'max|q| NM':>12s} {'harm err':>9s} {'coef err':>9s} {'max err':>9s}  ok   S"]
        for j in range(self.omega.size):
            lines.append(f"{self.omega[j] / per:10.5f} {self.branch[j]:6d} {self.hb_harmonics[j, 1]:11.5e} "
                         f"{self.newmark_harmonics[j, 1]:11.5e} {self.hb_max_abs[j]:12.5e} "
                         f"{self.newmark_max_abs[j]:12.5e} {self.harmonic_error[j]:9.2e} "
                         f"{self.coefficient_error[j]:9.2e} {self.max_abs_error[j]:9.2e}  "
                         f"{'yes' if self.passed[j] else 'NO ':3s} {int(self.point_steps[j]):4d}")
        lines.append(f"{int(self.passed.sum())} of {self.omega.size} points agree within {self.tolerance:g}")
        for name, err in self.output_error.items():
            lines.append(f"output {name}: largest relative harmonic difference {np.nanmax(err):.2e}")
        lines += [f"note: {m}" for m in self.notes]
        if self.refinement is not None:
            r = self.refinement
            lines.append(f"refinement at {'f' if hz else 'omega'} = {r.omega / per:.5f} {unit} (branch {r.branch}):")
            extra = "".join(f"  H={h} coef err" for h in r.floors)
            lines.append(f"  {'S':>5s}  H={r.harmonics} coef err  order  max err{extra}")
            for j, S in enumerate(r.steps_per_period):
                order = f"{r.order[j - 1]:5.2f}" if j else "     "
                fl = "".join(f"  {e[j]:14.3e}" for e in r.floors.values())
                lines.append(f"  {S:5d}  {r.error[j]:14.3e}  {order}  {r.max_abs_error[j]:7.1e}{fl}")
        return "\n".join(lines)

    def table_columns(self) -> dict:
        """The rows of :meth:`table` as columns (name -> array (K,)), for ``verify --csv``."""
        cols = {"omega": self.omega, "branch": self.branch}
        for who, amp in (("hb", self.hb_harmonics), ("newmark", self.newmark_harmonics)):
            for k in range(amp.shape[1]):
                cols[f"{who}_a{k}"] = amp[:, k]
        cols.update(hb_max_abs=self.hb_max_abs, newmark_max_abs=self.newmark_max_abs,
                    harmonic_error=self.harmonic_error, coefficient_error=self.coefficient_error,
                    max_abs_error=self.max_abs_error, diverged=self.diverged, passed=self.passed,
                    steps_per_period=self.point_steps)
        return cols

    def to_dataframe(self):
        """The checked points as a pandas DataFrame (pandas is imported only here)."""
        try:
            import pandas as pd
        except ImportError:
            raise InputError("to_dataframe needs pandas: pip install pandas") from None
        return pd.DataFrame(self.table_columns())

    def to_json(self):
        """Plain data (lists) for ``qvsym verify --json``."""
        out = {
            "model": self.curve.model.name,
            **status_fields(self),
            "params": dict(self.curve.model.params),
            "harmonics_order": self.harmonics,
            "dof": self.curve.layout.coordinates[self.dof],
            "steps_per_period": self.steps_per_period,
            "periods": self.periods,
            "transient": self.transient,
            "tolerance": self.tolerance,
            "points": [
                {"omega": float(self.omega[j]), "branch": int(self.branch[j]),
                 "hb_harmonics": self.hb_harmonics[j].tolist(),
                 "newmark_harmonics": self.newmark_harmonics[j].tolist(),
                 "hb_max_abs": float(self.hb_max_abs[j]), "newmark_max_abs": float(self.newmark_max_abs[j]),
                 "harmonic_error": float(self.harmonic_error[j]),
                 "coefficient_error": float(self.coefficient_error[j]),
                 "max_abs_error": float(self.max_abs_error[j]),
                 "diverged": bool(self.diverged[j]), "passed": bool(self.passed[j]),
                 "steps_per_period": int(self.point_steps[j])}
                for j in range(self.omega.size)],
            "passed": bool(self.passed.all()),
            "output_error": {n: e.tolist() for n, e in self.output_error.items()},
            "notes": list(self.notes),
            "frc": self.curve.to_json(self.dof),
        }
        if self.refinement is not None:
            out["refinement"] = self.refinement.to_json()
        return out

    def plot(self, ax=None, *, hz=False):
        """The FRC (stable solid, unstable dashed, bifurcations) with the Newmark max |q| overlaid
        (against the frequency in Hz with ``hz``)."""
        from qvsym.plotting.studies import plot_verification

        return plot_verification(self, ax=ax, hz=hz)


def stable_branches(curve):
    """Index ranges (start, stop) of the contiguous stable parts of ``curve``."""
    stable = np.asarray(curve.stable, dtype=bool)
    out, start = [], None
    for i, s in enumerate(np.append(stable, False)):
        if s and start is None:
            start = i
        elif not s and start is not None:
            out.append((start, i))
            start = None
    return out


def sample_points(curve, per_branch=3, margin=0.1, peaks=True, samples=None):
    """Points to check: (omega (K,), Q (N, K), branch (K,)).

    - every located peak of ``curve.peaks`` that lies on a stable branch (the resonances:
      the primary one in a1, super-harmonic ones in a2, a3), when ``peaks``;
    - ``per_branch`` points evenly spread over the interior of each stable branch (``margin``
      of its frequency span kept away from its ends, where steady state is slow to reach);
    - for every multi-valued range (two stable branches that coexist in frequency), one
      common frequency in the middle of the overlap with a point on each of the branches.

    ``samples``: AFT phases per period of the curve's system (method "aft" only)."""
    from qvsym.hb.frc import solve_at
    from qvsym.hb.system import harmonic_system

    branches = [b for b in stable_branches(curve) if b[1] - b[0] >= 2]
    if not branches:
        raise InputError("the curve has no stable branch to verify")
    system = harmonic_system(curve.model, curve.harmonics, curve.subharmonic, curve.method, samples)
    w = np.asarray(curve.omega)
    omegas, Qs, ids = [], [], []

    def add(wj, Qj, bi):
        if not any(i == bi and abs(o - wj) <= 1e-9 * abs(wj) for o, i in zip(omegas, ids)):
            omegas.append(float(wj))
            Qs.append(np.asarray(Qj, dtype=float))
            ids.append(bi)

    def at(bi, target):
        i0, i1 = branches[bi]
        seg = w[i0:i1]
        j = i0 + int(np.argmin(np.abs(seg - target)))
        if abs(w[j] - target) <= 1e-12 * abs(target):
            return w[j], curve.Q[:, j]
        return target, solve_at(system, curve.Q[:, j], target)

    if peaks:
        for pk in curve.peaks:
            for bi, (i0, i1) in enumerate(branches):
                if i0 <= pk.index < i1:   # a peak just before a fold: its left neighbour is stable
                    add(pk.omega, pk.Q, bi)
    for bi, (i0, i1) in enumerate(branches):
        lo, hi = w[i0:i1].min(), w[i0:i1].max()
        d = margin * (hi - lo)
        for target in np.linspace(lo + d, hi - d, per_branch):
            add(*at(bi, target), bi)
    for a in range(len(branches)):   # every multi-valued range: a point on both branches
        for b in range(a + 1, len(branches)):
            ra = w[branches[a][0]:branches[a][1]]
            rb = w[branches[b][0]:branches[b][1]]
            lo, hi = max(ra.min(), rb.min()), min(ra.max(), rb.max())
            if hi > lo:
                target = 0.5 * (lo + hi)
                for bi in (a, b):
                    add(*at(bi, target), bi)
    order = np.argsort(omegas, kind="stable")
    return np.asarray(omegas)[order], np.stack(Qs, axis=1)[:, order], np.asarray(ids)[order]


def initial_state(layout, Q, omega):
    """q(0), q'(0) of the harmonic-balance solutions Q (N, K) at frequencies omega (K,): (n, K) each."""
    q0 = layout.synthesize(Q, np.zeros(1))[:, 0]
    v0 = layout.synthesize(Q, np.zeros(1), derivative=1)[:, 0] * (np.asarray(omega) / layout.subharmonic)
    return q0, v0


def _compare(curve, dof, Q, omega, sim):
    """Relative errors of a Simulation (batch over the points) against Q (N, K)."""
    from qvsym.hb.curve import max_abs

    layout = curve.layout
    i = layout.dof(dof)
    H = curve.harmonics
    hb_amp = layout.amplitudes(Q, i).T  # (K, H + 1)
    nm_amp = sim.harmonics[i, : H + 1].T
    hb_max = max_abs(layout, Q, i)
    nm_max = sim.max_abs[i]
    # Newmark coefficients rearranged into the IHBM layout [Q0 (n), Qc1 (n), Qs1 (n), ...]
    n = layout.n_dof
    Qnm = np.empty_like(Q)
    for k in range(2 * H + 1):
        Qnm[k * n:(k + 1) * n] = sim.coefficients[:, k]
    scale = np.max(np.abs(layout.amplitudes(Q, i)), axis=0)
    harm = np.max(np.abs(nm_amp - hb_amp), axis=1) / hb_amp[:, 1]
    coef = np.max(np.abs(Qnm - Q), axis=0) / scale
    mx = np.abs(nm_max - hb_max) / hb_max
    return hb_amp, nm_amp, hb_max, nm_max, harm, coef, mx


def _run(curve, Q, omega, steps_per_period, periods, transient, backend="auto"):
    from qvsym.time.newmark import simulate

    q0, v0 = initial_state(curve.layout, Q, omega)
    return simulate(curve.model, omega, periods=periods, steps_per_period=steps_per_period, x0=q0, v0=v0,
                    transient=transient, store=False, max_harmonic=curve.harmonics,
                    subharmonic=curve.subharmonic, backend=backend)


def verify(model, omega=None, harmonics=7, subharmonic=1, curve=None, dof=0, per_branch=3,
           steps_per_period=512, periods=None, transient=None, tolerance=TOLERANCE, refine=True,
           refine_steps=(64, 128, 256, 512, 1024, 2048, 4096), floor_harmonics=(1, 3),
           backend="auto", method="auto", samples=None, peaks=True,
           max_steps_per_period=None) -> Verification:
    """Check an IHBM frequency-response curve against Newmark integration.

    Parameters
    ----------
    model : Model or str
    omega : (float, float)
        Frequency range (rad/s) of the FRC (ignored when ``curve`` is given).
    harmonics, subharmonic : int
        H and v of the IHBM curve.
    curve : Curve, optional
        A precomputed frequency-response curve (its model, H and v are used).
    dof : int or str
        DOF whose amplitudes and max |q| are compared (the coefficients of all DOFs are).
    per_branch : int
        Points per stable branch (plus the located peaks and the coexisting-branch points,
        see :func:`sample_points`).
    steps_per_period : int
        Newmark steps per forcing period (the tolerance is documented at 512).
    max_steps_per_period : int, optional
        A point that misses the tolerance at ``steps_per_period`` is run again with twice
        the steps, while its gap keeps falling at least 2.5x per halving of dt (Newmark's
        O(dt^2) period error: near a fold, where the response is most sensitive to phase,
        512 steps per period can be too few) and up to this many steps (default 4x
        ``steps_per_period``; equal to it: no reruns). A gap that does not fall is not a
        time-step error and is reported at ``steps_per_period``.
    periods, transient : int, optional
        Periods integrated and discarded before the DFT; by default the transient lets the
        start-up mismatch decay by 1e-6 at the model's slowest linear damping rate (at
        least 20 periods), followed by 40 v periods for the DFT.
    tolerance : float
        Relative agreement required of each point (default 1e-3).
    refine : bool
        Add a :class:`Refinement` study at the coexisting-branch point (or the first point).
    refine_steps : tuple of int
        Steps per period of the refinement study.
    floor_harmonics : tuple of int
        Lower H' whose truncation floors the refinement study also shows (multiplied by v
        for a subharmonic curve, so that the forcing harmonic stays in the ansatz).
    backend : {"auto", "numba", "numpy"}
        Newmark engine.
    method : {"auto", "closed-form", "piecewise", "aft"}
        Residual of the IHBM curve traced here (a given ``curve`` keeps its own).
    samples : int, optional
        AFT phases per period (method "aft"; pass it with an AFT ``curve`` too).
    peaks : bool
        Check the located peaks (resonances) of the curve that lie on stable branches.

    Returns
    -------
    Verification
    """
    from qvsym.hb.frc import frc
    from qvsym.model.catalog import load_model

    if curve is None:
        if omega is None:
            raise InputError("give the frequency range omega=(lo, hi) or a curve")
        curve = frc(load_model(model), omega=omega, harmonics=harmonics, subharmonic=subharmonic, method=method,
                    samples=samples)
    if curve.parameter is not None:
        raise InputError("verify works on frequency-response curves, not on parameter continuations")
    harmonics = curve.harmonics
    dof = curve.layout.dof(dof)
    if 2 * harmonics >= steps_per_period * curve.subharmonic:
        raise InputError(f"steps_per_period = {steps_per_period} is too few for H = {harmonics}")
    omegas, Q, branch = sample_points(curve, per_branch, peaks=peaks, samples=samples)
    if periods is None:
        periods, transient = _default_periods(curve, omegas, transient)
    elif transient is None:
        transient = periods // 2
    top = 4 * steps_per_period if max_steps_per_period is None else int(max_steps_per_period)
    if top < steps_per_period:
        raise InputError(f"max_steps_per_period = {top} is below steps_per_period = {steps_per_period}")
    sim = _run(curve, Q, omegas, steps_per_period, periods, transient, backend)
    hb_amp, nm_amp, hb_max, nm_max, harm, coef, mx = _compare(curve, dof, Q, omegas, sim)
    diverged = sim.diverged | ~(coef < 0.1)
    notes = list(sim.messages)
    outputs = output_errors(curve, Q, omegas, sim)
    steps = np.full(omegas.size, int(steps_per_period))
    cols = {"nm_amp": nm_amp, "nm_max": nm_max, "harm": harm, "coef": coef, "mx": mx}  # updated in place
    _rerun_finer(curve, dof, Q, omegas, cols, outputs, steps, ~diverged, (periods, transient, backend),
                 tolerance, top, notes)
    for j in np.flatnonzero(~sim.diverged & ~(coef < 0.1)):
        notes.append(f"the run from omega = {omegas[j]:.6g} rad/s (branch {branch[j]}) left the IHBM orbit "
                     f"(coefficient error {coef[j]:.2g}): that solution is not an attractor of the equations")
    ref = None
    if refine:
        ref = _refinement(curve, dof, Q, omegas, branch, periods, transient, refine_steps, floor_harmonics,
                          backend, samples, notes)
    return Verification(curve=curve, harmonics=harmonics, dof=dof, omega=omegas, branch=branch, Q=Q,
                        hb_harmonics=hb_amp, newmark_harmonics=nm_amp, hb_max_abs=hb_max,
                        newmark_max_abs=nm_max, harmonic_error=harm, coefficient_error=coef,
                        max_abs_error=mx, diverged=diverged, steps_per_period=int(steps_per_period),
                        periods=int(periods), transient=int(transient), tolerance=float(tolerance),
                        refinement=ref, notes=notes, output_error=outputs, point_steps=steps)


#: a rerun with twice the steps per period must cut the gap at least this much to count as dt^2
DT2_FALL = 2.5


def _rerun_finer(curve, dof, Q, omegas, cols, outputs, steps, candidates, run, tolerance, top, notes):
    """Run the points that miss ``tolerance`` again with doubled steps per period while their
    gap falls as dt^2 (at least DT2_FALL per doubling), up to ``top`` steps; the columns of
    ``cols`` (errors, Newmark amplitudes), ``outputs`` and ``steps`` are updated in place."""
    periods, transient, backend = run

    def worst(j):
        return max(cols["harm"][j], cols["coef"][j], cols["mx"][j])

    first = {}
    todo = [j for j in np.flatnonzero(candidates) if worst(j) > tolerance]
    while todo and 2 * steps[todo[0]] <= top:
        S = 2 * int(steps[todo[0]])
        sim = _run(curve, Q[:, todo], omegas[todo], S, periods, transient, backend)
        _, nm_amp, _, nm_max, harm, coef, mx = _compare(curve, dof, Q[:, todo], omegas[todo], sim)
        out = output_errors(curve, Q[:, todo], omegas[todo], sim)
        keep = []
        for r, j in enumerate(todo):
            new = max(harm[r], coef[r], mx[r])
            if sim.diverged[r] or not new * DT2_FALL <= worst(j):
                continue  # not a time-step error: the point keeps its gap at the coarser step
            first.setdefault(j, (int(steps[j]), worst(j)))
            for key, value in (("nm_amp", nm_amp), ("nm_max", nm_max), ("harm", harm), ("coef", coef), ("mx", mx)):
                cols[key][j] = value[r]
            for name, err in out.items():
                outputs[name][j] = err[r]
            steps[j] = S
            if new > tolerance:
                keep.append(j)
        todo = keep
    for j, (S0, e0) in sorted(first.items()):
        notes.append(f"omega = {omegas[j]:.6g} rad/s: the gap {e0:.2e} at {S0} steps per period fell to "
                     f"{worst(j):.2e} at {int(steps[j])} (Newmark's dt^2 error, not the IHBM solution's)")


def output_errors(curve, Q, omega, sim):
    """Relative difference of every output's harmonics, IHBM (closed form at Q (N, K)) against
    the Newmark run ``sim`` (from its Fourier coefficients): name -> array (K,)."""
    from qvsym.hb.response import simulation_response
    from qvsym.hb.system import harmonic_system

    names = curve.model.output_names
    if not names:
        return {}
    system = harmonic_system(curve.model, curve.harmonics, curve.subharmonic, curve.method)
    hb = system.output_harmonics(Q, omega)                       # (n_out, 2H + 1, K)
    out = {}
    for j, name in enumerate(names):
        # the harmonics of the run, compared harmonic by harmonic: a run that left the orbit shows as a gap
        nm = simulation_response(sim, name).coefficients            # (2H + 1, K)
        scale = np.max(np.abs(hb[j]), axis=0)
        out[name] = np.max(np.abs(nm - hb[j]), axis=0) / np.where(scale > 0, scale, 1.0)
    return out


def _refinement(curve, dof, Q, omegas, branch, periods, transient, refine_steps, floor_harmonics, backend,
                samples, notes):
    """The :class:`Refinement` study at the last coexisting-branch point (or on the largest branch)."""
    harmonics = curve.harmonics
    counts = np.bincount(branch)
    shared = [j for j in range(omegas.size) if np.sum(np.isclose(omegas, omegas[j], rtol=1e-12)) > 1]
    j = shared[-1] if shared else int(np.argmax(counts[branch]))
    errs, merrs, sims = [], [], []
    for S in refine_steps:
        if 2 * harmonics >= S * curve.subharmonic:
            raise InputError(f"refinement step count {S} is too few for H = {harmonics}")
        s = _run(curve, Q[:, [j]], omegas[[j]], S, periods, transient, backend)
        _, _, _, _, _, c, m = _compare(curve, dof, Q[:, [j]], omegas[[j]], s)
        sims.append(s)
        errs.append(c[0])
        merrs.append(m[0])
    floors = {}
    for h in (int(h) * curve.subharmonic for h in floor_harmonics):  # H' counts harmonics of w t / v
        if h < harmonics:
            try:
                Qh = _solution_at(curve, Q[:, j], omegas[j], h, samples)
            except ConvergenceError:
                notes.append(f"no H = {h} solution found at omega = {omegas[j]:.6g} rad/s for the floor study")
                continue
            scale = np.max(curve.layout.amplitudes(Q[:, j], dof))
            floors[int(h)] = np.array([_coefficient_error(Qh, s, scale) for s in sims])
    ref = Refinement(float(omegas[j]), int(branch[j]), harmonics, tuple(int(s) for s in refine_steps),
                     np.array(errs), np.array(merrs), floors)
    return ref


def _default_periods(curve, omegas, transient):
    """Periods so that the start-up mismatch decays by 1e-6: the slowest linear decay rate
    sigma = min Re(-lambda) of M s^2 + C s + K at rest gives t = 13.8 / sigma."""
    from qvsym.codegen.loader import time_domain

    tm = time_domain(curve.model)
    p = np.array(curve.model.parameter_vector(), dtype=float)
    n = curve.model.n_dof
    M = tm.mass(p)
    K, C = tm.force_tangents(np.zeros(n), np.zeros(n), 0.0, float(np.min(omegas)), p)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    sigma = np.min(-np.linalg.eigvals(A).real)
    T = 2 * np.pi / float(np.max(omegas))
    if transient is None:
        transient = int(np.ceil(13.8 / max(sigma, 1e-12) / T)) if sigma > 0 else 200
        transient = int(min(max(transient, 20), 2000))
    return transient + 40 * curve.subharmonic, transient


def _solution_at(curve, Q, omega, harmonics, samples=None):
    """The IHBM solution with ``harmonics`` at ``omega`` on the branch of Q (N,), by Newton
    from Q truncated to that H."""
    from qvsym.hb.frc import solve_at
    from qvsym.hb.system import harmonic_system

    n = curve.layout.n_dof
    system = harmonic_system(curve.model, harmonics, curve.subharmonic, curve.method, samples)
    return solve_at(system, Q[: n * (2 * harmonics + 1)], omega)


def _coefficient_error(Qh, sim, scale):
    """||Q(Newmark) - Qh (zero-padded)||_inf / scale, for a Simulation of one trajectory."""
    Qnm = sim.coefficients[:, :, 0].T.reshape(-1)  # IHBM layout [Q0 (n), Qc1 (n), Qs1 (n), ...]
    Qpad = np.zeros_like(Qnm)
    Qpad[: Qh.size] = Qh
    return float(np.max(np.abs(Qnm - Qpad)) / scale)
