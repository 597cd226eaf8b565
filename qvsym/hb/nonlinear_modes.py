"""Nonlinear modes by harmonic balance: the extended periodic motion concept (EPMC).

Krack (2015) makes the free, damped system periodic by an artificial negative damping
term that balances the dissipation over a period,

    M q'' + f(q, q') - xi M q' = 0,

and takes the frequency w and xi as unknowns. With the harmonic ansatz q = q_eq + a psi(theta),
theta = w t, the unknowns are the normalized harmonic coefficients Psi (N = n (2H + 1)), w
and xi, and the equations are

    [R(Q_eq + a Psi, w) - R(Q_eq)] / a - xi w D_M Psi = 0      (N harmonic equations)
    Psi_c1,ref = 1,   Psi_s1,ref = 0                            (amplitude and phase)

where R is the model's generated harmonic-balance residual with the excitation switched off
(:mod:`qvsym.hb.autonomous`), D_M Psi the harmonics of M dpsi/dtheta, and ``ref`` the reference
coordinate. So ``a`` is the amplitude of the first harmonic of q_ref (units of that
coordinate), and the amplitude is the continuation parameter. Division by ``a`` keeps the
problem regular at a = 0, where it is the linear (complex) eigenproblem: the branch starts
at the linear mode. ``zeta = xi / (2 w)`` is the modal damping ratio; it equals the linear
modal damping ratio at a = 0 when the damping is proportional.

With the damping switched off too (a conservative system) xi comes out zero to round-off
and the branch is the backbone curve (:mod:`qvsym.hb.backbone`). The energy can replace the
amplitude as continuation parameter: a becomes an unknown and ``a sqrt(E / a^2) = sqrt(E)``
is appended, with E the period-mean of T + V (V from the line integral of the static force).

The problem is a :class:`qvsym.hb.branch.Problem` whose unknowns are (Psi, w / w_0, xi / w_0
[, a / a_0]), traced by :func:`qvsym.hb.continuation.continue_branch`.

Reference: M. Krack, "Nonlinear modal analysis of nonconservative systems: extension of
the periodic motion concept", Computers & Structures 154 (2015) 59-71.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb.aft import default_samples
from qvsym.hb.autonomous import free_parameters
from qvsym.hb.branch import ContinuationSettings, Problem, correct, scale_of
from qvsym.hb.continuation import continue_branch
from qvsym.hb.curve import max_abs
from qvsym.hb.layout import Layout
from qvsym.hb.modes import modes as linear_modes
from qvsym.hb.system import harmonic_system
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, StatusMixin, status_fields

__all__ = ["NonlinearMode", "nonlinear_mode", "ModeProblem", "ModeLayout", "ModeUnknowns", "EnergyMeasure",
           "mode_problem", "trace_mode", "build_mode", "mode_range", "warn_harmonics", "ForcedPeak",
           "DEFAULT_MAX_STEP", "PSI_LIMIT"]

log = logging.getLogger(__name__)

#: largest arclength step of a mode branch in scaled unknowns (at least 50 points per range)
DEFAULT_MAX_STEP = 0.02
#: the branch leaves its mode when a harmonic coefficient of the normalized shape exceeds this
#: multiple of the largest linear shape component (the reference's fundamental is then
#: negligible in the motion, e.g. along the tongue of an internal resonance)
PSI_LIMIT = 1e3


@dataclass(frozen=True)
class ModeLayout(Layout):
    """The unknowns of a mode problem: the harmonic coefficients Psi in the layout of
    :class:`~qvsym.hb.layout.Layout` (``size`` of them), then the scalars ``extra``."""

    extra: tuple = ("omega", "xi")

    def blocks(self, Q):
        """Harmonic part of Q (N + len(extra), *B) as an array of shape (2H + 1, n, *B)."""
        return super().blocks(np.asarray(Q, dtype=float)[:self.size])

    @property
    def names(self) -> list:
        return super().names + list(self.extra)


@dataclass(frozen=True, eq=False)
class ModeUnknowns:
    """What the continuation core sees as the problem's ``system``: size and layout of the
    unknowns, and the free harmonic system they belong to."""

    harmonic: object
    layout: ModeLayout

    @property
    def size(self) -> int:
        return self.layout.size + len(self.layout.extra)

    @property
    def model(self):
        return self.harmonic.model

    @property
    def harmonics(self) -> int:
        return self.harmonic.harmonics

    @property
    def subharmonic(self) -> int:
        return 1

    @property
    def method(self) -> str:
        return self.harmonic.method


def _derivative_matrix(layout, M):
    """D_M (N, N): harmonics of M dq/dtheta from the coefficients Q."""
    n, H = layout.n_dof, layout.harmonics
    D = np.zeros((layout.size, layout.size))
    for k in range(1, H + 1):
        c, s = slice(n * (2 * k - 1), n * 2 * k), slice(n * 2 * k, n * (2 * k + 1))
        D[c, s] = k * M
        D[s, c] = -k * M
    return D


class EnergyMeasure:
    """Period-mean mechanical energy E = <T + V - V(q_eq)> of an orbit q = q_eq + a psi(theta),
    and E / a^2 with its derivatives (exact at a = 0 too).

    Parameters
    ----------
    time : module
        Generated time-domain module; V is the line integral of ``force(q, 0)`` from q_eq.
    params : ndarray (P,)
        Parameters of the free system.
    layout : Layout
    q_eq : ndarray (n,)
    """

    def __init__(self, time, params, layout, q_eq):
        self.time, self.params, self.layout, self.q_eq = time, np.asarray(params, dtype=float), layout, q_eq
        degree = getattr(time, "STATE_DEGREE", None)
        self.samples = default_samples(layout.harmonics, 1, degree, 0.0)
        nodes = 16 if degree is None else max(2, degree // 2 + 2)
        s, w = np.polynomial.legendre.leggauss(nodes)
        self.s, self.ws = 0.5 * (s + 1.0), 0.5 * w
        theta = 2 * np.pi * np.arange(self.samples) / self.samples
        self.E, self.dE, _ = layout.basis(theta)                     # (Ms, 2H + 1)
        self.M = np.atleast_2d(np.asarray(time.mass(self.params), dtype=float))
        zero = np.zeros(layout.n_dof)
        self.f_eq = np.asarray(time.force(q_eq, zero, 0.0, 1.0, self.params), dtype=float)
        K, _ = time.force_tangents(q_eq, zero, 0.0, 1.0, self.params)
        K = np.atleast_2d(np.asarray(K, dtype=float))
        self.K_eq = 0.5 * (K + K.T)

    def scaled(self, Psi, W, a):
        """(E / a^2, d/dPsi (N,), d/dW, d/da) for the orbit q_eq + a psi at frequency W (rad/s)."""
        C = self.layout.blocks(Psi)                                   # (2H + 1, n)
        psi, dpsi = self.E @ C, self.dE @ C                           # (Ms, n)
        Ms = self.samples
        Mv = dpsi @ self.M.T
        T = 0.5 * W * W * np.sum(dpsi * Mv) / Ms
        g_dpsi = W * W * Mv / Ms                                      # dT/d dpsi_m
        T_W = W * np.sum(dpsi * Mv) / Ms
        if a == 0.0:
            Kp = psi @ self.K_eq
            V = 0.5 * np.sum(psi * Kp) / Ms
            g_psi, V_a = Kp / Ms, 0.0
        else:
            V, g_psi, V_a = self._potential(psi, a)
        grad = (self.E.T @ g_psi + self.dE.T @ g_dpsi).reshape(-1)
        return T + V, grad, T_W, V_a

    def _potential(self, psi, a):
        """V / a^2 (mean over the samples) with its derivatives in psi_m (Ms, n) and in a."""
        Ms, n = psi.shape
        S = self.s.size
        q = self.q_eq[:, None, None] + a * self.s[None, None, :] * psi.T[:, :, None]     # (n, Ms, S)
        qf = q.reshape(n, -1)
        f, K, _ = self.time.force_and_tangents(qf, np.zeros_like(qf), 0.0, 1.0, self.params)
        df = (np.asarray(f, dtype=float) - self.f_eq[:, None]).reshape(n, Ms, S)
        K = np.asarray(K, dtype=float).reshape(n, n, Ms, S)
        Kpsi = np.einsum("jims,mj->ims", K, psi)                     # K^T psi
        pKp = np.einsum("ims,mi->ms", Kpsi, psi)
        fp = np.einsum("ims,mi->ms", df, psi)
        V = float(np.sum(fp @ self.ws)) / (a * Ms)
        g = (np.einsum("ims,s->mi", Kpsi, self.s * self.ws) + np.einsum("ims,s->mi", df, self.ws) / a) / Ms
        V_a = float(np.sum(pKp @ (self.s * self.ws)) / a - np.sum(fp @ self.ws) / (a * a)) / Ms
        return V, g, V_a

    def energy(self, Q, W):
        """E (J) of the orbit with harmonic coefficients Q (N,) (absolute, including Q_eq)."""
        C = self.layout.blocks(Q)
        C = C.copy()
        C[0] -= self.q_eq
        return self.scaled(C.reshape(-1), W, 1.0)[0]


@dataclass(frozen=True, eq=False)
class ModeProblem(Problem):
    """The EPMC equations as a continuation problem; see the module docstring.

    Unknowns y = (Psi (N), w / w_ref, xi / w_ref) with lam = a (``parameter`` "amplitude"),
    or y = (Psi, w / w_ref, xi / w_ref, a / a_ref) with lam = sqrt(E) (``parameter`` "energy").
    ``system`` is a :class:`ModeUnknowns`.
    """

    parameter: str = "amplitude"
    q_eq: np.ndarray = None
    R_eq: np.ndarray = None
    DM: np.ndarray = None
    ref: int = 0
    w_ref: float = 1.0
    a_ref: float = 1.0
    a_step: float = 1e-6
    measure: EnergyMeasure = None
    psi_limit: float = math.inf

    @property
    def harmonic(self):
        return self.system.harmonic

    @property
    def n_harmonic(self) -> int:
        return self.system.layout.size

    def omega_params(self, lam):
        return float(self.w_ref), self.harmonic.params

    def unpack(self, y, lam):
        """(Psi, w (rad/s), xi (1/s), a) from the unknowns and lam."""
        N = self.n_harmonic
        a = float(lam) if self.parameter == "amplitude" else float(y[N + 2]) * self.a_ref
        return y[:N], float(y[N]) * self.w_ref, float(y[N + 1]) * self.w_ref, a

    def evaluate(self, y, lam):
        """(residual (S,), Jacobian (S, S), d residual / d lam (S,)), S = N + 2 (+ 1)."""
        y = np.asarray(y, dtype=float)
        N = self.n_harmonic
        Psi, W, xi, a = self.unpack(y, lam)
        S = y.size
        if not np.max(np.abs(Psi)) <= self.psi_limit:
            # the reference coordinate's fundamental has become negligible in the motion: the
            # branch has left this mode (along an internal-resonance tongue); outside the domain
            return np.full(S, np.nan), np.full((S, S), np.nan), np.full(S, np.nan)
        F, F_psi, F_w, F_xi, F_a = self._harmonic_equations(Psi, W, xi, a)
        R = np.zeros(S)
        J = np.zeros((S, S))
        Jl = np.zeros(S)
        R[:N], J[:N, :N], J[:N, N], J[:N, N + 1] = F, F_psi, F_w * self.w_ref, F_xi * self.w_ref
        ic, is_ = self.system.layout.index(self.ref, 1, "c"), self.system.layout.index(self.ref, 1, "s")
        R[N], J[N, ic] = Psi[ic] - 1.0, 1.0
        R[N + 1], J[N + 1, is_] = Psi[is_], 1.0
        if self.parameter == "amplitude":
            Jl[:N] = F_a
        else:
            J[:N, N + 2] = F_a * self.a_ref
            e, e_psi, e_w, e_a = self.measure.scaled(Psi, W, a)
            root = math.sqrt(max(e, 1e-300))
            R[N + 2] = a * root - float(lam)
            J[N + 2, :N] = a * e_psi / (2 * root)
            J[N + 2, N] = a * e_w / (2 * root) * self.w_ref
            J[N + 2, N + 2] = (root + a * e_a / (2 * root)) * self.a_ref
            Jl[N + 2] = -1.0
        return R, J, Jl

    def _harmonic_equations(self, Psi, W, xi, a):
        """F = [R(Q_eq + a Psi) - R_eq] / a - xi W D_M Psi and its derivatives in Psi, W, xi, a."""
        hs, Qe = self.harmonic, self.q_eq
        B = self.DM @ Psi
        if a == 0.0:
            _, J0, _ = hs.residual_jacobian(Qe, W)
            J0 = np.asarray(J0, dtype=float)
            eps = self.a_step
            R1, _, Jw1 = (np.asarray(v, dtype=float) for v in hs.residual_jacobian(Qe + eps * Psi, W))
            F0 = J0 @ Psi
            F = F0 - xi * W * B
            F_w = Jw1 / eps - xi * B
            F_a = ((R1 - self.R_eq) / eps - F0) / eps
            return F, J0 - xi * W * self.DM, F_w, -W * B, F_a
        R, J, Jw = (np.asarray(v, dtype=float) for v in hs.residual_jacobian(Qe + a * Psi, W))
        Fa = (R - self.R_eq) / a
        F = Fa - xi * W * B
        return F, J - xi * W * self.DM, Jw / a - xi * B, -W * B, (J @ Psi - Fa) / a

    def in_amplitude(self):
        """The same mode problem with the amplitude as continuation parameter."""
        if self.parameter == "amplitude":
            return self
        layout = replace(self.system.layout, extra=("omega", "xi"))
        return replace(self, parameter="amplitude", system=replace(self.system, layout=layout))


def mode_problem(model, mode=1, *, harmonics=5, dof=None, conservative=False, energy=False, method="closed-form",
                 linear=None, a_scale=1.0, equilibrium=None):
    """Build the EPMC :class:`ModeProblem` of ``mode`` (1-based) and its start at a = 0.

    Parameters
    ----------
    model : Model or str
    mode : int
        1-based linear mode.
    harmonics : int
    dof : int or str, optional
        Reference coordinate (default: largest kinetic energy in the linear mode).
    conservative : bool
        Switch the damping off too (a backbone).
    energy : bool
        Continue in sqrt(E) instead of the amplitude (a becomes an unknown).
    method : {"closed-form", "aft"}
    linear : LinearModes, optional
        Precomputed linear modes of ``model``.
    a_scale : float
        Upper end of the amplitude (or energy, J) range: the scale of the unknown a and of the
        finite-difference step of the a = 0 point.
    equilibrium : array_like (n,), optional
        Guess of the static equilibrium.

    Returns
    -------
    problem : ModeProblem
    start : ndarray
        The unknowns of the linear mode (the branch at a = 0), before Newton.
    linear : LinearModes
    free : FreeParameters
    """
    model = load_model(model)
    lin = linear if linear is not None else linear_modes(model, equilibrium=equilibrium)
    j = lin.index(mode)
    full = harmonic_system(model, harmonics, 1, method)
    free = free_parameters(full.time, full.params, model.parameter_names, conservative=conservative,
                           model_name=f"model {model.name!r}")
    hs = full.with_params(**{name: 0.0 for name in free.switched_off})
    extra = ("omega", "xi", "amplitude") if energy else ("omega", "xi")
    layout = ModeLayout(tuple(model.coordinates), int(harmonics), 1, extra)
    ref = lin.dominant_dof(mode) if dof is None else layout.dof(dof)
    phi = lin.shapes[:, j]
    if abs(phi[ref]) < 1e-8 * np.max(np.abs(phi)):
        raise InputError(f"coordinate {model.coordinates[ref]} does not move in mode {mode}: choose another dof "
                         f"(the mode is dominated by {model.coordinates[lin.dominant_dof(mode)]})")
    N = layout.size
    Q_eq = np.zeros(N)
    Q_eq[:layout.n_dof] = lin.equilibrium
    R_eq = np.asarray(hs.residual(Q_eq, lin.omega[j]), dtype=float)
    M = np.atleast_2d(np.asarray(hs.mass(), dtype=float))
    measure = EnergyMeasure(hs.time, hs.params, layout, lin.equilibrium)
    unknowns = ModeUnknowns(hs, layout)
    psi = np.zeros(N)
    psi[layout.index(0, 1, "c"):layout.index(0, 1, "c") + layout.n_dof] = phi / phi[ref]
    xi0 = 0.0 if conservative else 2 * lin.damping_ratio[j]
    start = np.concatenate([psi, [1.0, xi0]])
    a_ref = 1.0
    if energy:
        e0 = measure.scaled(psi, lin.omega[j], 0.0)[0]
        a_ref = math.sqrt(a_scale / e0)
        start = np.concatenate([start, [0.0]])
    problem = ModeProblem(unknowns, "energy" if energy else "amplitude", None, q_eq=Q_eq, R_eq=R_eq,
                          DM=_derivative_matrix(layout, M), ref=int(ref), w_ref=float(lin.omega[j]),
                          a_ref=a_ref, a_step=1e-6 * (a_ref if energy else a_scale), measure=measure,
                          psi_limit=PSI_LIMIT * float(np.max(np.abs(phi / phi[ref]))))
    return problem, start, lin, free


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
        Filled by :func:`qvsym.hb.backbone.backbone`.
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

    def plot(self, ax=None, dof=None, quantity="max_abs", **line):
        """Frequency-amplitude plot against w: max |q_dof(t)| (``quantity`` "max_abs", as the
        frequency-response curves), max |q_dof - q_eq| ("deflection") or the first-harmonic
        amplitude ("amplitude"); internal resonances marked. Returns the Axes."""
        from qvsym.plotting.modes import plot_mode

        return plot_mode(self, ax=ax, dof=dof, quantity=quantity, **line)

    def plot_energy(self, ax=None, **line):
        """Frequency-energy plot (energy on a log axis). Returns the Axes."""
        from qvsym.plotting.modes import plot_frequency_energy

        return plot_frequency_energy(self, ax=ax, **line)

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
