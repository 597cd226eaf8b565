"""Augmented systems whose solutions are bifurcation points: the equations of two-parameter loci.

A locus is a curve of bifurcation points in the plane of two parameters (a, b), each the
exciter frequency ``"omega"`` (w, rad/s) or a model parameter. Its points solve an augmented
system G(Y, b) = 0 in the unknowns Y = (Q, a[, kappa]) at given b, which is a
:class:`~qvsym.hb.branch.Problem` over the extended unknowns (``evaluate(Y, b)`` returns
``(G, dG/dY, dG/db)``), so the continuation core traces it like a branch.

The augmentation is minimal (Govaerts, *Numerical Methods for Bifurcations of Dynamical
Equilibria*, SIAM 2000): the singular matrix A of the bifurcation is bordered::

    [ A    b_ ] [ v ]   [ 0 ]
    [ c_^T  0 ] [ g ] = [ 1 ],

with vectors ``b_``, ``c_`` close to its left and right null vectors, and the scalar g(Q, a, b)
vanishes exactly where A is singular. Its derivatives are g_z = -w^T A_z v, with w from the
transposed bordered system. They need the derivatives of A, which come exactly from the
second-order companion modules (:mod:`qvsym.codegen.second_order`), not from differences.

================== =============================================== ==========================
kind               singular matrix A                               unknowns Y, equations
================== =============================================== ==========================
fold               J_Q = dR/dQ of the branch                        (Q, a); R = 0, g = 0
period-doubling    the odd-harmonic block of the v = 2 Jacobian     (Q, a); R = 0, g = 0
                   at the embedded v = 1 orbit (2H harmonics)
neimark-sacker     Hill's pencil J_Q - kappa^2 L2 + i kappa L1      (Q, a, kappa); R = 0,
                   at the exponent s = i kappa (complex, v, w too)  Re g = 0, Im g = 0
================== =============================================== ==========================

Period doubling: a v = 1 orbit written in the v = 2 ansatz (harmonic k -> 2k) has a Jacobian
that splits exactly into the even block (the v = 1 Jacobian) and the odd block (harmonics
1, 3, ... of w/2); the odd block is Hill's matrix of the v = 2 problem at s = 0 restricted to
period-2 perturbations, so it is singular exactly when a Floquet multiplier is -1 (it agrees
with the Hill test of the v = 1 curve to the Newton tolerance). Neimark-Sacker: a pair of
Hill exponents +-i kappa on the imaginary axis, the condition the frequency response's
test function locates (docs/design.md section 7.3); kappa (rad/s) is an extra unknown.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from qvsym.codegen.loader import load_second_order
from qvsym.errors import InputError
from qvsym.hb.branch import Problem
from qvsym.hb.layout import Layout
from qvsym.hb.stability import hill_matrices
from qvsym.hb.switching import embed_subharmonic
from qvsym.hb.system import harmonic_system

__all__ = ["LocusParameters", "LocusProblem", "FoldProblem", "PeriodDoublingProblem", "NeimarkSackerProblem",
           "bordered", "OMEGA", "LOCUS_KINDS"]

#: the name of the exciter frequency as a locus parameter
OMEGA = "omega"
#: the kinds of loci, and the short names the command line accepts
LOCUS_KINDS = {"fold": "fold", "pd": "period-doubling", "ns": "neimark-sacker"}


def bordered(A, b, c):
    """The bordered system of a (nearly) singular matrix A (n, n), real or complex.

    Solves [[A, b], [c^T, 0]] [v; g] = [0; 1] and its transpose [[A^T, c], [b^T, 0]] [w; h] = [0; 1].
    Returns (v, w, g): g vanishes where A is singular, v and w are then its right and left
    (A^T w = 0) null vectors, normalized by c^T v = 1 and b^T w = 1.
    """
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1), dtype=np.result_type(A, b, c))
    M[:n, :n], M[:n, n], M[n, :n] = A, b, c
    rhs = np.zeros(n + 1, dtype=M.dtype)
    rhs[n] = 1.0
    x = np.linalg.solve(M, rhs)  # two plain solves: cheaper than one LU with scipy's wrappers at this size
    y = np.linalg.solve(M.T, rhs)
    return x[:n], y[:n], x[n]


def initial_borders(A):
    """Border vectors (b, c) of A from its smallest singular triplet: b the left singular
    vector, c the conjugate right one, so that the bordered matrix is well conditioned."""
    U, _, Vh = np.linalg.svd(A)
    return U[:, -1].copy(), Vh[-1].copy()


@dataclass(frozen=True, eq=False)
class LocusParameters:
    """The two parameters (a, b) of a locus and their place in R(Q, w; p).

    Attributes
    ----------
    system : HarmonicSystem
        The v = 1 system, with the fixed values of the other parameters.
    names : (str, str)
        ``"omega"`` or a model parameter name, each; the first is a, the second b.
    omega : float or None
        The fixed exciter frequency (rad/s) when neither name is ``"omega"``.
    """

    system: object
    names: tuple
    omega: float | None = None

    def __post_init__(self):
        names = tuple(self.names)
        model = self.system.model
        if len(names) != 2 or names[0] == names[1]:
            raise InputError(f"a locus needs two different parameters, got {names}")
        for n in names:
            if n != OMEGA and n not in model.parameter_names:
                raise InputError(f"unknown parameter {n!r}; the parameters of {model.name} are "
                                 f"{', '.join(model.parameter_names)} (or omega)")
        if OMEGA not in names and self.omega is None:
            raise InputError("neither locus parameter is omega: give the fixed exciter frequency (rad/s)")
        object.__setattr__(self, "names", names)

    @property
    def parameter_indices(self):
        """Columns in dR/dp of the locus parameters that are model parameters."""
        return [self.index(n) for n in self.names if n != OMEGA]

    def index(self, name):
        """Column of ``name`` in dR/dp (None for omega)."""
        return None if name == OMEGA else list(self.system.model.parameter_names).index(name)

    def point(self, a, b):
        """(w (rad/s), p (P,)) at a, b."""
        w = self.omega
        p = np.array(self.system.params, dtype=float)
        for name, value in zip(self.names, (a, b)):
            if name == OMEGA:
                w = value
            else:
                p[self.index(name)] = value
        return float(w), p

    def column(self, name, d_w, d_p):
        """The derivative in ``name`` from a derivative in w (..,) and in p (.., P)."""
        return d_w if name == OMEGA else d_p[..., self.index(name)]


@dataclass(frozen=True, eq=False)
class Condition:
    """The bifurcation condition at one point: g (m,) with its derivatives and null vectors."""

    g: np.ndarray
    g_Q: np.ndarray          # (m, N)
    g_w: np.ndarray          # (m,)
    g_p: np.ndarray          # (m, P): the columns of the locus parameters (others may be left 0)
    g_x: np.ndarray          # (m, extra): derivatives in the extra unknowns (kappa)
    right: np.ndarray        # v
    left: np.ndarray         # w
    tests: dict = field(default_factory=dict)


def _real_rows(z):
    """Complex values (m,) or (m, k) -> real rows [Re; Im]."""
    return np.concatenate([np.real(z), np.imag(z)], axis=0)


@dataclass(frozen=True, eq=False)
class LocusProblem(Problem):
    """G(Y, b) = [R(Q, a, b); g(Q, a, b[, kappa])] = 0 with Y = (Q, a[, kappa]).

    ``system`` is the v = 1 harmonic system, ``parameter`` the name of b, ``space`` maps
    (a, b) to (w, p), ``second`` is the system's second-order module and ``borders`` the
    pair (``b_``, ``c_``) of :func:`bordered` (set by :meth:`at` from a point near the locus, renewed
    along it by :meth:`renewed`).
    """

    space: LocusParameters = None
    borders: tuple = None
    second: object = field(default=None, repr=False)
    _last: dict = field(default_factory=dict, init=False, repr=False, compare=False)  # the last evaluation

    kind = ""
    extra = 0          # unknowns beyond (Q, a)

    @property
    def size(self) -> int:
        """Length of Y."""
        return self.system.size + 1 + self.extra

    def split(self, Y):
        N = self.system.size
        return Y[:N], Y[N], Y[N + 1:]

    def matrix(self, Q, w, p, x, J):
        """The matrix A that is singular at the bifurcation."""
        raise NotImplementedError

    def condition(self, Q, w, p, x, J) -> Condition:
        raise NotImplementedError

    def at(self, Y, b):
        """The same problem with borders from the smallest singular triplet of A at (Y, b)."""
        Q, a, x = self.split(np.asarray(Y, dtype=float))
        w, p = self.space.point(a, b)
        J = np.asarray(self.system.jacobian(Q, w, p)[0], dtype=float)
        return replace(self, borders=initial_borders(self.matrix(Q, w, p, x, J)))

    def renewed(self, cond: Condition):
        """The same problem with borders from the null vectors of ``cond`` (keeps them well
        conditioned along the locus; the zero set of g does not change)."""
        return replace(self, borders=(np.conj(cond.left) / np.linalg.norm(cond.left),
                                      np.conj(cond.right) / np.linalg.norm(cond.right)))

    def evaluate_all(self, Y, b):
        """(G, dG/dY, dG/db, Condition) at (Y, b) (the last evaluation is remembered: the
        corrector's final one is asked for again by the tracer)."""
        Y = np.asarray(Y, dtype=float)
        key = (Y.tobytes(), float(b))
        if key not in self._last:
            self._last.clear()
            self._last[key] = self._evaluate(Y, float(b))
        return self._last[key]

    def _evaluate(self, Y, b):
        system, space = self.system, self.space
        Q, a, x = self.split(Y)
        w, p = space.point(a, b)
        R, J, Jw = (np.asarray(v, dtype=float) for v in system.residual_jacobian(Q, w, p))
        Jp = np.asarray(system.jacobian_params(Q, w, p), dtype=float)
        c = self.condition(Q, w, p, x, J)
        N, m = system.size, c.g.size
        G = np.concatenate([R, c.g])
        GY = np.zeros((N + m, self.size))
        GY[:N, :N] = J
        GY[:N, N] = space.column(space.names[0], Jw, Jp)
        GY[N:, :N] = c.g_Q
        GY[N:, N] = space.column(space.names[0], c.g_w, c.g_p)
        GY[N:, N + 1:] = c.g_x
        Gb = np.concatenate([space.column(space.names[1], Jw, Jp), space.column(space.names[1], c.g_w, c.g_p)])
        return G, GY, Gb, c

    def evaluate(self, Y, lam):
        """(G (N + m,), dG/dY (N + m, N + 1 + extra), dG/db (N + m,)): the Problem interface."""
        G, GY, Gb, _ = self.evaluate_all(Y, lam)
        return G, GY, Gb


@dataclass(frozen=True, eq=False)
class FoldProblem(LocusProblem):
    """Fold (limit point) locus: R = 0 and J_Q singular."""

    kind = "fold"

    def matrix(self, Q, w, p, x, J):
        return J

    def condition(self, Q, w, p, x, J):
        v, wl, g = bordered(J, *self.borders)
        JQv, Jwv, Jpv = (np.asarray(t, dtype=float) for t in self.second.jacobian_directional(Q, w, p, v))
        # cusp: the quadratic coefficient w^T B(v, v) of the fold's normal form vanishes
        cusp = float(wl @ JQv @ v) / (np.linalg.norm(wl) * np.linalg.norm(v) ** 2)
        return Condition(np.array([g]), -(wl @ JQv)[None, :], np.array([-(wl @ Jwv)]), -(wl @ Jpv)[None, :],
                         np.zeros((1, 0)), v, wl, {"cusp": cusp})


@dataclass(frozen=True, eq=False)
class PeriodDoubling:
    """The v = 2 embedding of a v = 1 system: Q2 = E Q, the odd-harmonic indices, and the
    v = 2 system with 2H harmonics and its second-order module."""

    system: object
    second: object
    embedding: np.ndarray     # E, (N2, N)
    odd: np.ndarray           # indices of the odd harmonics of w/2 in Q2

    @classmethod
    def of(cls, system):
        H = system.harmonics
        s2 = harmonic_system(system.model, 2 * H, 2, method="closed-form")
        E = np.column_stack([embed_subharmonic(e, system.layout, 2)[0] for e in np.eye(system.size)])
        lay = Layout(system.layout.coordinates, 2 * H, 2)
        odd = np.array(sorted(lay.index(i, k, t) for i in range(lay.n_dof) for k in range(1, 2 * H, 2) for t in "cs"))
        return cls(s2, load_second_order(s2.model, 2 * H, 2), E, odd)

    def odd_block(self, Q, w, p):
        """(J2 at the embedded orbit (N2, N2), its odd block)."""
        J2 = np.asarray(self.system.jacobian(self.embedding @ Q, w, p)[0], dtype=float)
        return J2, J2[np.ix_(self.odd, self.odd)]


@dataclass(frozen=True, eq=False)
class PeriodDoublingProblem(LocusProblem):
    """Period-doubling locus: R = 0 and the odd-harmonic block of the v = 2 Jacobian singular."""

    doubling: PeriodDoubling = field(default=None, repr=False)

    kind = "period-doubling"

    def matrix(self, Q, w, p, x, J):
        return self.doubling.odd_block(Q, w, p)[1]

    def condition(self, Q, w, p, x, J):
        d = self.doubling
        _, A = d.odd_block(Q, w, p)
        v, wl, g = bordered(A, *self.borders)
        vf, wf = np.zeros(d.embedding.shape[0]), np.zeros(d.embedding.shape[0])
        vf[d.odd], wf[d.odd] = v, wl
        JQv, Jwv, Jpv = (np.asarray(t, dtype=float)
                         for t in d.second.jacobian_directional(d.embedding @ Q, w, p, vf))
        return Condition(np.array([g]), -(wf @ JQv @ d.embedding)[None, :], np.array([-(wf @ Jwv)]),
                         -(wf @ Jpv)[None, :], np.zeros((1, 0)), v, wl)


@dataclass(frozen=True, eq=False)
class NeimarkSackerProblem(LocusProblem):
    """Neimark-Sacker locus: R = 0 and Hill's pencil P(kappa) = J_Q - kappa^2 L2 + i kappa L1
    singular, with kappa (rad/s, the imaginary part of the Floquet exponent) an unknown."""

    kind = "neimark-sacker"
    extra = 1

    def _pencil(self, Q, w, p, kappa, J):
        L2, L1, _ = hill_matrices(self.system, Q, w, p, J_Q=J)
        return J - kappa ** 2 * L2 + 1j * kappa * L1, L2, L1

    def matrix(self, Q, w, p, x, J):
        return self._pencil(Q, w, p, float(x[0]), J)[0]

    def condition(self, Q, w, p, x, J):
        system, so, space = self.system, self.second, self.space
        kappa = float(x[0])
        P, L2, L1 = self._pencil(Q, w, p, kappa, J)
        v, wl, g = bordered(P, *self.borders)
        N, n = system.size, system.layout.n_dof
        H, nu = system.harmonics, system.subharmonic
        # dJ/dQ_k v for complex v: the directional derivatives are linear in v (two scalar calls
        # are much faster than one batch of two)
        re, im = (tuple(np.asarray(t, dtype=float) for t in so.jacobian_directional(Q, w, p, part))
                  for part in (v.real, v.imag))
        JQv, Jwv, Jpv = (r + 1j * i for r, i in zip(re, im))
        X = np.asarray(so.velocity_jacobian_directional(Q[:, None], w, p, np.eye(N)), dtype=float)  # dD/dQ_k
        Dw, Dp = (np.asarray(t, dtype=float) for t in so.velocity_jacobian_derivatives(Q, w, p))
        M = np.atleast_2d(np.asarray(system.mass(p), dtype=float))
        nabla = _derivative_matrix(H)
        g_Q = -(wl @ JQv + 1j * kappa * np.einsum("i,ijk,j->k", wl, X, v))
        dL1_dw = Dw + (2.0 / nu) * np.kron(nabla, M)
        g_w = -(wl @ Jwv + 1j * kappa * (wl @ dL1_dw @ v))
        # dP/dp only for the parameters of the locus (the other columns are not needed)
        g_p = np.zeros(len(p), dtype=complex)
        Mp = np.asarray(system.time.mass_params(p), dtype=float).reshape(n, n, -1)
        for k in space.parameter_indices:
            dL2 = np.kron(np.eye(2 * H + 1), Mp[:, :, k])
            dL1 = Dp[:, :, k] + (2.0 * w / nu) * np.kron(nabla, Mp[:, :, k])
            g_p[k] = -(wl @ Jpv[:, k] + wl @ ((-kappa ** 2) * dL2 + 1j * kappa * dL1) @ v)
        g_k = -(wl @ ((-2.0 * kappa) * L2 + 1j * L1) @ v)
        return Condition(_real_rows(np.array([g])), _real_rows(g_Q[None, :]), _real_rows(np.array([g_w])),
                         _real_rows(g_p[None, :]), _real_rows(np.array([[g_k]])), v, wl)


def _derivative_matrix(harmonics):
    """d/dtheta on the coefficients of one DOF, (2H + 1, 2H + 1)."""
    d = np.zeros((2 * harmonics + 1, 2 * harmonics + 1))
    for k in range(1, harmonics + 1):
        d[2 * k - 1, 2 * k] = k
        d[2 * k, 2 * k - 1] = -k
    return d
