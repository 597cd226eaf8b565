"""Classification of a steady motion: period-N, quasi-periodic, chaotic, unbounded or unsettled.

One start (x0, v0) is followed in three stages, each with its own evidence:

1. **Attractor identification** (:mod:`qvsym.dynamics.settling`): the start is settled at S
   and at 2S RK4 steps per period (4S, 8S, ... while the two disagree) and the attractor of
   the finest agreeing pair is used. Settling ends when successive windows of Poincare
   samples stop moving or sit on a stable periodic orbit, not after a fixed transient.
2. **Periodic motion** (:mod:`qvsym.dynamics.cycles`): a period is accepted only for a
   Newton-confirmed, stable orbit of minimal period N that the samples have reached or are
   converging to; the exponents are then exact, lambda_i = log|mu_i| / (N T) from the Floquet
   multipliers of the N-period map, with the error |lambda(S) - lambda(2S)|.
3. **Non-periodic motion**: the Lyapunov spectrum by QR (least-squares slope of the
   accumulated log-norms, :mod:`qvsym.dynamics.lyapunov`) over a window that doubles until the
   error (window halving plus the ensemble's standard error, 1/s) is below
   max(0.1 |lambda_1|, ``lambda_tol``), and the 0-1 test. Then

   - "chaotic": lambda_1 > 3 errors and > ``lambda_tol`` (1/s);
   - "quasi-periodic": only when |lambda_1| <= 2 errors with errors <= ``lambda_tol``, lambda_2
     clearly negative (an attracting torus), K < 0.5, one closed curve on the section whose
     rotation number and mean radius are the same in both halves of the window
     (:mod:`qvsym.dynamics.torus`), and Liouville's formula allows a torus at all;
   - "unsettled" otherwise (a label of its own, never a period and never quasi-periodic),
     with the failed checks and the drift as evidence, after the transient grew to
     ``max_transient``.

"unbounded" is a state that left the bound. ``Classification.evidence`` holds every check that
decided the label (``evidence["checks"]``) and the notes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

import numpy as np

from qvsym.dynamics.cycles import settled_cycle, window_drift
from qvsym.dynamics.lyapunov import spectrum_from_logs
from qvsym.dynamics.poincare import closed_curve_test
from qvsym.dynamics.settling import identify, settle
from qvsym.dynamics.shooting import RK4Map, periodic_orbit
from qvsym.dynamics.spectrum import amplitude_spectrum, spectrum_peaks
from qvsym.dynamics.torus import liouville_excludes_torus, torus_test
from qvsym.dynamics.variational import initial_state, integrate_variational, perturbed_copies
from qvsym.dynamics.zero_one import zero_one_test
from qvsym.errors import InputError
from qvsym.results import COMPLETE, StatusMixin, status_fields, to_jsonable

__all__ = ["Classification", "ClassifySettings", "classify", "MOTIONS"]

MOTIONS = ("period-N", "quasi-periodic", "chaotic", "unbounded", "unsettled")
#: dense samples per period kept for the time history and the spectrum
RECORD = 32
#: measuring rounds of non-periodic motion (settling goes on between them while it drifts)
MAX_ROUNDS = 6


@dataclass(frozen=True)
class ClassifySettings:
    """Settings of :func:`classify` (all keyword arguments of ``classify`` override these).

    Attributes
    ----------
    transient : int
        Forcing periods integrated before the first settling window (settling then goes on
        while the Poincare samples still move).
    periods : int
        Periods of the first measuring window of non-periodic motion (>= 100; it doubles
        until the exponent's error is small) and of the steady window kept for periodic motion.
    steps_per_period : int
        RK4 steps per forcing period S, a multiple of 32; the attractor is confirmed at 2S.
    max_period : int
        Largest period N recognised as "period-N" while settling (longer ones, up to 4 x
        ``max_period``, only from the long measuring window, with a note).
    rtol : float
        Distance to the orbit (relative to the attractor size) below which samples are settled.
    gate : float
        Loose return-distance gate that proposes candidate periods, and the largest distance
        of a trajectory still converging to its orbit.
    max_transient : int, optional
        Forcing periods settling may take (default max(20 x ``transient``, 20000)).
    max_periods : int, optional
        Longest measuring window of non-periodic motion (default max(16 x ``periods``, 8192)).
    ensemble : int
        Members of the measuring ensemble (the first unperturbed, the others moved by 1e-6).
    lambda_tol : float
        Exponent "about zero" tolerance and smallest chaotic exponent, 1/s.
    step_check : bool
        Confirm the attractor at 2S (and finer while they disagree).
    max_steps_per_period : int
        Finest step of that check.
    bound : float, optional
        Divergence bound on |q|, |q'| (default 1e6 SI).
    backend : "auto" | "numba" | "numpy"
    seed : int
        Seed of the ensemble perturbations.
    """

    transient: int = 200
    periods: int = 500
    steps_per_period: int = 128
    max_period: int = 16
    rtol: float = 1e-5
    gate: float = 1e-3
    max_transient: int | None = None
    max_periods: int | None = None
    ensemble: int = 4
    lambda_tol: float = 0.01
    step_check: bool = True
    max_steps_per_period: int = 1024
    bound: float | None = None
    backend: str = "auto"
    seed: int = 0

    def __post_init__(self):
        spp = int(self.steps_per_period)
        if spp < 32 or spp % 32:
            raise InputError(f"steps_per_period={spp}: use a multiple of 32 (at least 32)")
        if int(self.periods) < 100:
            raise InputError(f"periods={self.periods}: the 0-1 test and the Lyapunov estimate need at least 100")
        if int(self.max_period) < 1:
            raise InputError("max_period must be at least 1")
        for name in ("rtol", "gate", "lambda_tol"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name}={getattr(self, name)!r}: give a positive number")
        if self.backend not in ("auto", "numba", "numpy"):
            raise InputError(f"unknown backend {self.backend!r}: use 'auto', 'numba' or 'numpy'")
        object.__setattr__(self, "transient", max(0, int(self.transient)))
        for name in ("steps_per_period", "periods", "max_period", "ensemble", "max_steps_per_period", "seed"):
            object.__setattr__(self, name, int(getattr(self, name)))
        if self.max_transient is None:
            object.__setattr__(self, "max_transient", max(20 * self.transient, 20000))
        if self.max_periods is None:
            object.__setattr__(self, "max_periods", max(16 * self.periods, 8192))
        object.__setattr__(self, "max_transient", max(int(self.max_transient), self.transient))
        object.__setattr__(self, "max_periods", max(int(self.max_periods), self.periods))

    @property
    def window(self) -> int:
        """First settling window, periods."""
        return max(64, 8 * self.max_period)

    def settle_options(self):
        return dict(transient=self.transient, max_transient=self.max_transient, max_period=self.max_period,
                    gate=self.gate, rtol=self.rtol, window=self.window, bound=self.bound, backend=self.backend)


@dataclass(frozen=True)
class Classification(StatusMixin):
    """Result of :func:`classify`.

    Attributes
    ----------
    motion : str
        "period-N" (N the period in forcing periods), "quasi-periodic", "chaotic",
        "unbounded" or "unsettled".
    period : int or None
        N for periodic motion.
    lyapunov : ndarray (2n,)
        Lyapunov exponents, 1/s, descending (empty if unbounded): exact Floquet values for
        periodic motion, QR estimates otherwise.
    lyapunov_error : ndarray (2n,)
        Error of each exponent, 1/s.
    zero_one_K : float
        0-1 test statistic (nan if unbounded).
    evidence : dict
        ``checks`` (the tests that decided the label), ``attractor_by_step``, ``cycle``
        (period test and orbit), ``floquet`` or ``torus``, ``lyapunov_error`` (largest, 1/s),
        ``lyapunov_per_period`` (lambda T), ``lyapunov_sum`` and its ``liouville_sum``,
        ``period_test``, ``curve_test``, ``spectrum_peaks``, ``transient`` (periods settled),
        ``notes``.
    poincare : ndarray (2n, K)
        Poincare samples [q, q'] of the steady or measuring window.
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
    lyapunov_error: np.ndarray = field(default_factory=lambda: np.zeros(0))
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

    def exponent_text(self, index=0, digits=4):
        """``"-0.1397 +- 2e-06 1/s"`` for exponent ``index``."""
        if index >= len(self.lyapunov):
            return "n/a"
        err = float(self.lyapunov_error[index]) if index < len(self.lyapunov_error) else float("nan")
        return f"{self.lyapunov[index]:.{digits}g} +- {err:.2g} 1/s"

    def to_json(self):
        """The documented ``classify --json`` fields (motion, period, lyapunov, lyapunov_error,
        zero_one_K) plus the evidence."""
        return {
            "model": self.model.name,
            **status_fields(self),
            "omega": self.omega,
            "motion": self.motion,
            "period": self.period,
            "lyapunov": [float(v) for v in self.lyapunov],
            "lyapunov_error": [float(v) for v in self.lyapunov_error],
            "zero_one_K": None if not np.isfinite(self.zero_one_K) else float(self.zero_one_K),
            "evidence": to_jsonable(self.evidence),
            "poincare": np.asarray(self.poincare).T.tolist(),
        }


# ----------------------------------------------------------------------------- front door

def classify(model, omega, x0=None, v0=None, params=None, *, settings=None, **options):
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
    settings : ClassifySettings, optional
        All settings at once; keyword ``options`` (any field of :class:`ClassifySettings`,
        e.g. ``periods=300, steps_per_period=256``) override single ones.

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
    known = {f.name for f in fields(ClassifySettings)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise InputError(f"classify: unknown option(s) {', '.join(unknown)}; the settings are {', '.join(sorted(known))}")
    s = replace(settings, **options) if settings is not None else ClassifySettings(**options)
    y0 = initial_state(model, x0, v0)
    ident = identify(model, omega, y0, s.steps_per_period, step_check=s.step_check,
                     max_steps_per_period=s.max_steps_per_period, **s.settle_options())
    fine = ident.fine
    if fine.kind == "unbounded":
        return _unbounded(model, omega, fine.done, list(ident.notes), len(model.coordinates), ident)
    if fine.kind == "periodic":
        return _periodic(model, omega, fine, ident, s, notes=list(ident.notes))
    return _nonperiodic(model, omega, ident, s)


def _base_evidence(ident, s):
    return {"attractor_by_step": ident.by_step(),
            "step_check": {"steps_per_period": [int(v) for v in ident.pair], "agreed": ident.agreed},
            "start_sensitivity": ident.sensitivity,
            "steps_per_period": int(ident.pair[-1]), "periods": s.periods}


def _unbounded(model, omega, done, notes, n, ident=None):
    notes = [f"left the bound after {done} periods"] + list(notes)
    extra = {} if ident is None else {"attractor_by_step": ident.by_step()}
    return Classification(motion="unbounded", period=None, lyapunov=np.array([]), zero_one_K=float("nan"),
                          evidence={"transient": done, "notes": notes, "checks": {"bounded": False}, **extra},
                          poincare=np.zeros((2 * n, 0)), omega=float(omega), model=model,
                          message="the motion is unbounded")


def _liouville_sum(model, omega, dense):
    """-<tr(M^-1 C)> over dense states (2n, K), 1/s (the exponent sum of a bounded orbit)."""
    from qvsym.codegen.loader import time_domain

    tm = time_domain(model)
    n = len(model.coordinates)
    ok = np.all(np.isfinite(dense), axis=0)
    if not ok.any():
        return None
    p = np.array(model.parameter_vector())
    _, C = tm.force_tangents(dense[:n, ok], dense[n:, ok], 0.0, omega, p)
    Minv = np.linalg.inv(tm.mass(p))
    return float(-np.mean(np.einsum("ij,jik->k", Minv, C)))


def _steady_window(model, omega, settled, periods, s):
    """``periods`` more periods from where settling ended, with dense samples (no tangents)."""
    T = 2 * math.pi / omega
    return integrate_variational(model, omega, settled.state, settled.done * T, periods, settled.steps_per_period,
                                 tangent=False, record=RECORD, bound=s.bound, backend=s.backend)


def _window_products(model, omega, run, periodic):
    """(poincare, time, states, spectrum, spectrum peaks) of a window run, member 0."""
    T = 2 * math.pi / omega
    P = run.poincare[:, :, 0]
    x = run.dense[0, :, 0]
    sp = amplitude_spectrum(x, T / RECORD, omega, window="none" if periodic else "hann")
    t_start = run.t_end - P.shape[1] * T
    return P, t_start + np.arange(1, x.size + 1) * (T / RECORD), run.dense[:, :, 0], sp, spectrum_peaks(sp, count=6)


def _orbit_errors(model, omega, orbit, ident, s):
    """Exponents of the same orbit at a second step (the coarse run of the pair, or Newton at
    half / twice the step from the orbit point) and their differences, the error bars."""
    S = orbit.steps_per_period
    coarse = ident.coarse
    if (coarse.steps_per_period != S and coarse.kind == "periodic" and coarse.orbit.period == orbit.period
            and coarse.orbit.distance(orbit.point, coarse.cycle.scale) <= 1e-3):
        other = coarse.orbit
    else:
        S2 = S // 2 if S // 2 >= 32 and S // 2 != S else 2 * S
        other = periodic_orbit(RK4Map(model, omega, S2, bound=s.bound, backend=s.backend), orbit.point,
                               orbit.period, ident.fine.cycle.scale)
    if other is None or other.period != orbit.period:
        return np.full(orbit.exponents.shape, np.nan), None
    return np.abs(orbit.exponents - other.exponents), other


def _periodic(model, omega, settled, ident, s, notes, late=False):
    T = 2 * math.pi / omega
    orbit = settled.orbit
    errors, other = _orbit_errors(model, omega, orbit, ident, s)
    run = _steady_window(model, omega, settled, s.periods, s)
    if run.diverged[0]:  # pragma: no cover - a stable orbit does not diverge
        return _unbounded(model, omega, settled.done, ["on the steady window"], len(model.coordinates))
    P, time, states, sp, peaks = _window_products(model, omega, run, True)
    K = zero_one_test(P[0], tolerance=10 * s.rtol).K
    whole = (P.shape[1] // orbit.period) * orbit.period * RECORD   # whole turns of the orbit
    liouville = _liouville_sum(model, omega, states[:, states.shape[1] - whole:])
    lam = orbit.exponents
    cycle = settled.cycle
    if cycle.status == "converging":
        notes.append(f"the samples are still approaching the period-{orbit.period} orbit (distance "
                     f"{cycle.distance:.2g} of its size, |mu_1| = {abs(orbit.multipliers[0]):.6f}); the orbit "
                     "is stable and the trajectory is inside its linear basin")
    if orbit.period > s.max_period:
        notes.append(f"period {orbit.period} exceeds max_period = {s.max_period}")
    if liouville is not None and abs(np.sum(lam) - liouville) > 1e-3 * max(abs(liouville), 1e-9) + 1e-6:
        notes.append(f"exponent sum {np.sum(lam):.6g} differs from the Liouville value {liouville:.6g} 1/s: "
                     "raise steps_per_period")
    checks = {"newton_residual": orbit.residuals[-1], "minimal_period": orbit.period,
              "closure": orbit.closure, "stable": orbit.stable,
              "largest_multiplier": float(np.max(np.abs(orbit.multipliers))),
              "distance_to_orbit": cycle.distance, "stationary": cycle.status,
              "same_attractor_at_steps": [int(v) for v in ident.pair] if ident.agreed else None,
              "late": late}
    floquet = {**orbit.summary(), "exponents_other_step": None if other is None else other.exponents.tolist(),
               "other_steps_per_period": None if other is None else other.steps_per_period}
    evidence = {
        **_base_evidence(ident, s),
        "checks": checks,
        "decided_by": "a Newton-confirmed stable orbit of minimal period reached by the samples",
        "lyapunov_method": "floquet",
        "lyapunov_error": float(errors[0]),
        "lyapunov_errors": errors.tolist(),
        "lyapunov_per_period": (lam * T).tolist(),
        "lyapunov_sum": float(np.sum(lam)),
        "liouville_sum": liouville,
        "floquet": floquet,
        "cycle": cycle.summary(),
        "period_test": {"period": orbit.period, "rtol": s.rtol, "distances": cycle.distances.tolist()},
        "spectrum_peaks": peaks,
        "zero_one_K_members": [K],
        "transient": settled.done,
        "settling": settled.history[-8:],
        "notes": notes,
    }
    return Classification(motion=f"period-{orbit.period}", period=orbit.period, lyapunov=lam, zero_one_K=K,
                          evidence=evidence, poincare=P, omega=omega, model=model,
                          message=f"classified as period-{orbit.period}", time=time, states=states, spectrum=sp,
                          lyapunov_error=errors)


# ----------------------------------------------------------------------------- non-periodic motion

@dataclass(frozen=True)
class _Measurement:
    spec: object
    poincare: np.ndarray      # (d, N, B) every member, every measured period
    ok: np.ndarray            # (B,) members that stayed bounded
    last: object              # the last VariationalRun (dense samples, final states)
    periods: int
    steps_per_period: int
    done: int                 # periods from the start at the end of the measurement


def _measure(model, omega, settled, s, rng):
    """QR exponents over a window that doubles until the largest exponent's error is small."""
    T = 2 * math.pi / omega
    S = settled.steps_per_period
    Y = perturbed_copies(settled.state, max(1, s.ensemble), 1e-6, rng)
    d, B = Y.shape
    tangent, t, total, chunk = None, settled.done * T, 0, s.periods
    logs, samples, ok = [], [], np.ones(B, dtype=bool)
    while True:
        run = integrate_variational(model, omega, Y, t, chunk, S, tangent=True, record=RECORD, tangent0=tangent,
                                    bound=s.bound, backend=s.backend)
        ok &= ~np.asarray(run.diverged)
        logs.append(run.logs)
        samples.append(run.poincare)
        total, t = total + chunk, run.t_end
        if not ok[0]:
            return _Measurement(None, np.concatenate(samples, axis=1), ok, run, total, S, settled.done + total)
        Y = np.where(ok[None, :], run.final, run.final[:, :1])
        tangent = np.where(ok[None, None, :], run.tangent, np.eye(d)[:, :, None])
        spec = spectrum_from_logs(np.concatenate(logs, axis=1)[:, :, ok], T, estimator="slope")
        if spec.largest_error <= max(0.1 * abs(spec.largest), s.lambda_tol) or total >= s.max_periods:
            return _Measurement(spec, np.concatenate(samples, axis=1), ok, run, total, S, settled.done + total)
        chunk = min(total, s.max_periods - total)


def _banded_zero_one(model, omega, y, t, P, max_period, s, spread=0.25, count=200):
    """(p, K) for chaos confined to p bands visited in turn (None, nan if not banded): bands
    exist if some p <= 4 max_period returns within ``spread`` of the attractor size; the 0-1
    test then runs on ``count`` samples taken every p periods of a continued trajectory."""
    from qvsym.dynamics.cycles import return_distances

    d = return_distances(P, min(4 * int(max_period), P.shape[1] // 4))
    if not np.any(d <= spread):
        return None, float("nan")
    p = int(np.nonzero(d <= 1.5 * np.min(d))[0][0] + 1)
    if p < 2:
        return None, float("nan")
    ext = integrate_variational(model, omega, y, t, p * count, 256 if s.steps_per_period < 256 else s.steps_per_period,
                                tangent=False, bound=s.bound, backend=s.backend)
    if ext.diverged[0]:
        return None, float("nan")
    return p, zero_one_test(ext.poincare[0, p - 1::p, 0], tolerance=1e-7).K


def _centre_orbit(model, omega, P, S, s):
    """The period-1 orbit at the centre of an invariant curve (its Neimark-Sacker origin), or None."""
    from qvsym.dynamics.poincare import attractor_scale

    orbit = periodic_orbit(RK4Map(model, omega, S, bound=s.bound, backend=s.backend), P.mean(axis=1), 1,
                           attractor_scale(P), max_iter=20)
    return orbit


def _slow_spiral(model, omega, P, S, s):
    """The CycleTest ("converging") of a stable period-1 orbit inside the samples P that they
    approach (largest distance of the second half below that of the first), or None."""
    from qvsym.dynamics.cycles import CycleTest
    from qvsym.dynamics.poincare import attractor_scale

    orbit = _centre_orbit(model, omega, P, S, s)
    if orbit is None or not orbit.stable:
        return None
    scale = attractor_scale(P)
    dist = orbit.distance(P, scale)
    K = dist.size
    first, second = float(np.max(dist[:K // 2])), float(np.max(dist[K // 2:]))
    if not second < first:
        return None
    return CycleTest("converging", orbit, np.full(1, np.nan), [1], float(dist[-1]), first, second, scale,
                     ["decided by Newton shooting from the centre of the samples (slow spiral)"])


def _decide(model, omega, meas, s):
    """(motion, checks, notes, K, Ks, bands, torus) from a measurement."""
    spec = meas.spec
    lam, err = spec.exponents, spec.errors
    l1, e1 = float(lam[0]), float(err[0])
    tol = s.lambda_tol
    P = meas.poincare[:, :, 0]
    Ks = [zero_one_test(meas.poincare[0, :, b], tolerance=10 * s.rtol).K for b in np.nonzero(meas.ok)[0]]
    K = float(np.median(Ks))
    bands = None
    half = P.shape[1] // 2
    drift = window_drift(P[:, :half], P[:, half:2 * half])
    stationary = drift <= 0.1
    chaotic = l1 > 3 * e1 and l1 > tol
    if chaotic and stationary and K <= 0.5:
        bands, K_band = _banded_zero_one(model, omega, meas.last.final[:, 0], meas.last.t_end, P, s.max_period, s)
        if bands is not None:
            K = K_band
    torus = torus_test(P)
    forbidden = liouville_excludes_torus(model)
    attracting = lam.size > 1 and float(lam[1]) < -3 * float(err[1])
    zero = abs(l1) <= 2 * e1 and e1 <= tol
    checks = {"lambda_1": l1, "lambda_1_error": e1, "lambda_tol": tol, "window_drift": drift,
              "stationary": bool(stationary),
              "lambda_1_positive": bool(chaotic), "lambda_1_zero": bool(zero),
              "lambda_2_negative": bool(attracting), "zero_one_K": K, "closed_curve": torus.closed,
              "rotation_number_stable": torus.rotation_stable, "radius_stationary": torus.radius_stationary,
              "torus_allowed": forbidden is None, "measured_periods": meas.periods}
    notes = []
    if chaotic and stationary:
        if K <= 0.5:
            notes.append(f"lambda_1 = {l1:.4g} +- {e1:.2g} 1/s is positive but the 0-1 test gives K = {K:.2f}")
        if bands is not None:
            notes.append(f"banded chaos with {bands} bands: K from the samples taken every {bands} periods")
        return "chaotic", checks, notes, K, Ks, bands, torus
    failed = []
    if not stationary:
        failed.append(f"the two halves of the measuring window differ by {drift:.2g} of the attractor size "
                      "(the motion still drifts)")
    if not zero:
        failed.append(f"lambda_1 = {l1:.4g} +- {e1:.2g} 1/s is not zero within its error (tolerance {tol:g} 1/s)")
    if lam.size > 1 and not attracting:
        failed.append(f"lambda_2 = {lam[1]:.4g} +- {err[1]:.2g} 1/s is not clearly negative")
    if K >= 0.5:
        failed.append(f"0-1 test K = {K:.2f}")
    failed += torus.failures()
    if forbidden is not None:
        failed.append(forbidden)
    if not failed:
        return "quasi-periodic", checks, notes, K, Ks, bands, torus
    checks["failed"] = failed
    return "unsettled", checks, notes, K, Ks, bands, torus


def _nonperiodic(model, omega, ident, s):
    T = 2 * math.pi / omega
    settled = ident.coarse if ident.coarse.kind == "non-periodic" else ident.fine
    rng = np.random.default_rng(s.seed)
    notes = list(ident.notes)
    for rounds in range(MAX_ROUNDS):
        meas = _measure(model, omega, settled, s, rng)
        if not meas.ok[0]:
            return _unbounded(model, omega, meas.done, [], len(model.coordinates))
        P = meas.poincare[:, :, 0]
        tail = P[:, -min(P.shape[1], 1024):]
        late = settled_cycle(tail, RK4Map(model, omega, meas.steps_per_period, bound=s.bound, backend=s.backend),
                             max_period=s.max_period, longest=min(4 * s.max_period, tail.shape[1] // 4),
                             gate=s.gate, rtol=s.rtol)
        if late.accepted:
            from qvsym.dynamics.settling import Settled

            end = Settled("periodic", late.status, meas.steps_per_period, meas.last.final[:, 0], meas.done, late,
                          tail, settled.history)
            notes.append(f"the periodic orbit was reached during the measuring window, after {meas.done} periods")
            return _periodic(model, omega, end, ident, s, notes, late=True)
        motion, checks, more, K, Ks, bands, torus = _decide(model, omega, meas, s)
        slow = _slow_spiral(model, omega, P, meas.steps_per_period, s) if motion != "chaotic" else None
        if slow is not None:
            # a stable orbit whose multipliers sit near the unit circle: the samples spiral in
            # too slowly for the settling test; Newton found the orbit, it decides
            from qvsym.dynamics.settling import Settled

            end = Settled("periodic", "converging", meas.steps_per_period, meas.last.final[:, 0], meas.done, slow,
                          tail, settled.history)
            notes.append(f"the samples approach a stable period-1 orbit too slowly to settle (|mu_1| = "
                         f"{abs(slow.orbit.multipliers[0]):.6f}, distance {slow.distance:.2g} of its size after "
                         f"{meas.done} periods): Newton shooting decided, before any '{motion}' label")
            return _periodic(model, omega, end, ident, s, notes, late=True)
        remaining = s.max_transient - meas.done
        if motion != "unsettled" or remaining <= 0 or rounds == MAX_ROUNDS - 1:
            break
        # still moving: settle on from the end of the measurement, then measure again
        settled = settle(model, omega, meas.last.final[:, 0], meas.steps_per_period, start=meas.done,
                         **{**s.settle_options(), "transient": 0, "max_transient": remaining})
        settled = replace(settled, done=meas.done + settled.done)
        if settled.kind == "periodic":
            notes.append(f"the periodic orbit was reached after {settled.done} periods")
            return _periodic(model, omega, settled, ident, s, notes, late=True)
        if settled.kind == "unbounded":
            return _unbounded(model, omega, settled.done, [], len(model.coordinates))
    notes += more
    spec = meas.spec
    lam = spec.exponents
    run = meas.last
    P_last, time, states, sp, peaks = _window_products(model, omega, run, False)
    evidence = {
        **_base_evidence(ident, s),
        "steps_per_period": int(meas.steps_per_period),
        "checks": checks,
        "lyapunov_method": "qr-slope",
        "lyapunov_error": spec.largest_error,
        "lyapunov_errors": spec.errors.tolist(),
        "lyapunov_per_period": (lam * T).tolist(),
        "lyapunov_sum": spec.sum,
        "liouville_sum": _liouville_sum(model, omega, states),
        "zero_one_K_members": Ks,
        "bands": bands,
        "torus": torus.summary(),
        "curve_test": {"closed": torus.closed, "max_gap": torus.max_gap, "roughness": torus.roughness},
        "period_test": {"period": None, "rtol": s.rtol, "distances": late.distances.tolist()},
        "cycle": late.summary(),
        "spectrum_peaks": peaks,
        "transient": meas.done - meas.periods,
        "measured_periods": meas.periods,
        "ensemble": int(meas.ok.sum()),
        "settling": settled.history[-8:],
        "notes": notes,
    }
    if motion == "quasi-periodic":
        centre = _centre_orbit(model, omega, P, meas.steps_per_period, s)
        if centre is not None:
            evidence["neimark_sacker_origin"] = centre.summary()
            mu = centre.multipliers[0]
            notes.append(f"an {'unstable' if not centre.stable else 'stable'} period-1 orbit sits inside the curve "
                         f"(|mu| = {abs(mu):.5f}, arg mu / 2 pi = {abs(np.angle(mu)) / (2 * math.pi):.5f}; "
                         f"rotation number {torus.rotation[1]:.5f})")
    elif motion == "unsettled":
        notes.append("not settled within max_transient = " f"{s.max_transient} periods: " + "; ".join(checks["failed"]))
    closed = closed_curve_test(P)
    evidence["curve_test"]["dimension_ratio"] = closed.dimension_ratio
    return Classification(motion=motion, period=None, lyapunov=lam, zero_one_K=K, evidence=evidence,
                          poincare=P, omega=omega, model=model, message=f"classified as {motion}", time=time,
                          states=states, spectrum=sp, lyapunov_error=spec.errors)
