"""Exact harmonic-balance projection of switched (piecewise-polynomial) forces.

The force is f = sum_S g_S prod_{j in S} H(s_j) with polynomial coefficients g_S and
polynomial switching functions s_j (:mod:`qvsym.codegen.switched`, generated module
``<stem>_piecewise``). Along the periodic state q(theta) = sum_k Q_k e_k(theta):

1. s_j(theta) and g_S(theta) are finite Fourier series (degree d H + r v for a polynomial of
   state degree d and forcing degree r v); their coefficients are computed exactly by the FFT
   of M > 2 x degree samples (no aliasing: the same numbers as the symbolic convolutions of
   the closed form);
2. the switching instants are the real roots of s_j(theta) (:func:`qvsym.piecewise.trig_roots.trig_roots`,
   companion matrix and Newton);
3. prod H(s_j) is 0 or 1 on each interval between instants: its Fourier coefficients are
   closed form, chi_k = (1 / 2 pi) sum over active intervals of (e^{-ik a} - e^{-ik b}) / (i k);
4. the projection of g_S prod H is the convolution of the two finite series: exact, with
   no sampling of the switch, so no staircase in the residual.

Jacobians (Leibniz rule): the same projections of dg/dq and dg/dq' (Galerkin products with
the basis) plus, where the force jumps (g_S not zero on s_j = 0, e.g. Coulomb sign(v)), the
boundary terms g_S(theta_r) phi_k(theta_r) (ds_j/dQ)(theta_r) / |s_j'(theta_r)| of each
instant theta_r. For a force continuous across its switches (stops with a gap, kinks of
stiffness or damping) they vanish and are skipped: the residual is then C^1 in Q.

:class:`PiecewiseModule` duck-types a generated harmonic module (same layout, scaling, names
and shapes as the closed form and :class:`~qvsym.hb.aft.AFTModule`).
"""

from __future__ import annotations

import logging
import math

import numpy as np

from qvsym.piecewise.trig_roots import evaluate_series, trig_roots

__all__ = ["PiecewiseModule", "piecewise_samples"]

log = logging.getLogger(__name__)


def piecewise_samples(switched, harmonics, subharmonic):
    """Samples M per period that give the Fourier coefficients of every s_j, g_S and of
    their derivatives exactly: the smallest power of two above twice the largest degree."""
    a, b = switched.FORCING_RATIO
    rv = math.ceil(a * subharmonic / b)
    degrees = list(switched.SWITCH_DEGREES) + list(switched.TERM_DEGREES)
    top = max(sd * harmonics + td * rv for sd, td in degrees)
    need = 2 * max(top, harmonics) + 1
    return max(16, 1 << (int(need) - 1).bit_length())


class PiecewiseModule:
    """The exact harmonic-balance residual of a switched-force model.

    Parameters
    ----------
    time_module : module
        The model's ``<stem>_time`` module (mass matrix).
    switched_module : module
        The model's generated ``<stem>_piecewise`` module.
    layout : qvsym.hb.layout.Layout
        The harmonic layout of the ansatz (H, v and the order of the unknowns; its
        ``basis(theta)`` gives the basis functions and their derivatives).
    """

    def __init__(self, time_module, switched_module, layout):
        self.time, self.switched = time_module, switched_module
        self.HARMONICS, self.SUBHARMONIC = int(layout.harmonics), int(layout.subharmonic)
        self.COORDINATES, self.PARAMETERS = time_module.COORDINATES, time_module.PARAMETERS
        self.N_DOF = time_module.N_DOF
        self.N_UNKNOWNS = self.N_DOF * (2 * self.HARMONICS + 1)
        self.MODEL, self.FINGERPRINT = time_module.MODEL, time_module.FINGERPRINT
        self.layout = layout
        self.UNKNOWNS = tuple(self.layout.names)
        self.samples = piecewise_samples(switched_module, self.HARMONICS, self.SUBHARMONIC)
        M, H = self.samples, self.HARMONICS
        self.theta = 2 * np.pi * np.arange(M) / M
        self.E, self.dE, self.ddE = self.layout.basis(self.theta)
        self.terms = tuple(tuple(S) for S in switched_module.TERMS)
        self.continuous = tuple(tuple(c) for c in switched_module.CONTINUOUS)
        a, b = switched_module.FORCING_RATIO
        rv = math.ceil(a * self.SUBHARMONIC / b)
        self.term_degree = np.array([sd * H + td * rv for sd, td in switched_module.TERM_DEGREES])
        self.switch_degree = np.array([sd * H + td * rv for sd, td in switched_module.SWITCH_DEGREES])
        self.jumps = any(not all(c) for c in self.continuous)
        # Galerkin index tables: two-sided coefficients a[j], j = -2H..2H, stored at j + 2H
        k = np.arange(H + 1)[:, None]
        l = np.arange(1, H + 1)[None, :]
        self._im, self._ip, self._i0 = k - l + 2 * H, k + l + 2 * H, np.arange(H + 1) + 2 * H
        self._l = np.arange(1, H + 1, dtype=float)
        self.last_switching = None  # instants of the last evaluated state (diagnostics)

    # ------------------------------------------------------------------ one state
    def _state(self, Q, w, p):
        """Samples of the state and the generated functions on the grid, for one point."""
        n, K, v = self.N_DOF, 2 * self.HARMONICS + 1, self.SUBHARMONIC
        C = np.asarray(Q, dtype=float).reshape(K, n)
        Om = w / v
        q = (self.E @ C).T
        dq = (self.dE @ C).T
        qd = dq * Om
        t = self.theta / Om
        return C, q, dq, qd, t, Om

    def _switching(self, q, qd, t, w, p):
        """Coefficients of every s_j, its instants and the intervals' step values."""
        sw = self.switched
        s = np.atleast_2d(sw.switches(q, qd, t, w, p))
        S = np.fft.rfft(s, axis=-1) / self.samples
        roots = [trig_roots(S[j, :self.switch_degree[j] + 1]) for j in range(S.shape[0])]
        return S, roots

    def _intervals(self, S, roots):
        """Breakpoints (r,), the switch of each, and the step values h (m, r) on the
        intervals [b_i, b_{i+1}] (the last one wraps to b_0 + 2 pi)."""
        m = S.shape[0]
        theta = np.concatenate([r for r, _ in roots]) if roots else np.zeros(0)
        owner = np.concatenate([np.full(r.size, j) for j, (r, _) in enumerate(roots)]) if roots else np.zeros(0, int)
        order = np.argsort(theta, kind="stable")
        theta, owner = theta[order], owner[order]
        if theta.size == 0:
            mid = np.array([0.0])
            starts, ends = np.array([0.0]), np.array([2 * np.pi])
        else:
            nxt = np.concatenate([theta[1:], [theta[0] + 2 * np.pi]])
            mid, starts, ends = 0.5 * (theta + nxt), theta, nxt
        h = np.empty((m, mid.size), dtype=bool)
        for j in range(m):
            h[j] = evaluate_series(S[j, :self.switch_degree[j] + 1], mid) > 0
        return theta, owner, starts, ends, h

    def _indicator_coefficients(self, starts, ends, active, L):
        """Two-sided Fourier coefficients chi_j, j = -L..L (index j + L), of the 0/1 function
        that is 1 on the intervals [starts, ends] where ``active``."""
        a, b = starts[active], ends[active]
        j = np.arange(1, L + 1)
        out = np.empty(2 * L + 1, dtype=complex)
        out[L] = np.sum(b - a) / (2 * np.pi)
        if a.size:
            pos = (np.exp(-1j * np.outer(j, a)) - np.exp(-1j * np.outer(j, b))).sum(axis=1) / (2j * np.pi * j)
        else:
            pos = np.zeros(L, dtype=complex)
        out[L + 1:] = pos
        out[:L] = np.conj(pos[::-1])
        return out

    def _samples_of_terms(self, q, dq, qd, t, w, p, want):
        """Per term, the stacked sampled quantities (T, components, M) the projections need:
        g (n), and with ``want`` >= 1 dg/dq (n n), dg/dq' (n n), dg/dw at fixed phase (n),
        with ``want`` = 2 also dg/dp (n P)."""
        sw, n, v = self.switched, self.N_DOF, self.SUBHARMONIC
        g = np.asarray(sw.terms(q, qd, t, w, p))
        parts = [g]
        if want >= 1:
            gq, gv = sw.term_tangents(q, qd, t, w, p)
            gw = np.einsum("aijm,jm->aim", gv, dq) / v + sw.term_dw(q, qd, t, w, p)
            parts += [gq.reshape(len(self.terms), n * n, -1), gv.reshape(len(self.terms), n * n, -1), gw]
        if want >= 2:
            gp = np.asarray(sw.term_params(q, qd, t, w, p))
            parts.append(gp.reshape(len(self.terms), n * len(self.PARAMETERS), -1))
        return np.concatenate(parts, axis=1)

    def _projected(self, stack, starts, ends, h, out_degree):
        """One-sided coefficients k = 0..out_degree of sum_T chi_T X_T for every component of
        ``stack`` (T, c, M): complex array (c, out_degree + 1)."""
        M = self.samples
        X = np.fft.rfft(stack, axis=-1) / M
        total = np.zeros((stack.shape[1], out_degree + 1), dtype=complex)
        kk = np.arange(out_degree + 1)[:, None]
        for T, S in enumerate(self.terms):
            D = int(self.term_degree[T])
            coeffs = X[T, :, :D + 1]
            if S == ():
                top = min(D, out_degree)
                total[:, :top + 1] += coeffs[:, :top + 1]
                continue
            active = np.all(h[list(S)], axis=0)
            if not active.any():
                continue
            L = out_degree + D
            chi = self._indicator_coefficients(starts, ends, active, L)
            full = np.concatenate([np.conj(coeffs[:, :0:-1]), coeffs], axis=1)    # m = -D..D
            mm = np.arange(-D, D + 1)[None, :]
            total += full @ chi[kk - mm + L].T
        return total

    # ------------------------------------------------------------------ real layout
    def _real_rows(self, c):
        """One-sided complex coefficients (..., H + 1) of a residual component to the real
        layout (..., 2H + 1): [c_0, 2 Re c_k, -2 Im c_k]."""
        H = self.HARMONICS
        out = np.empty(c.shape[:-1] + (2 * H + 1,))
        out[..., 0] = c[..., 0].real
        out[..., 1::2] = 2 * c[..., 1:H + 1].real
        out[..., 2::2] = -2 * c[..., 1:H + 1].imag
        return out

    def _galerkin(self, a, derivative=False):
        """Real Galerkin matrix (..., K, K) of proj_k(A(theta) e_l(theta)) (or of A de_l/dtheta)
        from the one-sided coefficients a (..., 2H + 1) of A."""
        H = self.HARMONICS
        two = np.concatenate([np.conj(a[..., :0:-1]), a], axis=-1)               # j = -2H..2H
        Xc = 0.5 * (two[..., self._im] + two[..., self._ip])
        Xs = -0.5j * (two[..., self._im] - two[..., self._ip])
        Cm = np.zeros(a.shape[:-1] + (H + 1, 2 * H + 1), dtype=complex)
        if derivative:
            Cm[..., 1::2] = -self._l * Xs
            Cm[..., 2::2] = self._l * Xc
        else:
            Cm[..., 0] = two[..., self._i0]
            Cm[..., 1::2] = Xc
            Cm[..., 2::2] = Xs
        return np.swapaxes(self._real_rows(np.swapaxes(Cm, -1, -2)), -1, -2)

    def _mass_terms(self, C, Om, p):
        """(R, J, dR/dw) of M q'' (exact, linear in Q): harmonic k gets -(k Om)^2 M Q_k."""
        n, H, v = self.N_DOF, self.HARMONICS, self.SUBHARMONIC
        Mm = np.atleast_2d(np.asarray(self.time.mass(p), dtype=float)).reshape(n, n)
        k2 = np.concatenate([[0.0], np.repeat(np.arange(1, H + 1, dtype=float) ** 2, 2)])
        R = -(k2[:, None] * Om ** 2) * (C @ Mm.T)
        J = np.kron(np.diag(-k2 * Om ** 2), Mm)
        Rw = -(k2[:, None] * 2 * Om / v) * (C @ Mm.T)
        return R.reshape(-1), J, Rw.reshape(-1)

    def _boundary(self, C, q, qd, t, w, p, S, roots, theta_owner, h_at, Om):
        """Jump terms at the instants of discontinuous terms: (dR/dQ, dR/dw, dR/dp, D) parts."""
        n, H, K, P = self.N_DOF, self.HARMONICS, 2 * self.HARMONICS + 1, len(self.PARAMETERS)
        JQ, Jw, Jp, JD = (np.zeros((K * n, K * n)), np.zeros(K * n), np.zeros((K * n, P)), np.zeros((K * n, K * n)))
        sw = self.switched
        for j, (r, slope) in enumerate(roots):
            users = [T for T, S_ in enumerate(self.terms) if j in S_ and not self.continuous[T][S_.index(j)]]
            if not users or r.size == 0:
                continue
            E, dE, _ = self.layout.basis(r)                                       # (r, K)
            qr, dqr = (E @ C).T, (dE @ C).T
            tr = r / Om
            g = np.asarray(sw.terms(qr, dqr * Om, tr, w, p))                      # (T, n, r)
            sq, sv, sww, sp_ = sw.switch_gradients(qr, dqr * Om, tr, w, p)
            others = np.ones((len(self.terms), r.size))
            hr = h_at(r, exclude=j)                                               # (m, r)
            for T in users:
                others[T] = np.prod(hr[[i for i in self.terms[T] if i != j]], axis=0)
            gsum = sum(g[T] * others[T] for T in users) / np.abs(slope)          # (n, r)
            phi = np.concatenate([E[:, :1] / (2 * np.pi), E[:, 1:] / np.pi], axis=1)   # (r, K)
            rows = np.einsum("rk,ir->rki", phi, gsum).reshape(r.size, K * n)
            dsdQ = (np.einsum("rk,jr->rkj", E, sq[j]) + Om * np.einsum("rk,jr->rkj", dE, sv[j])).reshape(r.size, -1)
            dsdV = np.einsum("rk,jr->rkj", E, sv[j]).reshape(r.size, -1)
            dsdw = np.einsum("jr,jr->r", sv[j], dqr) / self.SUBHARMONIC + sww[j]
            JQ += rows.T @ dsdQ
            JD += rows.T @ dsdV
            Jw += rows.T @ dsdw
            Jp += rows.T @ sp_[j].T
        return JQ, Jw, Jp, JD

    def evaluate(self, Q, w, p, want=1):
        """Residual and Jacobians at one point.

        Returns a dict: ``R`` (N,), and with ``want`` >= 1 ``J`` (N, N), ``Jw`` (N,), ``D``
        (N, N) (the velocity Jacobian), with ``want`` = 2 also ``Jp`` (N, P)."""
        n, H, K, P = self.N_DOF, self.HARMONICS, 2 * self.HARMONICS + 1, len(self.PARAMETERS)
        w = float(w)
        p = np.asarray(p, dtype=float)
        C, q, dq, qd, t, Om = self._state(Q, w, p)
        S, roots = self._switching(q, qd, t, w, p)
        theta, owner, starts, ends, h = self._intervals(S, roots)
        self.last_switching = theta
        stack = self._samples_of_terms(q, dq, qd, t, w, p, want)
        out_degree = 2 * H if want >= 1 else H
        coeff = self._projected(stack, starts, ends, h, out_degree)
        Rm, Jm, Rwm = self._mass_terms(C, Om, p)
        R = self._real_rows(coeff[:n, :H + 1]).T.reshape(-1) + Rm
        result = {"R": R}
        if want < 1:
            return result
        a = n
        Kc = coeff[a:a + n * n].reshape(n, n, -1)
        Cc = coeff[a + n * n:a + 2 * n * n].reshape(n, n, -1)
        Wc = coeff[a + 2 * n * n:a + 2 * n * n + n]
        GK = self._galerkin(Kc)                       # (n, n, K, K)
        GC = self._galerkin(Cc)
        GCd = self._galerkin(Cc, derivative=True)
        J = (GK + Om * GCd).transpose(2, 0, 3, 1).reshape(K * n, K * n) + Jm
        D = GC.transpose(2, 0, 3, 1).reshape(K * n, K * n)
        Jw = self._real_rows(Wc[:, :H + 1]).T.reshape(-1) + Rwm
        Jp = None
        if want >= 2:
            Pc = coeff[a + 2 * n * n + n:].reshape(n, P, -1)
            Jp = self._real_rows(Pc[:, :, :H + 1]).transpose(2, 0, 1).reshape(K * n, P)
            Jp = Jp + self._mass_params(C, Om, p)
        if self.jumps:
            def h_at(r, exclude):
                vals = np.empty((S.shape[0], r.size), dtype=bool)
                for i in range(S.shape[0]):
                    vals[i] = evaluate_series(S[i, :self.switch_degree[i] + 1], r) > 0
                return vals
            bJ, bw, bp, bD = self._boundary(C, q, qd, t, w, p, S, roots, owner, h_at, Om)
            J, Jw, D = J + bJ, Jw + bw, D + bD
            if Jp is not None:
                Jp = Jp + bp
        result.update(J=J, Jw=Jw, D=D)
        if Jp is not None:
            result["Jp"] = Jp
        return result

    def _mass_params(self, C, Om, p):
        """d(M q'')/dp projected: harmonic k gets -(k Om)^2 dM/dp Q_k, shape (N, P)."""
        n, H, P = self.N_DOF, self.HARMONICS, len(self.PARAMETERS)
        Mp = np.asarray(self.time.mass_params(p), dtype=float).reshape(n, n, P)
        k2 = np.concatenate([[0.0], np.repeat(np.arange(1, H + 1, dtype=float) ** 2, 2)])
        return (-(k2[:, None, None] * Om ** 2) * np.einsum("ijp,kj->kip", Mp, C)).reshape(-1, P)

    # ------------------------------------------------------------------ batched interface
    def _batch(self, Q, w, p):
        Q = np.asarray(Q, dtype=float)
        w = np.asarray(w, dtype=float)
        p = np.asarray(p, dtype=float)
        if Q.ndim == 0 or Q.shape[0] != self.N_UNKNOWNS:
            raise ValueError(f"Q must have shape ({self.N_UNKNOWNS}, *batch), got {Q.shape}")
        if p.ndim == 0 or p.shape[0] != len(self.PARAMETERS):
            raise ValueError(f"p must have shape ({len(self.PARAMETERS)}, *batch), got {p.shape}")
        shape = np.broadcast_shapes(Q.shape[1:], w.shape, p.shape[1:])
        nb = int(np.prod(shape)) if shape else 1
        Qb = np.broadcast_to(Q.reshape(Q.shape[:1] + (1,) * (len(shape) - Q.ndim + 1) + Q.shape[1:]),
                             (self.N_UNKNOWNS,) + shape).reshape(self.N_UNKNOWNS, nb)
        wb = np.broadcast_to(w, shape).reshape(nb)
        pb = np.broadcast_to(p.reshape(p.shape[:1] + (1,) * (len(shape) - p.ndim + 1) + p.shape[1:]),
                             (p.shape[0],) + shape).reshape(p.shape[0], nb)
        return Qb, wb, pb, shape

    def _each(self, Q, w, p, keys, want):
        Qb, wb, pb, shape = self._batch(Q, w, p)
        outs = [self.evaluate(Qb[:, b], wb[b], pb[:, b], want) for b in range(wb.size)]
        arrays = []
        for key in keys:
            a = np.stack([o[key] for o in outs], axis=-1)
            arrays.append(a.reshape(a.shape[:-1] + shape))
        return arrays

    def residual(self, Q, w, p):
        return self._each(Q, w, p, ["R"], 0)[0]

    def jacobian(self, Q, w, p):
        J, Jw = self._each(Q, w, p, ["J", "Jw"], 1)
        return J, Jw

    def residual_jacobian(self, Q, w, p):
        R, J, Jw = self._each(Q, w, p, ["R", "J", "Jw"], 1)
        return R, J, Jw

    def jacobian_params(self, Q, w, p):
        return self._each(Q, w, p, ["Jp"], 2)[0]

    def velocity_jacobian(self, Q, w, p):
        return self._each(Q, w, p, ["D"], 1)[0]
