"""Alternating frequency-time (AFT) evaluation of the harmonic-balance residual.

The same residual and Jacobians as a closed-form generated module (same layout, same
scaling, same function names and shapes), computed numerically: synthesize q, q', q'' at M
equally spaced phases, evaluate the generated time-domain functions there, and project
back with the discrete Fourier sums. For a polynomial of state degree d the product terms
are trigonometric polynomials of degree at most (d + 1) H (plus the forcing harmonics), so
M > (d + 1) H + 2 r v samples make the discrete projection exact (no aliasing): AFT is then
an independent check of the closed form. Non-polynomial terms (abs, sign, tanh, Max ...)
have no closed form and are handled here, with aliasing error that falls as M grows.
"""

from __future__ import annotations

import math

import numpy as np

from qvsym.hb.layout import Layout

__all__ = ["AFTModule", "default_samples"]


def default_samples(harmonics, subharmonic, state_degree, forcing_harmonic):
    """Sample count M: exact for polynomials of ``state_degree``; 16 H + 64 otherwise."""
    if state_degree is None:
        need = 16 * harmonics + 64
    else:
        need = (state_degree + 1) * harmonics + 2 * math.ceil(forcing_harmonic * subharmonic) + 1
    return max(16, 1 << (int(need) - 1).bit_length())


class AFTModule:
    """Duck-types a generated harmonic module on top of a generated time-domain module.

    Parameters
    ----------
    time_module : module
        The model's ``<stem>_time`` module.
    harmonics, subharmonic : int
        H and v of the ansatz.
    samples : int, optional
        M, the number of phases per period; default from :func:`default_samples`.
    """

    def __init__(self, time_module, harmonics, subharmonic=1, samples=None):
        self.time = time_module
        self.HARMONICS = int(harmonics)
        self.SUBHARMONIC = int(subharmonic)
        self.COORDINATES = time_module.COORDINATES
        self.PARAMETERS = time_module.PARAMETERS
        self.N_DOF = time_module.N_DOF
        self.N_UNKNOWNS = self.N_DOF * (2 * self.HARMONICS + 1)
        self.MODEL = time_module.MODEL
        self.FINGERPRINT = time_module.FINGERPRINT
        self.layout = Layout(tuple(self.COORDINATES), self.HARMONICS, self.SUBHARMONIC)
        self.UNKNOWNS = tuple(self.layout.names)
        self.samples = int(samples or default_samples(
            self.HARMONICS, self.SUBHARMONIC, getattr(time_module, "STATE_DEGREE", None),
            getattr(time_module, "FORCING_HARMONIC", 1.0)))
        M, H = self.samples, self.HARMONICS
        self.theta = 2 * np.pi * np.arange(M) / M
        self.E, self.dE, self.ddE = self.layout.basis(self.theta)
        P = np.empty((2 * H + 1, M))
        P[0] = 1.0 / M
        for k in range(1, H + 1):
            P[2 * k - 1] = 2.0 / M * np.cos(k * self.theta)
            P[2 * k] = 2.0 / M * np.sin(k * self.theta)
        self.P = P
        K = 2 * H + 1
        # Projection-synthesis operators, so each Jacobian term is one matrix product:
        # T[k, l, m] = P[k, m] E[m, l] (and with dE); TM[k, l] = sum_m P[k, m] ddE[m, l].
        self._T = (P[:, None, :] * self.E.T[None, :, :]).reshape(K * K, M)
        self._Td = (P[:, None, :] * self.dE.T[None, :, :]).reshape(K * K, M)
        self._TM = P @ self.ddE

    # ------------------------------------------------------------------ helpers
    def _prepare(self, Q, w, p):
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

    def _signals(self, Qb, wb, pb):
        n, K = self.N_DOF, 2 * self.HARMONICS + 1
        C = Qb.reshape(K, n, -1)
        Om = wb / self.SUBHARMONIC  # base frequency w/v, rad/s
        q = np.einsum("mk,knb->nmb", self.E, C)
        dq = np.einsum("mk,knb->nmb", self.dE, C)
        ddq = np.einsum("mk,knb->nmb", self.ddE, C)
        qd = dq * Om
        qdd = ddq * Om ** 2
        t = self.theta[:, None] / Om[None, :]
        return q, qd, qdd, dq, ddq, t, wb[None, :], pb[:, None, :], Om

    def _project(self, g):  # g (n, M, nb) -> (N, nb)
        R = np.einsum("km,imb->kib", self.P, g)
        return R.reshape(self.N_UNKNOWNS, -1)

    def _out(self, arr, ndim_lead, shape):
        return arr.reshape(arr.shape[:ndim_lead] + shape)

    # ------------------------------------------------------------------ interface
    def residual(self, Q, w, p):
        Qb, wb, pb, shape = self._prepare(Q, w, p)
        q, qd, qdd, _, _, t, wm, pm, _ = self._signals(Qb, wb, pb)
        f = self.time.force(q, qd, t, wm, pm)
        Mm = self.time.mass(pb)
        g = f + np.einsum("ijb,jmb->imb", Mm, qdd)
        return self._out(self._project(g), 1, shape)

    def _jac(self, Qb, wb, pb, want_r=True):
        N = self.N_UNKNOWNS
        q, qd, qdd, dq, ddq, t, wm, pm, Om = self._signals(Qb, wb, pb)
        f, Kt, Ct = self.time.force_and_tangents(q, qd, t, wm, pm)
        Mm = self.time.mass(pb)
        R = self._project(f + np.einsum("ijb,jmb->imb", Mm, qdd)) if want_r else None
        # dg_i(m)/dC_(l,j) = K_ij E_ml + (w/v) C_ij dE_ml + (w/v)^2 M_ij ddE_ml
        J = self._operator(self._T, Kt) + self._operator(self._Td, Ct * Om)
        J += self._TM[:, None, :, None, None] * (Mm * Om ** 2)[None, :, None, :, :]
        J = J.reshape(N, N, -1)
        fw = self.time.force_dw(q, qd, t, wm, pm)
        gw = (np.einsum("ijmb,jmb->imb", Ct, dq) / self.SUBHARMONIC
              + np.einsum("ijb,jmb->imb", Mm, ddq) * (2 * Om / self.SUBHARMONIC)[None, None, :] + fw)
        return R, J, self._project(gw)

    def _operator(self, T, A):
        """sum_m T[k, l, m] A[i, j, m, b] -> array (k, i, l, j, b) by one matrix product."""
        n, K = self.N_DOF, 2 * self.HARMONICS + 1
        nb = A.shape[-1]
        out = T @ np.moveaxis(A, 2, 0).reshape(A.shape[2], -1)   # (K*K, n*n*nb)
        return out.reshape(K, K, n, n, nb).transpose(0, 2, 1, 3, 4)

    def jacobian(self, Q, w, p):
        Qb, wb, pb, shape = self._prepare(Q, w, p)
        _, J, Jw = self._jac(Qb, wb, pb, want_r=False)
        return self._out(J, 2, shape), self._out(Jw, 1, shape)

    def residual_jacobian(self, Q, w, p):
        Qb, wb, pb, shape = self._prepare(Q, w, p)
        R, J, Jw = self._jac(Qb, wb, pb)
        return self._out(R, 1, shape), self._out(J, 2, shape), self._out(Jw, 1, shape)

    def jacobian_params(self, Q, w, p):
        Qb, wb, pb, shape = self._prepare(Q, w, p)
        q, qd, qdd, _, _, t, wm, pm, _ = self._signals(Qb, wb, pb)
        fp = self.time.force_params(q, qd, t, wm, pm)            # (n, P, M, nb)
        Mp = self.time.mass_params(pb)                            # (n, n, P, nb)
        g = fp + np.einsum("ijpb,jmb->ipmb", Mp, qdd)
        Jp = np.einsum("km,ipmb->kipb", self.P, g).reshape(self.N_UNKNOWNS, len(self.PARAMETERS), -1)
        return self._out(Jp, 2, shape)

    def velocity_jacobian(self, Q, w, p):
        Qb, wb, pb, shape = self._prepare(Q, w, p)
        q, qd, _, _, _, t, wm, pm, _ = self._signals(Qb, wb, pb)
        _, Ct = self.time.force_tangents(q, qd, t, wm, pm)
        D = self._operator(self._T, Ct)
        return self._out(D.reshape(self.N_UNKNOWNS, self.N_UNKNOWNS, -1), 2, shape)
