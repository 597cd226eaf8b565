"""Compiled core of the exact piecewise projection (numba; the same method as
:mod:`qvsym.piecewise.projection`, model-independent; each model's samples come from its own kernel,
:mod:`qvsym.piecewise.compiled`).

Steps for one state: exact DFTs of the sampled switching functions and term coefficients
(M > 2 x degree samples); the switching instants; the closed-form Fourier coefficients of
the step products on the intervals between them; their convolution with the term
coefficients; the Galerkin assembly of dR/dQ, dR/dw, dR/dp and the velocity Jacobian; and
the jump terms at instants where the force is discontinuous.

Switching instants here are found by root exclusion rather than by companion eigenvalues
(a complex 30 x 30 eigenvalue problem costs about 0.7 ms, more than the rest of a point):
with B1 = 2 sum k |c_k| >= max |s'| and B2 = 2 sum k^2 |c_k| >= max |s''|, an interval
[a, b] of the sample grid holds no root when s(a) and s(b) have one sign and
|s(a)| + |s(b)| > B1 (b - a), or when s is monotone there (|s'(mid)| > B2 (b - a) / 2);
exactly one when the signs differ and s is monotone (refined by safeguarded Newton); any
other interval is halved. Every sign change wider than ``MIN_WIDTH`` is found, as with the
eigenvalues (tests compare both).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["series", "switching_instants", "project_point", "add_jump", "MIN_WIDTH"]

TWO_PI = 2.0 * math.pi
#: intervals narrower than this (rad) are not split further: a touch, or a contact shorter
#: than this, whose effect on a Fourier coefficient is below MIN_WIDTH^2
MIN_WIDTH = 1e-11


@numba.njit(cache=True)
def series(c, D, th):
    """(s(th), s'(th)) of s = c_0 + 2 Re sum_{k=1}^{D} c_k e^{ik th}."""
    z = complex(math.cos(th), math.sin(th))
    zk = z
    acc = 0j
    acc_d = 0j
    for k in range(1, D + 1):
        t = c[k] * zk
        acc += t
        acc_d += 1j * k * t
        zk *= z
    return c[0].real + 2.0 * acc.real, 2.0 * acc_d.real


@numba.njit(cache=True)
def _refine(c, D, a, b, sa):
    """The root in [a, b] (signs differ at the ends, s monotone): Newton kept inside a
    shrinking bracket, bisection when it would leave it."""
    pa = sa > 0
    x = 0.5 * (a + b)
    s, ds = series(c, D, x)
    for _ in range(80):
        if (s > 0) == pa:
            a = x
        else:
            b = x
        xn = x - s / ds if ds != 0.0 else 0.5 * (a + b)
        if not (a < xn < b):
            xn = 0.5 * (a + b)
        done = abs(xn - x) <= 4e-16 * max(1.0, abs(x)) or b - a <= 4e-16 * max(1.0, abs(x))
        x = xn
        s, ds = series(c, D, x)
        if done:
            break
    return x, ds


@numba.njit(cache=True)
def switching_instants(c, D, samples, out_theta, out_slope):
    """Sign changes of s in [0, 2 pi) (sorted) into ``out_theta`` / ``out_slope``; returns
    their number. ``samples`` (M,): s at theta_m = 2 pi m / M."""
    M = samples.shape[0]
    h = TWO_PI / M
    B1 = 0.0
    B2 = 0.0
    top_c = abs(c[0].real)
    for k in range(1, D + 1):
        B1 += 2.0 * k * abs(c[k])
        B2 += 2.0 * k * k * abs(c[k])
        top_c = max(top_c, abs(c[k]))
    # a constant s (all harmonics below the trim of trig_roots, or s = 0, as a state at rest
    # gives a velocity switch) changes sign nowhere; without this the exclusion test below
    # could never discard an interval and would halve it down to MIN_WIDTH everywhere
    big = False
    for k in range(1, D + 1):
        if abs(c[k]) > 1e-14 * top_c:
            big = True
    if not big:
        return 0
    sa_ = np.empty(256)
    sb_ = np.empty(256)
    fa_ = np.empty(256)
    fb_ = np.empty(256)
    count = 0
    cap = out_theta.shape[0]
    for i in range(M):
        top = 0
        sa_[0], sb_[0], fa_[0], fb_[0] = i * h, (i + 1) * h, samples[i], samples[(i + 1) % M]
        top = 1
        while top > 0:
            top -= 1
            a, b, fa, fb = sa_[top], sb_[top], fa_[top], fb_[top]
            width = b - a
            mid = 0.5 * (a + b)
            fm, dm = series(c, D, mid)
            monotone = abs(dm) > 0.5 * B2 * width
            if (fa > 0) != (fb > 0):
                if monotone or width < MIN_WIDTH or top >= 254:
                    if monotone:
                        r, slope = _refine(c, D, a, b, fa)
                    else:
                        r, slope = mid, dm
                    if count < cap:
                        out_theta[count] = r
                        out_slope[count] = slope
                    count += 1
                    continue
            elif monotone or abs(fa) + abs(fb) > B1 * width or width < MIN_WIDTH or top >= 254:
                continue
            # split: the left half is examined first, so instants come out sorted
            sa_[top], sb_[top], fa_[top], fb_[top] = mid, b, fm, fb
            sa_[top + 1], sb_[top + 1], fa_[top + 1], fb_[top + 1] = a, mid, fa, fm
            top += 2
    return count


@numba.njit(cache=True)
def _dft(x, D, etab, out):
    """out[k] = (1/M) sum_m x[m] e^{-ik theta_m}, k = 0..D (etab (M, >= D + 1))."""
    M = x.shape[0]
    for k in range(D + 1):
        acc = 0j
        for m in range(M):
            acc += x[m] * etab[m, k]
        out[k] = acc / M


@numba.njit(cache=True)
def _indicator(starts, ends, active, nint, L, chi):
    """Two-sided coefficients chi[L + j], j = -L..L, of the 0/1 function that is 1 on the
    active intervals [starts, ends]."""
    for j in range(2 * L + 1):
        chi[j] = 0j
    for i in range(nint):
        if not active[i]:
            continue
        a, b = starts[i], ends[i]
        chi[L] += (b - a) / TWO_PI
        za = complex(math.cos(a), -math.sin(a))
        zb = complex(math.cos(b), -math.sin(b))
        zak, zbk = za, zb
        for k in range(1, L + 1):
            chi[L + k] += (zak - zbk) / (2j * math.pi * k)
            zak *= za
            zbk *= zb
    for k in range(1, L + 1):
        chi[L - k] = chi[L + k].conjugate()


@numba.njit(cache=True)
def _real_row(c, k, H):
    """(row offset, value for the cos/const row, value for the sin row) of coefficient c at k."""
    if k == 0:
        return c.real, 0.0
    return 2.0 * c.real, -2.0 * c.imag


@numba.njit(cache=True)
def _galerkin(a, H, Om, n, i, j, GK, out, deriv_scale):
    """Add proj_k(A e_l) (deriv_scale 0) or deriv_scale * proj_k(A de_l/dtheta) of the
    one-sided coefficients a (2H + 1,) of A_ij into out (N, N) (layout of Q)."""
    for k in range(H + 1):
        for col in range(2 * H + 1):
            if col == 0:
                if deriv_scale != 0.0:
                    continue
                c = a[k]
            else:
                l_ = (col + 1) // 2
                dk = k - l_
                am = a[dk] if dk >= 0 else a[-dk].conjugate()
                ap = a[k + l_]
                cc = 0.5 * (am + ap)
                cs = -0.5j * (am - ap)
                if deriv_scale != 0.0:
                    c = (-l_ * cs if col % 2 == 1 else l_ * cc) * deriv_scale
                else:
                    c = cc if col % 2 == 1 else cs
            if k == 0:
                out[i, col * n + j] += c.real
            else:
                out[(2 * k - 1) * n + i, col * n + j] += 2.0 * c.real
                out[(2 * k) * n + i, col * n + j] -= 2.0 * c.imag


# long: one numba frame for instants, intervals and convolution, which share their work arrays
@numba.njit(cache=True)
def project_point(C, Om, v, S, G, GQ, GV, GW, GP, Mm, Mp, member, term_degree, switch_degree, etab, want,
                  R, J, Jw, Dv, Jp, roots, slopes, nroots):
    """The exact projection at one state (see the module docstring).

    C (K, n) harmonic blocks of Q; Om = w / v (rad/s); S (m, M) switching functions and G
    (T, n, M), GQ, GV (T, n, n, M), GW (T, n, M) (dg/dw at fixed phase including the q'
    term), GP (T, n, P, M) the term coefficients at the samples; Mm (n, n), Mp (n, n, P) the
    mass and its parameter derivative; member (T, m) bool; term_degree (T,), switch_degree
    (m,); etab (M, Dmax + 1) = e^{-ik theta_m}; want 0 (R), 1 (+ J, Jw, Dv), 2 (+ Jp).
    Outputs R (N,), J, Dv (N, N), Jw (N,), Jp (N, P) overwritten; roots, slopes (m, cap) and
    nroots (m,) receive the switching instants."""
    K, n = C.shape
    H = (K - 1) // 2
    N = K * n
    m_sw = S.shape[0]
    T = G.shape[0]
    P = GP.shape[2]
    M = S.shape[1]
    cap = roots.shape[1]
    # switching instants and the intervals between them
    Dmax_s = 0
    for j in range(m_sw):
        Dmax_s = max(Dmax_s, switch_degree[j])
    cs = np.empty((m_sw, Dmax_s + 1), dtype=np.complex128)
    total = 0
    for j in range(m_sw):
        _dft(S[j], switch_degree[j], etab, cs[j])
        nroots[j] = min(switching_instants(cs[j], switch_degree[j], S[j], roots[j], slopes[j]), cap)
        total += nroots[j]
    allr = np.empty(max(total, 1))
    pos = 0
    for j in range(m_sw):
        for r in range(nroots[j]):
            allr[pos] = roots[j, r]
            pos += 1
    if total == 0:
        nint = 1
        starts = np.zeros(1)
        ends = np.full(1, TWO_PI)
        mids = np.zeros(1)
    else:
        allr = np.sort(allr[:total])
        nint = total
        starts = allr.copy()
        ends = np.empty(total)
        mids = np.empty(total)
        for i in range(total):
            ends[i] = allr[i + 1] if i + 1 < total else allr[0] + TWO_PI
            mids[i] = 0.5 * (starts[i] + ends[i])
    hstep = np.empty((m_sw, nint), dtype=np.bool_)
    for j in range(m_sw):
        for i in range(nint):
            hstep[j, i] = series(cs[j], switch_degree[j], mids[i])[0] > 0
    # term coefficients convolved with their step products
    Kout = 2 * H if want >= 1 else H
    nc = n + (2 * n * n + n if want >= 1 else 0) + (n * P if want >= 2 else 0)
    acc = np.zeros((nc, Kout + 1), dtype=np.complex128)
    active = np.empty(nint, dtype=np.bool_)
    x = np.empty(M)
    for t in range(T):
        D = term_degree[t]
        smooth = True
        for j in range(m_sw):
            if member[t, j]:
                smooth = False
        any_active = smooth
        if not smooth:
            for i in range(nint):
                a_ = True
                for j in range(m_sw):
                    if member[t, j] and not hstep[j, i]:
                        a_ = False
                active[i] = a_
                any_active = any_active or a_
        if not any_active:
            continue
        L = Kout + D
        chi = np.empty(2 * L + 1, dtype=np.complex128)
        if not smooth:
            _indicator(starts, ends, active, nint, L, chi)
        X = np.empty(D + 1, dtype=np.complex128)
        for comp in range(nc):
            # the comp-th sampled quantity of term t
            if comp < n:
                for mm in range(M):
                    x[mm] = G[t, comp, mm]
            elif comp < n + n * n:
                a = comp - n
                for mm in range(M):
                    x[mm] = GQ[t, a // n, a % n, mm]
            elif comp < n + 2 * n * n:
                a = comp - n - n * n
                for mm in range(M):
                    x[mm] = GV[t, a // n, a % n, mm]
            elif comp < 2 * n + 2 * n * n:
                a = comp - n - 2 * n * n
                for mm in range(M):
                    x[mm] = GW[t, a, mm]
            else:
                a = comp - 2 * n - 2 * n * n
                for mm in range(M):
                    x[mm] = GP[t, a // P, a % P, mm]
            _dft(x, D, etab, X)
            if smooth:
                for k in range(min(D, Kout) + 1):
                    acc[comp, k] += X[k]
                continue
            for k in range(Kout + 1):
                s = 0j
                for mm in range(-D, D + 1):
                    Xm = X[mm] if mm >= 0 else X[-mm].conjugate()
                    s += Xm * chi[L + k - mm]
                acc[comp, k] += s
    _assemble(C, Om, v, acc, Mm, Mp, want, R, J, Jw, Dv, Jp)


@numba.njit(cache=True)
def _assemble(C, Om, v, acc, Mm, Mp, want, R, J, Jw, Dv, Jp):
    """Real layout of the projections in ``acc`` plus the exact mass terms."""
    K, n = C.shape
    H = (K - 1) // 2
    P = Mp.shape[2]
    for i in range(n):
        for k in range(H + 1):
            c0, c1 = _real_row(acc[i, k], k, H)
            if k == 0:
                R[i] = c0
            else:
                R[(2 * k - 1) * n + i] = c0
                R[(2 * k) * n + i] = c1
    for kb in range(1, K):
        k = (kb + 1) // 2
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Mm[i, j] * C[kb, j]
            R[kb * n + i] -= (k * Om) ** 2 * s
    if want < 1:
        return
    N = K * n
    for a in range(N):
        for b in range(N):
            J[a, b] = 0.0
            Dv[a, b] = 0.0
    for i in range(n):
        for j in range(n):
            GKa = acc[n + i * n + j]
            GCa = acc[n + n * n + i * n + j]
            _galerkin(GKa, H, Om, n, i, j, GKa, J, 0.0)
            _galerkin(GCa, H, Om, n, i, j, GCa, J, Om)
            _galerkin(GCa, H, Om, n, i, j, GCa, Dv, 0.0)
    for kb in range(1, K):
        k = (kb + 1) // 2
        for i in range(n):
            for j in range(n):
                J[kb * n + i, kb * n + j] -= (k * Om) ** 2 * Mm[i, j]
    base = n + 2 * n * n
    for i in range(n):
        for k in range(H + 1):
            c0, c1 = _real_row(acc[base + i, k], k, H)
            if k == 0:
                Jw[i] = c0
            else:
                Jw[(2 * k - 1) * n + i] = c0
                Jw[(2 * k) * n + i] = c1
    for kb in range(1, K):
        k = (kb + 1) // 2
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Mm[i, j] * C[kb, j]
            Jw[kb * n + i] -= 2.0 * k * k * Om / v * s
    if want < 2:
        return
    base = 2 * n + 2 * n * n
    for i in range(n):
        for q in range(P):
            for k in range(H + 1):
                c0, c1 = _real_row(acc[base + i * P + q, k], k, H)
                if k == 0:
                    Jp[i, q] = c0
                else:
                    Jp[(2 * k - 1) * n + i, q] = c0
                    Jp[(2 * k) * n + i, q] = c1
    for kb in range(1, K):
        k = (kb + 1) // 2
        for i in range(n):
            for q in range(P):
                s = 0.0
                for j in range(n):
                    s += Mp[i, j, q] * C[kb, j]
                Jp[kb * n + i, q] -= (k * Om) ** 2 * s


@numba.njit(cache=True)
def add_jump(theta, weight, g, sq, sv, sw, sp, dq, Om, v, K, want, J, Jw, Dv, Jp):
    """Add the jump terms of one instant: weight g_i phi_k(theta) (ds/dQ) with ``weight`` =
    (product of the other steps) / |s'(theta)|, g (n,) the jumping coefficients summed,
    sq, sv (n,) ds/dq and ds/dq', sw ds/dw at fixed phase, sp (P,) ds/dp, dq (n,) dq/dtheta."""
    n = g.shape[0]
    H = (K - 1) // 2
    P = sp.shape[0]
    phi = np.empty(K)
    E = np.empty(K)
    dE = np.empty(K)
    phi[0] = 1.0 / TWO_PI
    E[0] = 1.0
    dE[0] = 0.0
    for k in range(1, H + 1):
        ck, sk = math.cos(k * theta), math.sin(k * theta)
        E[2 * k - 1], E[2 * k] = ck, sk
        dE[2 * k - 1], dE[2 * k] = -k * sk, k * ck
        phi[2 * k - 1], phi[2 * k] = ck / math.pi, sk / math.pi
    dsdw = sw
    for j in range(n):
        dsdw += sv[j] * dq[j] / v
    for kr in range(K):
        for i in range(n):
            row = kr * n + i
            f = weight * g[i] * phi[kr]
            if f == 0.0:
                continue
            for kc in range(K):
                for j in range(n):
                    J[row, kc * n + j] += f * (sq[j] * E[kc] + Om * sv[j] * dE[kc])
                    Dv[row, kc * n + j] += f * sv[j] * E[kc]
            Jw[row] += f * dsdw
            if want >= 2:
                for q in range(P):
                    Jp[row, q] += f * sp[q]
