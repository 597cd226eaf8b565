"""The continuation core: a branch problem R(Q, lam) = 0, its points, tangent and corrector.

Shared by the branch tracer (:mod:`qvsym.hb.continuation`), the location of bifurcations
(:mod:`qvsym.hb.detection`) and branch switching (:mod:`qvsym.hb.switching`).

Unknowns are scaled, z = (Q / q_s, lam / lam_s), with q_s the size of Q at the current point
and lam_s the width of the range, so branches of 1e-6 m and of 0.1 m are traced alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Problem", "FixedParamsProblem", "ContinuationSettings", "BranchPoint", "scale_of", "tangent", "keeps_direction",
           "correct"]


@dataclass(frozen=True, eq=False)
class Problem:
    """R(Q, lam) = 0 for one continuation variable lam.

    ``parameter`` None: lam is the excitation frequency w (rad/s); otherwise lam is the
    value of that model parameter and ``omega`` is fixed.
    """

    system: object
    parameter: str | None = None
    omega: float | None = None

    @property
    def index(self):
        return None if self.parameter is None else list(self.system.model.parameter_names).index(self.parameter)

    def omega_params(self, lam):
        """(omega, params (P,)) at lam."""
        if self.parameter is None:
            return float(lam), self.system.params
        p = np.array(self.system.params, dtype=float)
        p[self.index] = lam
        return float(self.omega), p

    def evaluate(self, Q, lam):
        """(R (N,), J_Q (N, N), dR/dlam (N,))."""
        w, p = self.omega_params(lam)
        if self.parameter is None:
            R, J, Jw = self.system.residual_jacobian(Q, w, p)
            return np.asarray(R, dtype=float), np.asarray(J, dtype=float), np.asarray(Jw, dtype=float)
        R, J, _ = self.system.residual_jacobian(Q, w, p)
        Jp = np.asarray(self.system.jacobian_params(Q, w, p), dtype=float)[:, self.index]
        return np.asarray(R, dtype=float), np.asarray(J, dtype=float), Jp


@dataclass
class ContinuationSettings:
    """Step control and corrector settings of pseudo-arclength continuation.

    Attributes
    ----------
    tol : float
        Newton converges when the largest scaled correction is below ``tol``.
    max_newton : int
        Newton iterations per corrector call before the step is halved.
    ds_min, ds_max, ds0 : float
        Smallest, largest and first arclength step, in scaled unknowns.
    min_cos : float
        Smallest cosine between consecutive tangents (a sharper turn halves the step).
    target_newton : int
        Iterations per step the step control aims at (fewer: longer steps; 3 more: halve).
    """

    tol: float = 1e-10
    max_newton: int = 10
    ds_min: float = 1e-9
    ds_max: float = 0.05
    ds0: float = 0.005
    min_cos: float = 0.85
    target_newton: int = 3


class BranchPoint:
    """A converged point of the branch with its tangent and test functions."""

    __slots__ = ("Q", "lam", "J", "Jl", "t", "scale", "mu", "mu_method", "tests", "newton", "ds")

    def __init__(self, Q, lam, J, Jl, t, scale, newton, ds):
        self.Q, self.lam, self.J, self.Jl, self.t, self.scale = Q, lam, J, Jl, t, scale
        self.mu, self.tests, self.newton, self.ds = None, None, newton, ds
        self.mu_method = None   # how mu was computed: a method label of qvsym.hb.stability.floquet_multipliers


def scale_of(Q, lam_scale, q_floor):
    """Scale vector (N + 1,) of the unknowns (Q, lam): max |Q| (at least ``q_floor``), then ``lam_scale``."""
    return np.concatenate([np.full(Q.size, max(float(np.max(np.abs(Q))), q_floor)), [lam_scale]])


def keeps_direction(old, new, min_cos):
    """True when the tangent of ``new`` turns by less than arccos(``min_cos``) from that of
    ``old`` (both BranchPoint-like: ``t`` in the unknowns scaled by their own ``scale``); the
    step-acceptance test of every tracer."""
    t_old = old.t * old.scale / new.scale
    return bool(t_old @ new.t / np.linalg.norm(t_old) >= min_cos)


def tangent(J, Jl, scale, border):
    """Unit tangent in scaled unknowns, oriented so that border . t > 0."""
    A = np.column_stack([J, Jl]) * scale  # d R / d z
    B = np.vstack([A, border])
    rhs = np.zeros(B.shape[0])
    rhs[-1] = 1.0
    t = np.linalg.solve(B, rhs)
    return t / np.linalg.norm(t)


def correct(problem, y0, anchor, normal, ds, scale, settings, fixed_lam=None):
    """Correct y0 onto the branch on the hyperplane normal . (y - anchor) / scale = ds, or
    at fixed lam when ``fixed_lam`` is given. Returns (y, R, J, Jl, iterations) or None."""
    y = np.array(y0, dtype=float)
    N = y.size - 1
    if fixed_lam is not None:
        y[-1] = fixed_lam
    for it in range(1, settings.max_newton + 1):
        R, J, Jl = problem.evaluate(y[:N], y[-1])
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(J))):
            return None
        if fixed_lam is not None:
            try:
                dQ = np.linalg.solve(J, -R)
            except np.linalg.LinAlgError:  # fallback: a failed correction (None): callers shorten the step or refuse
                return None
            dy = np.concatenate([dQ, [0.0]])
        else:
            A = np.vstack([np.column_stack([J, Jl]), normal / scale])
            g = np.concatenate([R, [normal @ ((y - anchor) / scale) - ds]])
            try:
                dy = np.linalg.solve(A, -g)
            except np.linalg.LinAlgError:  # fallback: a failed correction (None): callers shorten the step or refuse
                return None
        y = y + dy
        if not np.all(np.isfinite(y)):
            return None
        if np.max(np.abs(dy / scale)) < settings.tol:
            R, J, Jl = problem.evaluate(y[:N], y[-1])
            return y, R, J, Jl, it
    return None


@dataclass(frozen=True, eq=False)
class FixedParamsProblem(Problem):
    """R(Q, w) = 0 in the frequency w at a given parameter vector ``params`` (P,)."""

    params: np.ndarray = None

    def omega_params(self, lam):
        return float(lam), self.params

    def evaluate(self, Q, lam):
        R, J, Jw = self.system.residual_jacobian(Q, float(lam), self.params)
        return np.asarray(R, dtype=float), np.asarray(J, dtype=float), np.asarray(Jw, dtype=float)
