"""Classification of a steady motion: period-N, quasi-periodic, chaotic or unbounded.

One trajectory from (x0, v0) is integrated (RK4 with the variational equations, see
:mod:`qvsym.dynamics.lyapunov`) in three stages:

1. a transient of ``transient`` forcing periods, discarded;
2. a convergence check: two consecutive blocks of Poincare points are compared; while the
   motion is still approaching a periodic orbit (no period found yet, but the return distance
   keeps shrinking, as it does near a bifurcation), the transient grows by the two blocks,
   up to ``max_transient`` periods;
3. a measuring window of ``periods`` periods with the tangent flow (Lyapunov spectrum) and
   dense samples (spectrum), run as a small ensemble of slightly perturbed copies.

Decision, with thresholds relative to the forcing period T (lambda T is the growth per period):

- "unbounded": the state left the bound;
- "period-N": the Poincare points return after N <= ``max_period`` periods within ``rtol``
  of the attractor size;
- "chaotic": no period, largest exponent lambda_1 T > ``lambda_tol`` (and beyond 3 standard
  errors) and 0-1 test K > 0.5;
- "quasi-periodic": no period, |lambda_1 T| within the tolerance, K < 0.5 and the Poincare
  points on one closed curve.

Evidence that does not fit one of these (say a positive exponent with a low K, as banded
chaos gives) first grows the transient; what remains is decided by the exponent and K, with
a note in ``evidence["notes"]``.

The evidence (exponents, K, period test, curve test, spectrum peaks, notes) is kept in
``Classification.evidence``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.lyapunov import (
    initial_state,
    integrate_variational,
    perturbed_copies,
    spectrum_from_logs,
)
from qvsym.dynamics.poincare import closed_curve_test, detect_period
from qvsym.dynamics.spectrum import amplitude_spectrum, spectrum_peaks
from qvsym.dynamics.zero_one import zero_one_test
from qvsym.errors import InputError
from qvsym.results import COMPLETE, StatusMixin, status_fields, to_jsonable

__all__ = ["Classification", "classify", "MOTIONS"]

MOTIONS = ("period-N", "quasi-periodic", "chaotic", "unbounded")


@dataclass(frozen=True)
class Classification(StatusMixin):
    """Result of :func:`classify`.

    Attributes
    ----------
    motion : str
        "period-N" (N the period in forcing periods), "quasi-periodic", "chaotic" or "unbounded".
    period : int or None
        N for periodic motion.
    lyapunov : ndarray (2n,)
        Lyapunov exponents, 1/s, descending (empty if unbounded).
    zero_one_K : float
        0-1 test statistic (nan if unbounded).
    evidence : dict
        lyapunov_error (1/s), lyapunov_per_period (lambda T), lyapunov_sum and its Liouville
        value, period_test (distances per tested period), curve_test, spectrum_peaks,
        transient (periods actually discarded), notes.
    poincare : ndarray (2n, K)
        Poincare samples [q, q'] of the measuring window (first ensemble member).
    omega : float
        Exciter frequency, rad/s.
    model : Model
    status, message, success :
        The result convention of :mod:`qvsym.results` (COMPLETE when the motion was classified).
    """

    motion: str
    period: int | None
    lyapunov: np.ndarray
    zero_one_K: float
    evidence: dict
    poincare: np.ndarray
    omega: float
    model: object = None
    time: np.ndarray | None = None
    states: np.ndarray | None = None
    spectrum: object = None
    extra: dict = field(default_factory=dict)
    status: int = COMPLETE
    message: str = "complete"

    @property
    def coordinates(self) -> tuple:
        """The model's coordinate names."""
        return tuple(self.model.coordinates)

    def plot(self, dof=0, periods=20, fig=None):
        """Time history (last ``periods`` periods), phase portrait with the Poincare points,
        and amplitude spectrum (against multiples of the exciter frequency) of coordinate
        ``dof``. Returns the matplotlib Figure."""
        from qvsym.plotting.dynamics import plot_classification

        return plot_classification(self, dof=dof, periods=periods, fig=fig)

    def to_json(self):
        """The documented ``classify --json`` fields (motion, period, lyapunov, zero_one_K) plus the evidence."""
        return {
            "model": self.model.name,
            **status_fields(self),
            "omega": self.omega,
            "motion": self.motion,
            "period": self.period,
            "lyapunov": [float(v) for v in self.lyapunov],
            "zero_one_K": None if not np.isfinite(self.zero_one_K) else float(self.zero_one_K),
            "evidence": to_jsonable(self.evidence),
            "poincare": np.asarray(self.poincare).T.tolist(),
        }



def _unbounded(model, omega, transient, notes, poincare=None, n=1):
    return Classification(motion="unbounded", period=None, lyapunov=np.array([]), zero_one_K=float("nan"),
                          evidence={"transient": transient, "notes": notes},
                          poincare=np.zeros((2 * n, 0)) if poincare is None else poincare,
                          omega=float(omega), model=model, message="the motion is unbounded")


def _banded_zero_one(model, omega, y, t, P, max_period, kw, spread=0.25, samples=200):
    """(p, K) for chaos confined to p bands visited in turn (None, nan if not banded).

    Bands exist if some p <= 4 max_period has |x_{k+p} - x_k| below ``spread`` of the
    attractor size for every k; their number is the smallest p whose return distance is
    within 1.5 times the smallest one. The 0-1 test then runs on ``samples`` samples taken
    every p periods of a continued trajectory.
    """
    test = detect_period(P, min(4 * int(max_period), P.shape[1] // 4), spread)
    if test.period is None:
        return None, float("nan")
    # the band count gives the smallest return distance (its multiples do as well as it)
    d = test.distances
    p = int(np.nonzero(d <= 1.5 * np.min(d))[0][0] + 1)
    if p < 2:
        return None, float("nan")
    ext = integrate_variational(model, omega, y, t, p * samples, tangent=False, **kw)
    if ext.diverged[0]:
        return None, float("nan")
    return p, zero_one_test(ext.poincare[0, p - 1::p, 0], tolerance=1e-7).K


# long: the classifier is rewritten with its evidence checks split out (settling, period, exponents)
def classify(model, omega, x0=None, v0=None, params=None, transient=200, periods=500,
             steps_per_period=128, max_period=16, rtol=1e-5, max_transient=None, ensemble=4,
             lambda_tol=0.01, bound=None, backend="auto", seed=0):
    """Classify the steady motion of ``model`` at exciter frequency ``omega`` from (x0, v0).

    Parameters
    ----------
    model : Model or preset name
    omega : float
        Exciter frequency, rad/s.
    x0, v0 : None, float or array (n,)
        Initial displacements (SI) and velocities; default rest.
    params : dict, optional
        Parameter overrides (name -> value).
    transient : int
        Forcing periods discarded before the convergence check (grows automatically).
    periods : int
        Forcing periods of the measuring window (Poincare samples per member; >= 100).
    steps_per_period : int
        RK4 steps per forcing period (a multiple of 32).
    max_period : int
        Largest period N recognised as "period-N".
    rtol : float
        Poincare return tolerance relative to the attractor size.
    max_transient : int, optional
        Largest transient the convergence checks may grow to (default 20 x ``transient``,
        at least 20000 periods).
    ensemble : int
        Members of the measuring ensemble (the first unperturbed).
    lambda_tol : float
        Tolerance on lambda_1 T (growth per forcing period) for "about zero".
    bound : float, optional
        Divergence bound on |q|, |q'| (default 1e6 SI).
    backend : "auto" | "numba" | "numpy"

    Returns
    -------
    Classification
    """
    from qvsym.model.catalog import load_model

    model = load_model(model)
    if params:
        model = model.with_params(**params)
    omega = float(omega)
    if not math.isfinite(omega) or omega <= 0:
        raise InputError(f"omega={omega!r}: give a positive exciter frequency in rad/s")
    spp = int(steps_per_period)
    if spp < 32 or spp % 32:
        raise InputError(f"steps_per_period={spp}: use a multiple of 32 (at least 32)")
    periods = int(periods)
    if periods < 100:
        raise InputError(f"periods={periods}: the 0-1 test and the Lyapunov estimate need at least 100")
    max_period = int(max_period)
    if max_period < 1:
        raise InputError("max_period must be at least 1")
    transient = max(0, int(transient))
    max_transient = max(20 * transient, 20000) if max_transient is None else int(max_transient)
    n = len(model.coordinates)
    T = 2 * math.pi / omega
    notes = []
    kw = dict(steps_per_period=spp, bound=bound, backend=backend)

    y = initial_state(model, x0, v0)
    t = 0.0
    done = 0
    if transient:
        pre = integrate_variational(model, omega, y, t, transient, tangent=False, **kw)
        if pre.diverged[0]:
            return _unbounded(model, omega, transient, [f"left the bound in period {pre.diverged_period[0]}"], n=n)
        y, t, done = pre.final[:, 0], pre.t_end, transient

    # convergence check: two consecutive blocks of Poincare points
    block = max(4 * max_period, 64)
    previous = None
    while done < max_transient:
        chk = integrate_variational(model, omega, y, t, 2 * block, tangent=False, **kw)
        if chk.diverged[0]:
            return _unbounded(model, omega, done, [f"left the bound in period {done + chk.diverged_period[0]}"], n=n)
        P = chk.poincare[:, :, 0]
        a = detect_period(P[:, :block], max_period, rtol)
        b = detect_period(P[:, block:], max_period, rtol)
        y, t, done = chk.final[:, 0], chk.t_end, done + 2 * block
        if a.period is not None and a.period == b.period:
            break
        # still approaching a periodic orbit (slowly, near a bifurcation): grow the transient
        converging = b.best < 0.9 * a.best and b.best < 1e-2
        if previous is not None and b.best >= 0.95 * previous:
            converging = False
        previous = b.best
        if not converging and b.period is None:
            break

    # measuring window (ensemble with tangents and dense samples); if its evidence is not
    # consistent yet (attracting but no period, or a torus not yet reached), the transient
    # grows by the time the measured exponents say convergence needs, up to max_transient
    ens = max(1, int(ensemble))
    rng = np.random.default_rng(seed)
    record = 32
    tol = float(lambda_tol)
    rounds = 0
    grown = {}
    while True:
        Y0 = perturbed_copies(y, ens, 1e-6, rng)
        run = integrate_variational(model, omega, Y0, t, periods, tangent=True, record=record, **kw)
        ok = ~run.diverged
        if not ok[0]:
            return _unbounded(model, omega, done, [f"left the bound in period {done + run.diverged_period[0]}"], n=n)
        P = run.poincare[:, :, 0]
        spec = spectrum_from_logs(run.logs[:, :, ok], T)
        lam = spec.exponents
        lamT = spec.largest * T
        errT = spec.largest_error * T
        tol = max(float(lambda_tol), 3.0 * errT)
        ptest = detect_period(P, max_period, rtol)
        Ks = [zero_one_test(run.poincare[0, :, b], tolerance=10 * rtol).K for b in np.nonzero(ok)[0]]
        K = float(np.median(Ks))
        curve = closed_curve_test(P)
        bands = None
        if ptest.period is None and lamT > tol and K <= 0.5:
            # banded chaos: the attractor visits p bands in turn, which the 0-1 test on every
            # period sees as periodic; test the samples taken every p periods instead
            bands, K_band = _banded_zero_one(model, omega, run.final[:, 0], run.t_end, P, max_period, kw)
            if bands is not None:
                K = K_band
        more = None
        if ptest.period is None:
            if lamT < -tol:  # attracting: a periodic orbit not reached yet
                more = math.log(max(ptest.best, 10 * rtol) / rtol) / -lamT - periods
                why = "attracting (lambda_1 < 0) but no period yet"
            elif abs(lamT) <= tol and not curve.closed and lam.size > 1:
                # approach to the torus at the rate of the second exponent
                more = math.log(1e4) / max(-lam[1] * T, 1e-3) - periods
                why = "lambda_1 ~ 0 but the Poincare points are not on one closed curve yet"
            elif (lamT > tol) != (K > 0.5):
                more = 3 * periods
                why = "lambda_1 and K disagree"
        if more is None or done + periods >= max_transient or rounds >= 8:
            break
        rounds += 1
        more = int(min(max(more, 2 * block), max_transient - done - periods))
        grown[why] = grown.get(why, 0) + periods + more
        y, t, done = run.final[:, 0], run.t_end, done + periods
        if more > 0:
            ext = integrate_variational(model, omega, y, t, more, tangent=False, **kw)
            if ext.diverged[0]:
                return _unbounded(model, omega, done, [f"left the bound in period {done + ext.diverged_period[0]}"], n=n)
            y, t, done = ext.final[:, 0], ext.t_end, done + more
    for why, extra_periods in grown.items():
        notes.append(f"{why}: transient grown by {extra_periods} periods")
    if done > transient + 2 * block:
        notes.append(f"transient grown to {done} periods (slow convergence: light damping or a nearby bifurcation)")

    t_start = run.t_end - periods * T
    x = run.dense[0, :, 0]
    sp = amplitude_spectrum(x, T / record, omega, window="none" if ptest.period else "hann")
    peaks = spectrum_peaks(sp, count=6)
    tm_trace = None
    try:
        from qvsym.codegen.loader import time_domain

        tm = time_domain(model)
        q, qd = run.dense[:n, :, 0], run.dense[n:, :, 0]
        p = np.array(model.parameter_vector())
        _, _, C = tm.force_and_tangents(q, qd, 0.0, omega, p)
        Minv = np.linalg.inv(tm.mass(p))
        tm_trace = float(-np.mean(np.einsum("ij,jik->k", Minv, C)))
    except Exception:  # pragma: no cover - evidence only
        tm_trace = None

    if ptest.period is not None:
        motion, period = f"period-{ptest.period}", ptest.period
        if lamT > tol:
            notes.append(f"Poincare points repeat but lambda_1 T = {lamT:.3g} > 0: check steps_per_period")
    elif lamT > tol and K > 0.5:
        motion, period = "chaotic", None
    elif abs(lamT) <= tol and K < 0.5 and curve.closed:
        motion, period = "quasi-periodic", None
    else:
        loose = detect_period(P, max_period, 1e-2)
        longer = detect_period(P, min(4 * max_period, P.shape[1] // 2), rtol)
        if lamT < 0 and longer.period is not None:
            motion, period = f"period-{longer.period}", longer.period
            notes.append(f"period {longer.period} exceeds max_period = {max_period}")
        elif lamT < -tol and loose.period is not None:
            motion, period = f"period-{loose.period}", loose.period
            notes.append(f"period {loose.period} only within 1e-2 of the attractor size (still converging)")
        elif lamT > tol:
            motion, period = "chaotic", None
            notes.append(f"lambda_1 T = {lamT:.3g} > 0 but K = {K:.2f}: weak or banded chaos")
        elif K > 0.5:
            motion, period = "chaotic", None
            notes.append(f"K = {K:.2f} but lambda_1 T = {lamT:.3g}: chaos not confirmed by the exponent")
        elif curve.closed:
            motion, period = "quasi-periodic", None
            notes.append(f"one closed curve and K = {K:.2f}, but lambda_1 T = {lamT:.3g}")
        elif lamT >= 0:
            motion, period = "chaotic", None
            notes.append(f"no period, no closed curve, lambda_1 T = {lamT:.3g} ~ 0, K = {K:.2f}: "
                         "weak chaos or a long transient; raise periods or max_transient")
        else:
            motion, period = "quasi-periodic", None
            notes.append(f"no period up to {4 * max_period}, no closed curve, lambda_1 T = {lamT:.3g} < 0, "
                         f"K = {K:.2f}: a long transient; raise max_transient")
    if bands is not None:
        notes.append(f"banded chaos with {bands} bands: K from the samples taken every {bands} periods")
    if motion == "quasi-periodic" and n == 1 and tm_trace is not None and tm_trace < 0:
        notes.append("a damped single-DOF model has no Neimark-Sacker route (Liouville: the multipliers of "
                     "every periodic orbit multiply to less than 1); this label more likely marks a long "
                     "transient or weak chaos: raise periods or max_transient")
    evidence = {
        "bands": bands,
        "lyapunov_error": spec.largest_error,
        "lyapunov_per_period": (lam * T).tolist(),
        "lyapunov_sum": spec.sum,
        "liouville_sum": tm_trace,
        "zero_one_K_members": Ks,
        "period_test": {"period": ptest.period, "rtol": rtol, "distances": ptest.distances.tolist()},
        "curve_test": {"closed": curve.closed, "max_gap": curve.max_gap, "roughness": curve.roughness},
        "spectrum_peaks": peaks,
        "transient": done,
        "periods": periods,
        "steps_per_period": spp,
        "ensemble": int(ok.sum()),
        "notes": notes,
    }
    return Classification(motion=motion, period=period, lyapunov=lam, zero_one_K=K, evidence=evidence,
                          poincare=P, omega=omega, model=model, message=f"classified as {motion}",
                          time=t_start + np.arange(1, x.size + 1) * (T / record), states=run.dense[:, :, 0],
                          spectrum=sp)
