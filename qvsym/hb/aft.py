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


def truncation_ratio(time_module, layout, Q, omega, params, extra=None, per_point=False):
    """The estimate of :meth:`qvsym.hb.curve.Curve.truncation` without building the
    (3H + 2)-harmonic system: what the harmonics above H would be, relative to the response.

    The neglected part of the residual, R_h, and its Jacobian in the neglected harmonics,
    J_hh, are what the AFT system with ``extra`` harmonics (default 3H + 2) computes at the
    points, obtained here from the Fourier coefficients of f, df/dq and df/dq' along the orbit
    (products with cos l theta and sin l theta are sums and differences of those
    coefficients), so the cost per point is that of one FFT and one small solve.

    Parameters
    ----------
    time_module : module
        The model's generated time-domain functions.
    layout : Layout
        Layout of Q (n DOF, H harmonics, v).
    Q : ndarray, shape (N, M)
    omega : ndarray, shape (M,)
        rad/s.
    params : ndarray, shape (P, M)
    extra : int, optional
        Highest harmonic of the estimate (default 3H + 2).
    per_point : bool
        Return the ratio of every point (M,) (nan where Q has no harmonic content; inf
        everywhere when J_hh is singular somewhere) instead of the largest.

    Returns
    -------
    float or ndarray (M,)
        max over points of max_{k>H} |dQ_k| / max_{1<=k<=H} |Q_k|, where J_hh dQ_h = -R_h
        (inf when J_hh is singular).
    """
    n, H, v = layout.n_dof, layout.harmonics, layout.subharmonic
    Hx = 3 * H + 2 if extra is None else int(extra)
    Q = np.asarray(Q, dtype=float)
    count = Q.shape[1]
    if count == 0:
        return np.zeros(0) if per_point else 0.0
    omega = np.asarray(omega, dtype=float)
    params = np.asarray(params, dtype=float)
    Ms = default_samples(Hx, v, getattr(time_module, "STATE_DEGREE", None),
                         getattr(time_module, "FORCING_HARMONIC", 1.0))
    theta = 2 * np.pi * np.arange(Ms) / Ms
    E, dE, _ = layout.basis(theta)
    C = Q.reshape(2 * H + 1, n, count)
    Om = omega / v
    q = np.einsum("mk,knb->nmb", E, C)
    qd = np.einsum("mk,knb->nmb", dE, C) * Om
    t = theta[:, None] / Om[None, :]
    f, Kt, Ct = (np.asarray(a, dtype=float) for a in
                 time_module.force_and_tangents(q, qd, t, omega[None, :], params[:, None, :]))
    Kt = np.broadcast_to(Kt, (n, n, Ms, count))
    Ct = np.broadcast_to(Ct, (n, n, Ms, count))
    M = np.asarray(time_module.mass(params), dtype=float).reshape(n, n, count)

    def coefficients(x):  # cos and sin coefficients 0 .. 2 Hx along the sample axis (-2)
        X = np.fft.rfft(x, axis=-2)[..., :2 * Hx + 1, :] / Ms
        A, B = 2 * X.real, -2 * X.imag
        A[..., 0, :] = X[..., 0, :].real * 2  # the "A~_0 = 2 A_0" of the product formulas
        return A, B

    Af, Bf = coefficients(f)                                   # (n, 2Hx+1, M)
    AK, BK = coefficients(Kt)                                  # (n, n, 2Hx+1, M)
    AC, BC = coefficients(Ct)
    ks = np.arange(H + 1, Hx + 1)
    nh = len(ks)
    Nh = 2 * n * nh
    J = _neglected_jacobian_fast(AK, BK, AC, BC, M, ks, Om)
    R = np.stack([Af[:, ks, :], Bf[:, ks, :]], axis=0).transpose(2, 0, 1, 3).reshape(Nh, count)
    try:
        dQ = np.linalg.solve(np.moveaxis(J, -1, 0), np.moveaxis(R, -1, 0)[..., None])[..., 0]  # (M, Nh)
    except np.linalg.LinAlgError:  # fallback: an estimate that cannot be formed is inf (never 'converged')
        return np.full(count, np.inf) if per_point else float("inf")
    high = dQ.T.reshape(nh, 2, n, count)
    est = np.max(np.hypot(high[:, 0], high[:, 1]), axis=(0, 1))                          # (M,)
    low = C[1:].reshape(H, 2, n, count)
    top = np.max(np.hypot(low[:, 0], low[:, 1]), axis=(0, 1))
    ok = top > 0
    if per_point:
        return np.where(ok, est / np.where(ok, top, 1.0), np.nan)
    return float(np.max(est[ok] / top[ok])) if np.any(ok) else 0.0


def _neglected_jacobian_fast(AK, BK, AC, BC, M, ks, Om):
    """:func:`_neglected_jacobian` in compiled loops when numba is there (no temporaries)."""
    try:
        from qvsym.hb.kernel import neglected_jacobian
    except Exception:  # fallback: numba missing or broken: the numpy loop, same result
        return _neglected_jacobian(AK, BK, AC, BC, M, ks, Om)
    n, count, nh = AK.shape[0], AK.shape[-1], len(ks)
    J = np.empty((2 * n * nh, 2 * n * nh, count))
    c = np.ascontiguousarray
    neglected_jacobian(c(AK), c(BK), c(AC), c(BC), c(M), c(ks, dtype=np.int64), c(Om, dtype=float), J)
    return J


def _neglected_jacobian(AK, BK, AC, BC, M, ks, Om):
    """J_hh (Nh, Nh, M) of :func:`truncation_ratio` from the cos/sin coefficients (A~, B) of
    df/dq (AK, BK) and df/dq' (AC, BC), each (n, n, 2Hx + 1, M), and the mass (n, n, M)."""
    n, count, nh = AK.shape[0], AK.shape[-1], len(ks)
    kk, ll = np.meshgrid(ks, ks, indexing="ij")
    X = np.stack([AK, BK, AC, BC])                             # (4, n, n, 2Hx+1, M)
    dif, tot = X[:, :, :, np.abs(kk - ll), :], X[:, :, :, kk + ll, :]   # (4, n, n, nh, nh, M)
    sgn = np.sign(ll - kk)[None, None, :, :, None]
    lOm = ll[None, None, :, :, None] * Om                      # (1, 1, nh, nh, M)
    # Galerkin products: proj_ck(X cos l) = (A~|k-l| + A(k+l))/2, proj_ck(X sin l) =
    # (B(k+l) + sgn(l-k) B|k-l|)/2, proj_sk(X cos l) = (B(k+l) - sgn(l-k) B|k-l|)/2,
    # proj_sk(X sin l) = (A~|k-l| - A(k+l))/2; dq'/dQc_l = -l Om sin l, dq'/dQs_l = l Om cos l
    Acc, Ass = 0.5 * (dif[0] + tot[0]), 0.5 * (dif[0] - tot[0])
    Bcs, Bsc = 0.5 * (tot[1] + sgn * dif[1]), 0.5 * (tot[1] - sgn * dif[1])
    Ccc, Css = 0.5 * (dif[2] + tot[2]), 0.5 * (dif[2] - tot[2])
    Ccs, Csc = 0.5 * (tot[3] + sgn * dif[3]), 0.5 * (tot[3] - sgn * dif[3])
    mass = (np.eye(nh)[None, None] * (ks[None, :] * 1.0) ** 2)[..., None] * (Om ** 2) * M[:, :, None, None, :]
    blocks = {(0, 0): Acc - lOm * Ccs - mass, (0, 1): Bcs + lOm * Ccc, (1, 0): Bsc - lOm * Css,
              (1, 1): Ass + lOm * Csc - mass}
    # rows: harmonic, c/s, equation i; columns: harmonic, c/s, DOF j (the layout of Q)
    J = np.empty((nh, 2, n, nh, 2, n, count))
    for (a, b), blk in blocks.items():
        J[:, a, :, :, b, :, :] = blk.transpose(2, 0, 3, 1, 4)
    return J.reshape(2 * n * nh, 2 * n * nh, count)
