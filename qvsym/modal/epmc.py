"""The extended periodic motion concept (EPMC): the harmonic-balance problem of a damped
nonlinear mode.

Krack (2015) makes the free, damped system periodic by an artificial negative damping
term that balances the dissipation over a period,

    M q'' + f(q, q') - xi M q' = 0,

and takes the frequency w and xi as unknowns. With the harmonic ansatz q = q_eq + a psi(theta),
theta = w t, the unknowns are the normalized harmonic coefficients Psi (N = n (2H + 1)), w
and xi, and the equations are

    [R(Q_eq + a Psi, w) - R(Q_eq)] / a - xi w D_M Psi = 0      (N harmonic equations)
    Psi_c1,ref = 1,   Psi_s1,ref = 0                            (amplitude and phase)

where R is the model's generated harmonic-balance residual with the excitation switched off
(:mod:`qvsym.modal.autonomous`), D_M Psi the harmonics of M dpsi/dtheta, and ``ref`` the reference
coordinate. So ``a`` is the amplitude of the first harmonic of q_ref (units of that
coordinate), and the amplitude is the continuation parameter. Division by ``a`` keeps the
problem regular at a = 0, where it is the linear (complex) eigenproblem: the branch starts
at the linear mode. ``zeta = xi / (2 w)`` is the modal damping ratio; it equals the linear
modal damping ratio at a = 0 when the damping is proportional.

With the damping switched off too (a conservative system) xi comes out zero to round-off
and the branch is the backbone curve (:mod:`qvsym.modal.backbone`). The energy can replace the
amplitude as continuation parameter: a becomes an unknown and ``a sqrt(E / a^2) = sqrt(E)``
is appended, with E the period-mean of T + V (V from the line integral of the static force).

The problem is a :class:`qvsym.hb.branch.Problem` whose unknowns are (Psi, w / w_0, xi / w_0
[, a / a_0]), traced by :func:`qvsym.hb.continuation.continue_branch` in
:mod:`qvsym.modal.nonlinear`.

Reference: M. Krack, "Nonlinear modal analysis of nonconservative systems: extension of
the periodic motion concept", Computers & Structures 154 (2015) 59-71.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from qvsym.errors import InputError
from qvsym.hb.aft import default_samples
from qvsym.hb.branch import Problem
from qvsym.hb.layout import Layout
from qvsym.hb.system import harmonic_system
from qvsym.modal.autonomous import free_parameters
from qvsym.modal.linear import modes as linear_modes
from qvsym.model.catalog import load_model

__all__ = ["ModeProblem", "ModeLayout", "ModeUnknowns", "EnergyMeasure", "mode_problem", "PSI_LIMIT"]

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


