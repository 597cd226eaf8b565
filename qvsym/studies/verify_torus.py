"""Two-frequency harmonic balance verified by Newmark: a torus, integrated from one of its points.

:func:`verify_torus` takes a :class:`~qvsym.quasiperiodic.solution.Torus` (or a branch of them
and the frequencies to check), starts a Newmark run at the torus state of hypertimes
(0, 0) at t = 0 and compares, on the stroboscopic section t = k 2 pi / w:

- the **distance** of every simulated section point from the invariant closed curve, each
  coordinate divided by the curve's spread in it (:meth:`Torus.distance`);
- the **rotation number**: the simulated one (mean angle step about the centre of the
  section points, :func:`qvsym.dynamics.torus.torus_test`, which also checks that the points
  lie on one closed curve with a stationary radius) against w2 / w of the torus, both modulo 1
  and up to the sense of rotation (the angle on the section is measured in a projection);
- optionally the **attractivity**, by the QR Lyapunov spectrum from the same start
  (:func:`qvsym.dynamics.lyapunov.lyapunov_spectrum`): an autonomous torus (born at a
  Neimark-Sacker point) attracts when one exponent is zero within its error and the rest are
  negative; a two-tone forced torus (the second frequency imposed) when all are negative.

A two-tone torus can be integrated only when its model writes the second tone as
``cos(r*w*t)`` with ``frequency_ratios = ["r"]`` (a phase-parameter model has no time form).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields

__all__ = ["TorusVerification", "verify_torus"]

#: defaults documented in docs/design.md section 17 (exciter car at 75.8 rad/s, S = 256: measured
#: distance 3.0e-3, rotation number error 1.7e-5)
DISTANCE_TOLERANCE = 1e-2
ROTATION_TOLERANCE = 1e-3


@dataclass(frozen=True)
class TorusVerification(StatusMixin):
    """Newmark against the two-frequency harmonic balance at K tori.

    Attributes
    ----------
    omega : ndarray (K,)
        Forcing frequencies w of the checked tori (rad/s).
    rotation_number : ndarray (K,)
        w2 / w of each torus.
    simulated_rotation : ndarray (K,)
        Rotation number of the simulated section points (turns per forcing period, NaN where
        the run diverged).
    rotation_error : ndarray (K,)
        Distance of the two modulo 1, up to the sense of rotation.
    distance : ndarray (K,)
        Largest distance of a simulated section point from the invariant curve, relative to
        the curve's spread per coordinate.
    closed_curve : ndarray of bool (K,)
        The simulated points passed :func:`~qvsym.dynamics.torus.torus_test`.
    exponents : ndarray (K, 2 n) or None
        QR Lyapunov spectrum (1/s) when ``lyapunov_periods`` was given; ``exponent_errors``
        its standard errors.
    attracting : ndarray of bool (K,) or None
    forced : bool
        The tori are two-tone forced (all exponents must be negative) rather than autonomous.
    diverged : ndarray of bool (K,)
    periods, skip, steps_per_period : int
        Newmark settings: ``periods`` periods from the torus, the first ``skip`` not compared.
    distance_tolerance, rotation_tolerance : float
    notes : list of str
    """

    model: object = field(repr=False)
    omega: np.ndarray
    rotation_number: np.ndarray
    simulated_rotation: np.ndarray
    rotation_error: np.ndarray
    distance: np.ndarray
    closed_curve: np.ndarray
    exponents: np.ndarray | None
    exponent_errors: np.ndarray | None
    attracting: np.ndarray | None
    forced: bool
    diverged: np.ndarray
    periods: int
    skip: int
    steps_per_period: int
    distance_tolerance: float
    rotation_tolerance: float
    notes: list = field(default_factory=list)

    @property
    def passed(self) -> np.ndarray:
        """Per torus: no divergence, one closed curve, distance and rotation number within
        their tolerances, and attracting where the spectrum was measured (K,) bool."""
        ok = (~self.diverged & self.closed_curve & (self.distance <= self.distance_tolerance)
              & (self.rotation_error <= self.rotation_tolerance))
        return ok if self.attracting is None else ok & self.attracting

    @property
    def status(self) -> int:
        """PARTIAL when a Newmark run diverged, else COMPLETE (agreement is :attr:`passed`)."""
        return PARTIAL if np.any(self.diverged) else COMPLETE

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.diverged))
        if count:
            return f"{count} of {self.diverged.size} Newmark runs diverged"
        return f"complete: {int(self.passed.sum())} of {self.passed.size} tori agree"

    def table(self) -> str:
        """One line per torus."""
        lines = [f"two-frequency HB vs Newmark (S = {self.steps_per_period} steps/period, {self.periods} periods "
                 f"from the torus, first {self.skip} skipped), model {self.model.name}",
                 f"{'omega':>10s} {'rho HB':>10s} {'rho NM':>10s} {'rho err':>9s} {'distance':>9s} closed"
                 + ("  lambda (1/s)" if self.exponents is not None else "") + "  ok"]
        for j in range(self.omega.size):
            lam = ("  " + " ".join(f"{v:.4f}" for v in self.exponents[j][:3])) if self.exponents is not None else ""
            lines.append(f"{self.omega[j]:10.5f} {self.rotation_number[j]:10.6f} {self.simulated_rotation[j]:10.6f} "
                         f"{self.rotation_error[j]:9.2e} {self.distance[j]:9.2e} {'yes' if self.closed_curve[j] else 'NO':>6s}"
                         f"{lam}  {'yes' if self.passed[j] else 'NO'}")
        lines.append(f"{int(self.passed.sum())} of {self.omega.size} tori agree (distance <= {self.distance_tolerance:g}"
                     f" of the spread, rotation number within {self.rotation_tolerance:g})")
        lines += [f"note: {m}" for m in self.notes]
        return "\n".join(lines)

    def to_json(self):
        """Plain data for JSON output."""
        out = {"model": self.model.name, **status_fields(self), "params": dict(self.model.params),
               "forced": self.forced, "periods": self.periods, "skip": self.skip,
               "steps_per_period": self.steps_per_period, "distance_tolerance": self.distance_tolerance,
               "rotation_tolerance": self.rotation_tolerance, "passed": bool(self.passed.all()),
               "notes": list(self.notes), "points": []}
        for j in range(self.omega.size):
            p = {"omega": float(self.omega[j]), "rotation_number": float(self.rotation_number[j]),
                 "simulated_rotation": float(self.simulated_rotation[j]),
                 "rotation_error": float(self.rotation_error[j]), "distance": float(self.distance[j]),
                 "closed_curve": bool(self.closed_curve[j]), "diverged": bool(self.diverged[j]),
                 "passed": bool(self.passed[j])}
            if self.exponents is not None:
                p.update(exponents=self.exponents[j].tolist(), exponent_errors=self.exponent_errors[j].tolist(),
                         attracting=bool(self.attracting[j]))
            out["points"].append(p)
        return out


def rotation_distance(simulated, rho):
    """Distance of two rotation numbers modulo 1 and up to the sense of rotation."""
    d = [abs((s * simulated - rho + 0.5) % 1.0 - 0.5) for s in (1.0, -1.0)]
    return float(min(d))


def _tori(torus_or_branch, omega):
    """[(Torus, forced)] for the requested frequencies."""
    branch_kind = getattr(torus_or_branch, "kind", None)
    if hasattr(torus_or_branch, "at") and branch_kind is not None:
        if omega is None:
            omega = [float(torus_or_branch.omega[len(torus_or_branch.omega) // 2])]
        tori = [torus_or_branch.at(float(w)) for w in np.atleast_1d(omega)]
        forced = branch_kind == "two-tone"
    elif hasattr(torus_or_branch, "section"):
        if omega is not None:
            raise InputError("omega= is for a branch of tori; a Torus is verified at its own frequency")
        tori = [torus_or_branch]
        forced = bool(torus_or_branch.model.frequency_ratios)
    else:
        raise InputError(f"verify_torus needs a Torus or a branch from qvsym.tori / qvsym.two_tone_response, "
                         f"got {type(torus_or_branch).__name__}")
    model = tori[0].model
    if forced and not model.frequency_ratios:
        raise InputError(f"model {model.name!r} carries its second tone in a phase parameter, which Newmark cannot "
                         "integrate: write it as cos(r*w*t) with frequency_ratios = [\"r\"] in [model]")
    return tori, forced


def verify_torus(torus_or_branch, omega=None, *, periods=3000, skip=1000, steps_per_period=256,
                 lyapunov_periods=0, distance_tolerance=DISTANCE_TOLERANCE, rotation_tolerance=ROTATION_TOLERANCE,
                 backend="auto", progress=None):
    """Check tori of the two-frequency harmonic balance against Newmark runs started on them.

    Parameters
    ----------
    torus_or_branch : Torus or QuasiPeriodicBranch
        One torus, or a branch (``qvsym.tori`` or ``qvsym.two_tone_response``) checked at ``omega``.
    omega : float or sequence, optional
        Frequencies (rad/s) of a branch to check (default its middle point).
    periods : int
        Forcing periods integrated from the torus.
    skip : int
        Periods not compared (a start on a truncated torus is off the true one by the
        truncation error; it relaxes onto the attracting torus in these periods).
    steps_per_period : int
        Newmark steps per forcing period (phase error about (w dt)^2 / 12 per period).
    lyapunov_periods : int
        When positive, also measure the QR Lyapunov spectrum over this many periods.
    distance_tolerance, rotation_tolerance : float
    backend : {"auto", "numba", "numpy"}
    progress : callable (done, total) or None

    Returns
    -------
    TorusVerification
    """
    from qvsym.dynamics.lyapunov import lyapunov_spectrum
    from qvsym.dynamics.torus import torus_test
    from qvsym.time.newmark import simulate

    if not 0 <= int(skip) < int(periods) - 40:
        raise InputError(f"skip must leave at least 40 compared periods: periods = {periods}, skip = {skip}")
    tori, forced = _tori(torus_or_branch, omega)
    model = tori[0].model
    K = len(tori)
    rho, sim_rho, rho_err, dist = (np.full(K, np.nan) for _ in range(4))
    closed, diverged = np.zeros(K, bool), np.zeros(K, bool)
    n = model.n_dof
    lam = np.full((K, 2 * n), np.nan) if lyapunov_periods else None
    lam_err = np.full((K, 2 * n), np.nan) if lyapunov_periods else None
    attracting = np.zeros(K, bool) if lyapunov_periods else None
    notes = []
    for j, tor in enumerate(tori):
        rho[j] = tor.rotation_number
        x = tor.state(0.0, 0.0)
        sim = simulate(model, tor.omega, periods=int(periods), transient=0, steps_per_period=int(steps_per_period),
                       x0=x[:n], v0=x[n:], backend=backend)
        points = sim.poincare[:, int(skip):, 0]
        if not sim.success or not np.all(np.isfinite(points)):
            diverged[j] = True
            notes.append(f"omega = {tor.omega:g} rad/s: the Newmark run diverged ({sim.message}); not compared")
            continue
        test = torus_test(points)
        closed[j] = test.passed
        if not test.passed:
            notes.append(f"omega = {tor.omega:g} rad/s: simulated section points " + "; ".join(test.failures()))
        sim_rho[j] = float(np.mean(test.rotation))
        rho_err[j] = rotation_distance(sim_rho[j], rho[j])
        dist[j] = float(np.max(tor.distance(points)))
        if lyapunov_periods:
            spectrum = lyapunov_spectrum(model, tor.omega, x0=x[:n], v0=x[n:], periods=int(lyapunov_periods),
                                         transient=0, steps_per_period=int(steps_per_period), backend=backend)
            lam[j], lam_err[j] = spectrum.exponents, spectrum.errors
            attracting[j] = _attracting(lam[j], lam_err[j], forced)
        if progress is not None:
            progress(j + 1, K)
    return TorusVerification(model, np.array([t.omega for t in tori]), rho, sim_rho, rho_err, dist, closed, lam,
                             lam_err, attracting, forced, diverged, int(periods), int(skip), int(steps_per_period),
                             float(distance_tolerance), float(rotation_tolerance), notes)


def _attracting(exponents, errors, forced):
    """One exponent zero within 3 standard errors and the rest negative (autonomous torus), or
    all negative beyond 3 standard errors (two-tone forced torus)."""
    lam, err = np.asarray(exponents), np.asarray(errors)
    if forced:
        return bool(np.all(lam < -3 * err))
    return bool(abs(lam[0]) < 3 * err[0] and np.all(lam[1:] < -3 * err[1:]))
