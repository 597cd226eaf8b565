"""Hill exponents followed along a branch, in numba.

Between full eigenvalue solutions of Hill's quadratic eigenproblem (every few points, in
:mod:`qvsym.hb.stability`), each exponent of the previous point is followed by Newton on
(s^2 I + s B1 + B0) p = 0 at the next point: a few small complex solves instead of a
2N x 2N eigenproblem. A followed exponent whose shifted copy s + i sigma w / v scores as well
(the copies of an exponent solve the same truncated problem) is handed back to the full
selection, and so is a complex pair too close to the real axis (:data:`REAL_AXIS`).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["track_exponents", "COPY_TEST", "COPY_TIE", "TIED", "REAL_AXIS"]


@numba.njit(cache=True)
def _lu_solve_complex(A, b, x, W, m):
    """x = A^-1 b (complex, m x m, partial pivoting on |a|^2); False when a pivot is zero."""
    for i in range(m):
        for j in range(m):
            W[i, j] = A[i, j]
        x[i] = b[i]
    for c in range(m):
        p = c
        big = _abs2(W[c, c])
        for i in range(c + 1, m):
            v = _abs2(W[i, c])
            if v > big:
                big = v
                p = i
        if big == 0.0:
            return False
        if p != c:
            for j in range(m):
                tmp = W[c, j]
                W[c, j] = W[p, j]
                W[p, j] = tmp
            tmp = x[c]
            x[c] = x[p]
            x[p] = tmp
        d = W[c, c]
        inv = np.conj(d) / big   # 1 / d
        for i in range(c + 1, m):
            f = W[i, c] * inv
            if f != 0.0:
                for j in range(c + 1, m):
                    W[i, j] -= f * W[c, j]
                x[i] -= f * x[c]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, m):
            s -= W[i, j] * x[j]
        x[i] = s / W[i, i]
    return True


@numba.njit(cache=True)
def _centroid(p, H, n):
    """Harmonic centroid of a Hill eigenvector p (N,) in the complex-exponential basis."""
    plus = 0.0
    minus = 0.0
    total = 0.0
    for i in range(n):
        total += _abs2(p[i])
    for k in range(1, H + 1):
        pk = 0.0
        mk = 0.0
        for i in range(n):
            c = p[n * (2 * k - 1) + i]
            s = p[n * 2 * k + i]
            pk += _abs2(c - 1j * s)
            mk += _abs2(c + 1j * s)
        pk /= 4.0
        mk /= 4.0
        plus += k * (pk - mk)
        total += pk + mk
    return plus / max(total, 1e-300)


@numba.njit(cache=True)
def _abs2(z):
    return z.real * z.real + z.imag * z.imag


@numba.njit(cache=True)
def _shifted(p, sigma, H, n, z, out):
    """The eigenvector of the shifted copy s + i sigma w / v of an exponent s: p(theta)
    times exp(-i sigma theta), truncated at H (coefficients in the layout of Q, complex);
    z is work space (2H + 1, n)."""
    for i in range(n):
        z[H, i] = p[i]
        for k in range(1, H + 1):
            c = p[n * (2 * k - 1) + i]
            s = p[n * 2 * k + i]
            z[H + k, i] = (c - 1j * s) / 2.0
            z[H - k, i] = (c + 1j * s) / 2.0
    for i in range(n):
        out[i] = z[H + sigma, i]
        for k in range(1, H + 1):
            a = z[H + k + sigma, i] if k + sigma <= H else 0.0 + 0.0j
            b = z[H - k + sigma, i] if -k + sigma >= -H else 0.0 + 0.0j
            out[n * (2 * k - 1) + i] = a + b
            out[n * 2 * k + i] = 1j * (a - b)


@numba.njit(cache=True)
def _newton_exponent(B0k, B1k, s, p, max_iter, A, W, rhs, dx, u):
    """Newton on (s^2 I + s B1 + B0) p = 0, u^H p = 1 (u from p), in place; returns (ok, s)."""
    N = p.shape[0]
    m = N + 1
    nrm = 0.0
    for i in range(N):
        nrm += _abs2(p[i])
    for i in range(N):
        u[i] = np.conj(p[i]) / nrm
    for it in range(max_iter):
        s2 = s * s
        for r in range(N):
            acc = 0.0 + 0.0j
            accd = 0.0 + 0.0j
            for c in range(N):
                Prc = s * B1k[r, c] + B0k[r, c]
                A[r, c] = Prc
                acc += Prc * p[c]
                accd += B1k[r, c] * p[c]
            A[r, r] += s2
            acc += s2 * p[r]
            accd += 2.0 * s * p[r]
            A[r, N] = accd
            rhs[r] = -acc
        g = 0.0 + 0.0j
        for c in range(N):
            A[N, c] = u[c]
            g += u[c] * p[c]
        A[N, N] = 0.0
        rhs[N] = 1.0 - g
        if not _lu_solve_complex(A, rhs, dx, W, m):
            return False, s
        big = 0.0
        pn = 0.0
        for i in range(N):
            p[i] += dx[i]
            big = max(big, _abs2(dx[i]))
            pn = max(pn, _abs2(p[i]))
        s += dx[N]
        if abs(dx[N]) <= 1e-13 * max(1.0, abs(s)) and big <= 1e-22 * pn:
            return True, s
    return False, s


#: centroid modulus above which the shifted copy of a followed exponent is solved and compared
#: (copies lie at least about 0.75 harmonics further out: below 0.25 the exponent wins)
COPY_TEST = 0.25
#: scores of an exponent and its copy closer than this: the point goes to the full selection
COPY_TIE = 0.02
#: centroid reported for such a point (above any threshold of the caller)
TIED = 9.0
#: a complex multiplier pair closer than this to the real axis (radians) is left to the full selection
REAL_AXIS = 0.1


@numba.njit(cache=True)
def _is_partnered(partner, j):
    for r in range(partner.shape[0]):
        if partner[r] == j:
            return True
    return False


# long: Newton on the quadratic eigenproblem for each followed exponent, with the copy test
@numba.njit(cache=True)
def track_exponents(B0, B1, s0, p0, partner, H, n, rate, start, stop, max_iter, out_s, out_centroid, out_ok):
    """Follow Hill exponents from point ``start`` to ``stop - 1`` along a branch.

    At each point k the exponents s solve (s^2 I + s B1[k] + B0[k]) p = 0 (Hill's quadratic
    eigenproblem premultiplied by the inverse mass blocks); each is found by Newton on
    (p, s) with the normalisation u^H p = 1 (u: the previous eigenvector), from the values at
    the last point where all converged. When the eigenvector's harmonic centroid c passes
    :data:`COPY_TEST` in modulus, the shifted copy s + i sign(c) w / v (centred one harmonic
    nearer 0) is solved too and the one with the lower score |c| + 0.01 |Im s| v / w is
    kept, as the full selection would. ``partner[j] >= 0`` marks an exponent that is the
    complex conjugate of exponent ``partner[j]`` (only the first of a pair is iterated).

    Parameters
    ----------
    B0, B1 : ndarray (M, N, N)
    s0 : ndarray (E,) complex; p0 : ndarray (E, N) complex
        Exponents and eigenvectors at point ``start - 1`` (the seed).
    rate : ndarray (M,)
        w / v at each point (rad/s), the spacing of the copies.
    out_s, out_centroid : ndarray (M, E); out_ok : ndarray (M,) bool
        Results at the followed points; out_ok is False where Newton failed.

    Returns
    -------
    int
        ``stop``, or the point of the third failure in a row, where following gave up (the
        points after it are left untouched).
    """
    N = B0.shape[1]
    E = s0.shape[0]
    m = N + 1
    A = np.empty((m, m), dtype=np.complex128)
    W = np.empty((m, m), dtype=np.complex128)
    rhs = np.empty(m, dtype=np.complex128)
    dx = np.empty(m, dtype=np.complex128)
    u = np.empty(N, dtype=np.complex128)
    q = np.empty(N, dtype=np.complex128)
    z = np.empty((2 * H + 1, n), dtype=np.complex128)
    s_cur = s0.copy()
    p_cur = p0.copy()
    s_new = s0.copy()
    p_new = p0.copy()
    c_new = np.zeros(E)
    misses = 0
    for k in range(start, stop):
        good = True
        for j in range(E):
            if partner[j] >= 0:
                continue
            for i in range(N):
                p_new[j, i] = p_cur[j, i]
            ok, s = _newton_exponent(B0[k], B1[k], s_cur[j], p_new[j], max_iter, A, W, rhs, dx, u)
            if not ok:
                good = False
                break
            c = _centroid(p_new[j], H, n)
            sigma = 1 if c > 0 else -1
            ok2 = False
            if abs(c) > COPY_TEST:
                _shifted(p_new[j], sigma, H, n, z, q)
                ok2, s2 = _newton_exponent(B0[k], B1[k], s + 1j * sigma * rate[k], q, max_iter, A, W, rhs, dx, u)
            if abs(c) <= COPY_TEST:
                pass
            elif ok2:
                c2 = _centroid(q, H, n)
                score = abs(c) + 0.01 * abs(s.imag) / rate[k]
                score2 = abs(c2) + 0.01 * abs(s2.imag) / rate[k]
                if score2 < score:
                    s, c = s2, c2
                    for i in range(N):
                        p_new[j, i] = q[i]
                if abs(score2 - score) < COPY_TIE:
                    c = TIED  # nearly tied with its copy: the full selection decides this point
            else:
                c = TIED
            if _is_partnered(partner, j):
                if abs(s.imag) <= 1e-9 * max(1.0, abs(s)):
                    good = False  # the pair has met on the real axis: two real exponents now
                    break
                # a complex pair whose multipliers lie near the real axis: copies of it can
                # collide into two real exponents that the full selection would prefer
                angle = (s.imag * 2.0 * np.pi / rate[k]) % np.pi
                if min(angle, np.pi - angle) < REAL_AXIS:
                    c = TIED
            s_new[j] = s
            c_new[j] = c
        out_ok[k] = good
        if not good:
            misses += 1
            if misses >= 3:
                return k
            continue
        misses = 0
        for j in range(E):
            r = partner[j]
            if r >= 0:
                s_new[j] = np.conj(s_new[r])
                c_new[j] = -c_new[r]
                for i in range(N):
                    p_new[j, i] = np.conj(p_new[r, i])
            s_cur[j] = s_new[j]
            out_s[k, j] = s_new[j]
            out_centroid[k, j] = c_new[j]
            for i in range(N):
                p_cur[j, i] = p_new[j, i]
    return stop
