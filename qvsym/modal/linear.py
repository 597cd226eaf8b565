"""Linear modal analysis at the static equilibrium of a model.

The excitation is switched off (:mod:`qvsym.modal.autonomous`), the static equilibrium
``f(q_eq, 0) = 0`` is found by Newton on the generated time-domain functions (from q = 0,
or a given guess; from an unstable equilibrium a descent of the potential looks for a stable
one), and the model is linearized there,

    M dq'' + C dq' + K dq = 0,    K = df/dq (q_eq, 0),  C = df/dq' (q_eq, 0).

Undamped modes solve ``K phi = w^2 M phi`` (mass-normalized, ``Phi^T M Phi = I``). Damping
ratios come from the complex eigenvalues ``lambda`` of the quadratic problem
``(lambda^2 M + lambda C + K) u = 0`` (state-space form), paired with the undamped modes by
their modal assurance criterion: ``w0 = sqrt(lambda lambda*)``, ``zeta = -Re(lambda) / w0``.
With proportional damping (``Phi^T C Phi`` diagonal) this is ``C_jj / (2 w_j)`` exactly and
the complex shapes are the real ones; otherwise the complex shapes are reported too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment, minimize

from qvsym.codegen.loader import time_domain
from qvsym.errors import InputError
from qvsym.modal.autonomous import free_parameters
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, StatusMixin, status_fields

__all__ = ["LinearModes", "modes", "static_equilibrium", "potential_energy", "PROPORTIONAL_TOLERANCE"]

#: Phi^T C Phi counts as diagonal when its off-diagonal entries are below this share of its diagonal
PROPORTIONAL_TOLERANCE = 1e-9
#: a squared natural frequency counts as zero below this share of the largest one
SINGULAR_TOLERANCE = 1e-10
#: the probe frequency (rad/s) at which the time-independent free force is evaluated
_W = 1.0


@dataclass(frozen=True, eq=False)
class LinearModes(StatusMixin):
    """Linear modes of a model at its static equilibrium.

    Attributes
    ----------
    model : Model
        The model with the parameter values used (excitation still on).
    equilibrium : ndarray, shape (n,)
        Static equilibrium q_eq (units of the coordinates).
    mass, stiffness, damping : ndarray, shape (n, n)
        M, K = df/dq and C = df/dq' at (q_eq, 0).
    omega : ndarray, shape (n,)
        Undamped natural frequencies (rad/s), ascending; mode j + 1 is column j.
    shapes : ndarray, shape (n, n)
        Mass-normalized mode shapes, column j for mode j + 1 (``Phi^T M Phi = I``); each
        column's largest kinetic-energy component is positive.
    damping_ratio : ndarray, shape (n,)
        Modal damping ratios zeta_j from the complex eigenvalues (dimensionless).
    damped_omega : ndarray, shape (n,)
        Damped natural frequencies |Im lambda_j| (rad/s; 0 for an overdamped mode).
    eigenvalues : ndarray, shape (n,), complex
        lambda_j with Im >= 0 (1/s).
    complex_shapes : ndarray, shape (n, n), complex
        Displacement parts of the complex modes, column j normalized to u^H M u = 1 with its
        largest kinetic-energy component real and positive (the real shapes when damping is
        proportional).
    modal_damping : ndarray, shape (n, n)
        Phi^T C Phi (1/s).
    proportional : bool
        True when ``modal_damping`` is diagonal (classical normal modes).
    switched_off : tuple of str
        Excitation parameters set to zero for the analysis.
    status, message : int, str
        :data:`qvsym.results.COMPLETE`; the message says how the equilibrium was found.
    """

    model: object
    equilibrium: np.ndarray
    mass: np.ndarray = field(repr=False)
    stiffness: np.ndarray = field(repr=False)
    damping: np.ndarray = field(repr=False)
    omega: np.ndarray
    shapes: np.ndarray = field(repr=False)
    damping_ratio: np.ndarray
    damped_omega: np.ndarray = field(repr=False)
    eigenvalues: np.ndarray = field(repr=False)
    complex_shapes: np.ndarray = field(repr=False)
    modal_damping: np.ndarray = field(repr=False)
    proportional: bool = True
    switched_off: tuple = ()
    status: int = COMPLETE
    message: str = "complete"

    @property
    def frequency_hz(self) -> np.ndarray:
        """Undamped natural frequencies in Hz, shape (n,)."""
        return self.omega / (2 * np.pi)

    @property
    def n_modes(self) -> int:
        return int(self.omega.size)

    def dominant_dof(self, mode) -> int:
        """Index of the DOF with the largest kinetic-energy share in ``mode`` (1-based)."""
        phi = self.shapes[:, self.index(mode)]
        return int(np.argmax(np.abs(phi * (self.mass @ phi))))

    def index(self, mode) -> int:
        """0-based column of ``mode`` (1-based); InputError when out of range."""
        if isinstance(mode, bool) or not isinstance(mode, (int, np.integer)):
            raise InputError(f"mode must be a whole number 1..{self.n_modes}, got {mode!r}")
        if not 1 <= int(mode) <= self.n_modes:
            raise InputError(f"mode {mode} does not exist: {self.model.name} has modes 1..{self.n_modes}")
        return int(mode) - 1

    def to_json(self):
        """A JSON-ready dict (shapes per mode, complex values as [re, im])."""
        coords = list(self.model.coordinates)
        return {
            "model": self.model.name,
            "params": dict(self.model.params),
            "coordinates": coords,
            "equilibrium": self.equilibrium.tolist(),
            "omega": self.omega.tolist(),
            "frequency_hz": self.frequency_hz.tolist(),
            "damping_ratio": self.damping_ratio.tolist(),
            "damped_omega": self.damped_omega.tolist(),
            "eigenvalues": [[float(v.real), float(v.imag)] for v in self.eigenvalues],
            "shapes": self.shapes.T.tolist(),
            "complex_shapes": [[[float(v.real), float(v.imag)] for v in col] for col in self.complex_shapes.T],
            "mass": self.mass.tolist(),
            "stiffness": self.stiffness.tolist(),
            "damping": self.damping.tolist(),
            "modal_damping": self.modal_damping.tolist(),
            "proportional": bool(self.proportional),
            "switched_off": list(self.switched_off),
            **status_fields(self),
        }

    def summary(self) -> str:
        """A text table: mode, frequency (rad/s, Hz), damping ratio, dominant coordinate."""
        rows = [f"{self.model.name}: linear modes at q_eq = "
                + ", ".join(f"{c} = {v:.6g}" for c, v in zip(self.model.coordinates, self.equilibrium))
                + ("" if self.proportional else " (non-proportional damping: complex modes)")]
        rows.append("  mode   w (rad/s)      f (Hz)   damping ratio   dominant   shape (mass-normalized)")
        for j in range(self.n_modes):
            dof = self.model.coordinates[self.dominant_dof(j + 1)]
            shape = ", ".join(f"{v:+.4g}" for v in self.shapes[:, j])
            rows.append(f"  {j + 1:4d} {self.omega[j]:11.6g} {self.frequency_hz[j]:11.6g} {self.damping_ratio[j]:15.6g}"
                        f"   {dof:>8s}   [{shape}]")
        return "\n".join(rows)

    def plot(self, ax=None, **bar):
        """Bar chart of the mass-normalized mode shapes (one group of bars per coordinate).
        Returns the matplotlib Axes."""
        from qvsym.plotting.modes import plot_linear_modes

        return plot_linear_modes(self, ax=ax, **bar)


def potential_energy(time, params, q, q_ref, nodes=8):
    """V(q) - V(q_ref) (J) as the line integral of the static force f(., 0) from q_ref to q.

    Gauss-Legendre quadrature with ``nodes`` points on the segment: exact for polynomial
    forces of degree below 2 nodes. ``q`` has shape (n, *B)."""
    s, wts = np.polynomial.legendre.leggauss(int(nodes))
    s, wts = 0.5 * (s + 1.0), 0.5 * wts
    q = np.asarray(q, dtype=float)
    d = q - np.reshape(q_ref, (-1,) + (1,) * (q.ndim - 1))
    total = np.zeros(q.shape[1:])
    for si, wi in zip(s, wts):
        x = np.reshape(q_ref, d.shape[:1] + (1,) * (q.ndim - 1)) + si * d
        f = np.asarray(_still_force(time, params, x))
        total = total + wi * np.sum(f * d, axis=0)
    return total


def _still_force(time, params, q):
    """f(q, 0) of the free system, shape (n, *B) for q of shape (n, *B)."""
    q = np.asarray(q, dtype=float)
    return np.asarray(time.force(q, np.zeros_like(q), 0.0, _W, params), dtype=float)


def _tangents(time, params, q):
    K, C = time.force_tangents(q, np.zeros_like(q), 0.0, _W, params)
    return np.atleast_2d(np.asarray(K, dtype=float)), np.atleast_2d(np.asarray(C, dtype=float))


def _newton(time, params, q, max_iterations=60):
    """Newton with backtracking on |f| from q; returns q or None."""
    q = np.array(q, dtype=float)
    f = np.asarray(_still_force(time, params, q), dtype=float)
    for _ in range(max_iterations):
        if not np.any(f):
            return q
        K, _ = _tangents(time, params, q)
        try:
            dq = np.linalg.solve(K, -f)
        except np.linalg.LinAlgError:  # fallback: singular tangent stiffness: a least-squares step, judged below
            dq = np.linalg.lstsq(K, -f, rcond=None)[0]
        step = 1.0
        while step > 1e-6:
            trial = q + step * dq
            ft = np.asarray(_still_force(time, params, trial), dtype=float)
            if np.all(np.isfinite(ft)) and np.linalg.norm(ft) < max(np.linalg.norm(f), 1e-300) * (1 - 1e-4 * step) \
                    or np.linalg.norm(ft) == 0.0:
                break
            step *= 0.5
        q, f = trial, ft
        if np.max(np.abs(step * dq)) <= 1e-14 * (1.0 + np.max(np.abs(q))):
            return q
    return q if np.all(np.isfinite(q)) and np.linalg.norm(f) < 1e-9 * (1.0 + np.linalg.norm(_tangents(time, params, q)[0])) \
        else None


def _descend(time, params, q_saddle, direction):
    """From a saddle, along its negative-curvature direction, down to a minimum of V (or None)."""
    v = direction / np.linalg.norm(direction)
    best = None
    for sign in (1.0, -1.0):
        for s in np.logspace(-6, 6, 121):
            K, _ = _tangents(time, params, q_saddle + sign * s * v)
            if v @ K @ v > 0:
                start = q_saddle + 2.0 * sign * s * v
                res = minimize(lambda x: float(potential_energy(time, params, x[:, None], q_saddle)[0]), start,
                               jac=lambda x: np.asarray(_still_force(time, params, x), dtype=float),
                               hess=lambda x: _tangents(time, params, x)[0], method="trust-exact",
                               options={"initial_trust_radius": s, "gtol": 1e-12, "maxiter": 200})
                q = _newton(time, params, res.x)
                if q is not None and np.linalg.eigvalsh(_sym(_tangents(time, params, q)[0])).min() > 0:
                    V = float(potential_energy(time, params, q[:, None], q_saddle)[0])
                    if best is None or V < best[1]:
                        best = (q, V)
                break
    return None if best is None else best[0]


def _sym(K):
    return 0.5 * (K + K.T)


def static_equilibrium(model, *, guess=None, free=None):
    """The stable static equilibrium of the free system of ``model``.

    Newton from ``guess`` (default q = 0); when the equilibrium found is unstable, a descent of
    the potential from it along its negative-curvature direction looks for a stable one.

    Returns
    -------
    q_eq : ndarray, shape (n,)
    how : str
        One line saying how it was found.

    Raises
    ------
    InputError
        No equilibrium found, none stable, or a singular stiffness there (zero frequency).
    """
    model = load_model(model)
    time = time_domain(model)
    names = model.parameter_names
    if free is None:
        free = free_parameters(time, model.parameter_vector(), names, model_name=f"model {model.name!r}")
    p = free.params
    n = model.n_dof
    q0 = np.zeros(n) if guess is None else np.asarray(guess, dtype=float).reshape(-1)
    if q0.shape != (n,) or not np.all(np.isfinite(q0)):
        raise InputError(f"equilibrium guess must be {n} finite numbers (one per coordinate), got {guess!r}")
    q = _newton(time, p, q0)
    if q is None:
        raise InputError(f"no static equilibrium of {model.name} found by Newton from q = {q0.tolist()}: "
                         "give a guess near one (equilibrium=...)")
    how = f"static equilibrium by Newton from q = {q0.tolist()}"
    M = np.atleast_2d(np.asarray(time.mass(p), dtype=float))
    lam, vec = scipy.linalg.eigh(_sym(_tangents(time, p, q)[0]), M)
    top = max(float(np.max(np.abs(lam))), 1e-300)
    if lam[0] < -SINGULAR_TOLERANCE * top:
        stable = _descend(time, p, q, vec[:, 0])
        if stable is None:
            raise InputError(f"{model.name} has no stable static equilibrium: at q = {_fmt(q)} the stiffness has a "
                             f"negative eigenvalue (w^2 = {lam[0]:.4g} 1/s^2) and the potential has no minimum "
                             "nearby; check the signs of the stiffness parameters")
        how = f"stable equilibrium by descent from the unstable one at q = {_fmt(q)}"
        q = stable
        lam = scipy.linalg.eigh(_sym(_tangents(time, p, q)[0]), M, eigvals_only=True)
        top = max(float(np.max(np.abs(lam))), 1e-300)
    if abs(lam[0]) <= SINGULAR_TOLERANCE * top:
        raise InputError(f"{model.name} has a singular stiffness at its equilibrium q = {_fmt(q)}: mode 1 has zero "
                         "frequency (a rigid-body or purely nonlinear motion); add a linear spring to every "
                         "coordinate or fix the free one")
    return q, how


def _fmt(q):
    return "[" + ", ".join(f"{v:.4g}" for v in q) + "]"


def modes(model, *, equilibrium=None):
    """Linear modes of ``model`` at its static equilibrium.

    Parameters
    ----------
    model : Model or str
        A model, or a preset name / .toml path. The excitation is switched off by the tool.
    equilibrium : array_like, shape (n,), optional
        Starting guess of the static equilibrium for Newton (default q = 0).

    Returns
    -------
    LinearModes

    Raises
    ------
    InputError
        No stable equilibrium, a singular stiffness (a zero frequency), or a model whose
        excitation cannot be switched off.
    """
    model = load_model(model)
    time = time_domain(model)
    free = free_parameters(time, model.parameter_vector(), model.parameter_names, model_name=f"model {model.name!r}")
    q_eq, how = static_equilibrium(model, guess=equilibrium, free=free)
    p = free.params
    M = np.atleast_2d(np.asarray(time.mass(p), dtype=float))
    K, C = _tangents(time, p, q_eq)
    lam, Phi = scipy.linalg.eigh(_sym(K), M)
    omega = np.sqrt(lam)
    for j in range(Phi.shape[1]):
        phi = Phi[:, j]
        i = int(np.argmax(np.abs(phi * (M @ phi))))
        Phi[:, j] = phi if phi[i] >= 0 else -phi
    Cm = Phi.T @ C @ Phi
    off = Cm - np.diag(np.diag(Cm))
    proportional = bool(np.max(np.abs(off), initial=0.0) <= PROPORTIONAL_TOLERANCE * max(np.max(np.abs(Cm)), 1e-300)
                        or not np.any(Cm))
    eigenvalues, zeta, damped, U = _complex_modes(M, C, K, Phi)
    if proportional:
        U = Phi.astype(complex)
    message = how
    if np.max(np.abs(K - K.T)) > 1e-9 * np.max(np.abs(K)):
        message += "; the stiffness is not symmetric (circulatory forces): its symmetric part was used"
    return LinearModes(model=model, equilibrium=q_eq, mass=M, stiffness=K, damping=C, omega=omega, shapes=Phi,
                       damping_ratio=zeta, damped_omega=damped, eigenvalues=eigenvalues, complex_shapes=U,
                       modal_damping=Cm, proportional=proportional, switched_off=free.forcing, message=message)


def _complex_modes(M, C, K, Phi):
    """Eigenvalues with Im >= 0, damping ratios, damped frequencies and complex shapes,
    paired with the undamped modes (columns of Phi) by the modal assurance criterion."""
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    lam, V = scipy.linalg.eig(A)
    U = V[:n]
    mac = np.abs(Phi.T @ M @ U) ** 2 / (np.real(np.einsum("ik,ij,jk->k", U.conj(), M, U)) + 1e-300)
    rows, cols = linear_sum_assignment(-np.repeat(mac, 2, axis=0))
    eig = np.zeros(n, complex)
    zeta, damped = np.zeros(n), np.zeros(n)
    shapes = np.zeros((n, n), complex)
    for j in range(n):
        a, b = lam[cols[rows == 2 * j][0]], lam[cols[rows == 2 * j + 1][0]]
        pick = cols[rows == 2 * j][0] if a.imag >= b.imag else cols[rows == 2 * j + 1][0]
        w0 = math.sqrt(abs((a * b).real))
        zeta[j] = -float((a + b).real) / (2 * w0)
        damped[j] = abs(float(lam[pick].imag))
        eig[j] = lam[pick] if lam[pick].imag >= 0 else lam[pick].conj()
        u = U[:, pick] if lam[pick].imag >= 0 else U[:, pick].conj()
        u = u / np.sqrt(np.real(u.conj() @ M @ u))
        i = int(np.argmax(np.abs(u * (M @ u))))
        shapes[:, j] = u * (abs(u[i]) / u[i])
    return eig, zeta, damped, shapes
