"""Damped nonlinear modes: the EPMC branch of :mod:`qvsym.modal.epmc` continued from the
linear mode in amplitude (or energy), and its result.

Along the branch: the frequency w(a), the modal damping ratio zeta(a) = xi / (2 w), the shape
and the mean energy; from it the forced resonance peak by single-nonlinear-mode theory.

Reference: M. Krack, "Nonlinear modal analysis of nonconservative systems: extension of
the periodic motion concept", Computers & Structures 154 (2015) 59-71.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb.branch import ContinuationSettings, correct, scale_of
from qvsym.hb.continuation import continue_branch
from qvsym.hb.curve import max_abs
from qvsym.hb.layout import Layout
from qvsym.hb.system import harmonic_system
from qvsym.modal.epmc import ModeProblem, mode_problem
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, StatusMixin, status_fields

__all__ = ["NonlinearMode", "nonlinear_mode", "trace_mode", "build_mode", "mode_range", "warn_harmonics",
           "ForcedPeak", "DEFAULT_MAX_STEP"]

log = logging.getLogger(__name__)

#: largest arclength step of a mode branch in scaled unknowns (at least 50 points per range)
DEFAULT_MAX_STEP = 0.02


@dataclass(frozen=True, eq=False)
class ForcedPeak:
    """The resonance peak of the forced response predicted from a damped nonlinear mode.

    Attributes
    ----------
    amplitude : float
        First-harmonic amplitude of the reference coordinate at the peak (its unit).
    omega : float
        Frequency of the peak (rad/s), the mode's frequency at that amplitude.
    modal_amplitude : float
        a_m = a sqrt(Psi1^H M Psi1) (m sqrt(kg) for lengths).
    damping_ratio : float
        The mode's damping ratio at the peak.
    """

    amplitude: float
    omega: float
    modal_amplitude: float
    damping_ratio: float


@dataclass(frozen=True, eq=False)
class NonlinearMode(StatusMixin):
    """A branch of a nonlinear mode: amplitude-dependent frequency, damping and shape.

    Attributes
    ----------
    model : Model
        The model as given (excitation and damping still on).
    mode : int
        Number of the linear mode the branch starts from (1 = lowest frequency).
    harmonics : int
        H of the ansatz.
    dof : int
        Reference coordinate: ``amplitude`` is the amplitude of its first harmonic.
    conservative : bool
        True for a backbone (damping switched off).
    parameter : str
        The continuation parameter, ``"amplitude"`` or ``"energy"``.
    amplitude : ndarray, shape (M,)
        First-harmonic amplitude a of q_dof (unit of that coordinate).
    omega : ndarray, shape (M,)
        Frequency of the periodic motion (rad/s).
    xi : ndarray, shape (M,)
        Artificial damping that balances the dissipation (1/s); zero to round-off on a backbone.
    energy : ndarray, shape (M,)
        Period-mean mechanical energy T + V - V(q_eq) (J).
    Q : ndarray, shape (N, M)
        Harmonic coefficients q_eq + a psi, N = n (2H + 1), layout of docs/design.md section 4.
    layout : Layout
    equilibrium : ndarray, shape (n,)
    linear : LinearModes
        The linear modes the branch started from.
    switched_off : tuple of str
        Parameters set to zero (excitation, and damping for a backbone).
    internal_resonances : list of InternalResonance
        Filled by :func:`qvsym.modal.backbone.backbone`.
    newton_iterations : int
    status, message : int, str
    problem : ModeProblem
        The equations, kept for :meth:`at`.
    """

    model: object
    mode: int
    harmonics: int
    dof: int
    conservative: bool
    parameter: str
    amplitude: np.ndarray
    omega: np.ndarray
    xi: np.ndarray = field(repr=False)
    energy: np.ndarray = field(repr=False)
    Q: np.ndarray = field(repr=False)
    layout: Layout = field(repr=False)
    equilibrium: np.ndarray = field(repr=False)
    linear: object = field(repr=False)
    switched_off: tuple = ()
    internal_resonances: list = field(default_factory=list)
    newton_iterations: int = 0
    status: int = COMPLETE
    message: str = "complete"
    problem: ModeProblem = field(default=None, repr=False)

    def __len__(self):
        return int(self.amplitude.size)

    @property
    def damping_ratio(self) -> np.ndarray:
        """Modal damping ratio zeta = xi / (2 w), shape (M,)."""
        return self.xi / (2 * self.omega)

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    @property
    def coordinate(self) -> str:
        return self.layout.coordinates[self.dof]

    def max_abs(self, dof=None):
        """max over the period of |q_dof(t)| at every point, shape (M,) (as :meth:`Curve.max_abs`)."""
        return max_abs(self.layout, self.Q, self.dof if dof is None else self.layout.dof(dof))

    def deflection(self, dof=None):
        """max over the period of |q_dof(t) - q_eq,dof| at every point, shape (M,)."""
        i = self.dof if dof is None else self.layout.dof(dof)
        Q = self.Q.copy()
        Q[i] -= self.equilibrium[i]
        return max_abs(self.layout, Q, i)

    def amplitudes(self, dof=None):
        """Amplitudes of harmonics 0..H of ``dof`` at every point, shape (M, H + 1), points
        first like :meth:`qvsym.hb.curve.Curve.amplitudes`."""
        return self.layout.amplitudes(self.Q, self.dof if dof is None else dof).T

    def truncation(self):
        """Largest amplitude of harmonic H relative to harmonic 1 over the branch (all DOFs): a
        value above about 1e-3 says that more harmonics are needed."""
        n, H = self.layout.n_dof, self.harmonics
        if H < 2:
            return float("nan")
        A = np.array([self.layout.amplitudes(self.Q, i) for i in range(n)])      # (n, H + 1, M)
        top = np.max(A[:, 1], axis=0)
        return float(np.max(np.max(A[:, H], axis=0) / np.where(top > 0, top, np.inf)))

    def at(self, amplitude):
        """The mode at first-harmonic amplitude ``amplitude`` of the reference coordinate,
        solved by Newton from the nearest point of the branch.

        Returns
        -------
        omega : float (rad/s)
        xi : float (1/s)
        Q : ndarray (N,)
        """
        problem = self.problem.in_amplitude()
        a = float(amplitude)
        i = int(np.argmin(np.abs(self.amplitude - a)))
        psi = (self.Q[:, i] - problem.q_eq) / self.amplitude[i] if self.amplitude[i] > 0 else _linear_psi(self)
        y0 = np.concatenate([psi, [self.omega[i] / problem.w_ref, self.xi[i] / problem.w_ref, a]])
        out = correct(problem, y0, y0, None, 0.0, scale_of(y0[:-1], 1.0, 1e-300), ContinuationSettings(max_newton=30),
                      fixed_lam=a)
        if out is None:
            raise ConvergenceError(f"Newton did not converge on mode {self.mode} at amplitude {a:g}")
        Psi, W, xi, _ = problem.unpack(out[0][:-1], a)
        return W, xi, problem.q_eq + a * Psi

    def forced_peak(self, model=None):
        """The peak of the forced response near this mode, by single-nonlinear-mode theory.

        With the fundamental harmonic q_1 = a_m phi (phi^H M phi = 1) of the mode and the
        fundamental F of the excitation of ``model`` (default: the mode's own model, with the
        excitation on) at frequency w, the modal equation at resonance reduces to
        ``a_m xi(a) w(a) = |phi(a)^H F(w(a))|``; its root on the branch is the peak (Krack 2015,
        Szemplinska-Stupnicka). Valid for light damping and a well separated mode.

        Returns
        -------
        ForcedPeak, or None when the branch does not reach the peak amplitude.
        """
        from scipy.optimize import brentq

        forced = harmonic_system(load_model(model) if model is not None else self.model, self.harmonics, 1,
                                 self.problem.harmonic.method)

        def balance(W, xi, Q):
            return _modal_balance(forced, self.problem, Q, W, xi)

        # below the peak the modal damping force falls short of the modal excitation (g < 0)
        g = np.array([balance(self.omega[i], self.xi[i], self.Q[:, i])[0] if self.amplitude[i] > 0 else -np.inf
                      for i in range(len(self))])
        hits = np.nonzero((g[:-1] < 0) & (g[1:] >= 0))[0]
        if hits.size == 0:
            return None
        i = int(hits[0])
        a = brentq(lambda x: balance(*self.at(x))[0], self.amplitude[i], self.amplitude[i + 1], xtol=1e-14,
                   rtol=1e-12)
        W, xi, Q = self.at(a)
        am = balance(W, xi, Q)[1]
        return ForcedPeak(float(a), float(W), float(am), float(xi / (2 * W)))

    def to_json(self):
        """A JSON-ready dict of the branch."""
        coords = self.layout.coordinates
        return {
            "model": self.model.name,
            "params": dict(self.model.params),
            "mode": int(self.mode),
            "harmonics_order": int(self.harmonics),
            "dof": coords[self.dof],
            "conservative": bool(self.conservative),
            "parameter": self.parameter,
            "amplitude": self.amplitude.tolist(),
            "omega": self.omega.tolist(),
            "frequency_hz": self.frequency_hz.tolist(),
            "xi": self.xi.tolist(),
            "damping_ratio": self.damping_ratio.tolist(),
            "energy": self.energy.tolist(),
            "max_abs": {c: self.max_abs(i).tolist() for i, c in enumerate(coords)},
            "deflection": {c: self.deflection(i).tolist() for i, c in enumerate(coords)},
            "harmonics": self.amplitudes().tolist(),
            "equilibrium": self.equilibrium.tolist(),
            "linear_omega": float(self.linear.omega[self.mode - 1]),
            "linear_damping_ratio": float(self.linear.damping_ratio[self.mode - 1]),
            "internal_resonances": [r.as_dict() for r in self.internal_resonances],
            "switched_off": list(self.switched_off),
            "newton_iterations": int(self.newton_iterations),
            **status_fields(self),
        }

    def plot(self, ax=None, dof=None, quantity="max_abs", *, hz=False, **line):
        """Frequency-amplitude plot against w: max |q_dof(t)| (``quantity`` "max_abs", as the
        frequency-response curves), max |q_dof - q_eq| ("deflection") or the first-harmonic
        amplitude ("amplitude"); internal resonances marked; the frequency in Hz with ``hz``.
        Returns the Axes."""
        from qvsym.plotting.modes import plot_mode

        return plot_mode(self, ax=ax, dof=dof, quantity=quantity, hz=hz, **line)

    def plot_energy(self, ax=None, *, hz=False, **line):
        """Frequency-energy plot (energy on a log axis; the frequency in Hz with ``hz``). Returns the Axes."""
        from qvsym.plotting.modes import plot_frequency_energy

        return plot_frequency_energy(self, ax=ax, hz=hz, **line)

    def plot_damping(self, ax=None, **line):
        """Modal damping ratio against the amplitude of the reference coordinate. Returns the Axes."""
        from qvsym.plotting.modes import plot_damping

        return plot_damping(self, ax=ax, **line)


def _linear_psi(mode):
    lin = mode.linear
    phi = lin.shapes[:, mode.mode - 1]
    psi = np.zeros(mode.layout.size)
    n = mode.layout.n_dof
    psi[n:2 * n] = phi / phi[mode.dof]
    return psi


def _modal_balance(forced, problem, Q, W, xi):
    """(a_m xi W - |phi^H F|, a_m) at one point of a mode branch; F from ``forced`` at W."""
    layout = problem.system.layout
    n = layout.n_dof
    c, s = slice(n, 2 * n), slice(2 * n, 3 * n)
    M = np.atleast_2d(np.asarray(forced.mass(), dtype=float))
    q1 = Q[c] - 1j * Q[s]
    am = math.sqrt(float(np.real(q1.conj() @ M @ q1)))
    R = np.asarray(forced.residual(problem.q_eq, W), dtype=float) - problem.R_eq
    F = -(R[c] - 1j * R[s])
    phi = q1 / am
    return am * xi * W - abs(phi.conj() @ F), am


def trace_mode(problem, start, lam_range, *, max_points=2000, max_step=DEFAULT_MAX_STEP, progress=False):
    """Continue the mode branch of ``problem`` from ``start`` (the unknowns at lam = 0) over
    ``lam_range`` = (lo, hi), lo >= 0. Returns the Curve of the continuation core (its Q rows are
    the unknowns); raises ConvergenceError with the partial Curve."""
    lo, hi = (float(v) for v in lam_range)
    y = start
    if lo > 0:
        head = continue_branch(problem, (0.0, lo), start=start, start_lam=0.0, stability=False, locate=False,
                               dof=problem.ref, max_points=max_points, max_step=max_step)
        y = head.Q[:, -1]
    return continue_branch(problem, (lo, hi), start=y, start_lam=lo, stability=False, locate=False,
                           dof=problem.ref, max_points=max_points, max_step=max_step, progress=progress)


def build_mode(problem, Y, lam, *, lin, free, mode, model, newton_iterations=0, status=COMPLETE,
               message="complete"):
    """The :class:`NonlinearMode` of traced unknowns ``Y`` (S, M) at continuation values ``lam`` (M,)."""
    N = problem.n_harmonic
    Y = np.asarray(Y, dtype=float)
    lam = np.asarray(lam, dtype=float)
    amp = lam.copy() if problem.parameter == "amplitude" else Y[N + 2] * problem.a_ref
    W = Y[N] * problem.w_ref
    xi = Y[N + 1] * problem.w_ref
    Q = problem.q_eq[:, None] + amp[None, :] * Y[:N]
    energy = np.array([problem.measure.scaled(Y[:N, i], W[i], amp[i])[0] * amp[i] ** 2 for i in range(lam.size)])
    layout = Layout(problem.system.layout.coordinates, problem.system.layout.harmonics, 1)
    return NonlinearMode(model=model, mode=int(mode), harmonics=problem.harmonic.harmonics, dof=problem.ref,
                         conservative=bool(free.conservative), parameter=problem.parameter, amplitude=amp, omega=W,
                         xi=xi, energy=energy, Q=Q, layout=layout, equilibrium=lin.equilibrium, linear=lin,
                         switched_off=free.switched_off, newton_iterations=int(newton_iterations), status=status,
                         message=message, problem=problem)


def _check_range(rng, what):
    try:
        lo, hi = (float(v) for v in rng)
    except (TypeError, ValueError):
        raise InputError(f"{what} must be a pair (lo, hi) of numbers, got {rng!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or hi <= lo:
        raise InputError(f"{what} ({lo:g}, {hi:g}) must satisfy 0 <= lo < hi (finite)")
    return lo, hi


def mode_range(amplitude, energy):
    """(range of lam, by_energy, upper bound of the user's range) from an amplitude or an energy
    range; lam is the amplitude, or sqrt(E) for an energy range."""
    if (amplitude is None) == (energy is None):
        raise InputError("give exactly one range: amplitude=(0, a_max) (first harmonic of the reference "
                         "coordinate) or energy=(0, E_max) in J")
    by_energy = energy is not None
    lo, hi = _check_range(energy if by_energy else amplitude, "energy range (J)" if by_energy else "amplitude range")
    return ((math.sqrt(lo), math.sqrt(hi)) if by_energy else (lo, hi)), by_energy, hi


def warn_harmonics(result):
    """Log a warning when harmonic H is not negligible on the branch."""
    ratio = result.truncation()
    if np.isfinite(ratio) and ratio > 1e-3:
        log.warning("qvsym: H = %d may be too small for mode %d: harmonic H reaches %.1e of the first; raise the "
                    "harmonics", result.harmonics, result.mode, ratio)


def nonlinear_mode(model, mode=1, *, amplitude=None, energy=None, harmonics=5, dof=None, method="closed-form",
                   max_points=2000, max_step=DEFAULT_MAX_STEP, progress=False, equilibrium=None):
    """Damped nonlinear mode by the extended periodic motion concept (Krack 2015).

    The excitation is switched off; the damping (linear and nonlinear, e.g. ``c2 x'^2``) stays.
    The branch starts at the linear mode ``mode`` and is continued in the amplitude (or the
    energy); along it the frequency w(a) and the modal damping ratio zeta(a) = xi / (2 w).

    Parameters
    ----------
    model : Model or str
    mode : int
        1-based number of the linear mode (ascending frequency).
    amplitude : (float, float), optional
        Range (lo, hi) of the first-harmonic amplitude of the reference coordinate (its unit).
    energy : (float, float), optional
        Range of the mean mechanical energy (J) instead.
    harmonics : int
        H.
    dof : int or str, optional
        Reference coordinate (default: the one with the largest kinetic energy in the mode).
    method : {"closed-form", "aft"}
    max_points : int
    max_step : float
        Largest arclength step in scaled unknowns.
    progress : bool
    equilibrium : array_like (n,), optional
        Guess of the static equilibrium.

    Returns
    -------
    NonlinearMode

    Raises
    ------
    InputError
        Bad ranges or mode number, no stable equilibrium, singular stiffness.
    ConvergenceError
        The continuation failed; ``partial`` holds the branch computed so far.
    """
    model = load_model(model)
    lam_range, by_energy, top = mode_range(amplitude, energy)
    problem, start, lin, free = mode_problem(model, mode, harmonics=harmonics, dof=dof, conservative=False,
                                             energy=by_energy, method=method, a_scale=top, equilibrium=equilibrium)
    try:
        curve = trace_mode(problem, start, lam_range, max_points=max_points, max_step=max_step, progress=progress)
    except ConvergenceError as exc:
        if exc.partial is None or len(exc.partial) == 0:
            raise
        c = exc.partial
        partial = build_mode(problem, c.Q, c.values, lin=lin, free=free, mode=mode, model=model,
                             newton_iterations=c.newton_iterations, status=FAILED, message=str(exc))
        raise ConvergenceError(f"mode {mode} of {model.name}: {exc}", partial=partial) from None
    result = build_mode(problem, curve.Q, curve.values, lin=lin, free=free, mode=mode, model=model,
                        newton_iterations=curve.newton_iterations, status=curve.status, message=curve.message)
    warn_harmonics(result)
    return result
