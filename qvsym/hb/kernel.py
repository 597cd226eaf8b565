"""Compiled continuation core: pseudo-arclength steps of :mod:`qvsym.hb.continuation` in numba.

The same predictor, Newton corrector, tangent, step control and landing on the bounds as the
Python tracer (``continue_branch`` with ``engine="python"``), operation for operation, on the
standard problems: R(Q, w) = 0 in the frequency (``Problem`` or ``FixedParamsProblem``) and
R(Q, p_k) = 0 in one model parameter at fixed w. The closed form is called through the
machine-code addresses of :mod:`qvsym.hb.compiled` (an LLVM ``inttoptr`` call, so this module
is compiled once per installation and cached by numba, whatever the model). Every work array
is allocated once per call of :func:`trace`; the loop over steps allocates nothing.

One call advances one or several branches ("lanes", each with its own parameters, step
size and state) by up to ``budget`` points each and returns; the caller keeps the points
and calls again (progress bars, checkpoints and the point limit live in Python).

Status codes of a lane after a call (``state[b, 0]``):

=====  ==========================================================================
0      reached a bound: the last point lies exactly on it (branch complete)
1      overshot a bound, but Newton at the bound failed (complete, last point inside)
2      the corrector failed after step reduction below ``ds_min`` (failed)
3      the budget of points of this call is used up (call again)
=====  ==========================================================================
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["trace", "correct_on_plane", "REACHED", "LANDING_FAILED", "FAILED_STEP", "BUDGET"]

REACHED, LANDING_FAILED, FAILED_STEP, BUDGET = 0, 1, 2, 3

# settings vector: tol, max_newton, ds_min, ds_max, min_cos, target_newton
_TOL, _MAXNEWTON, _DSMIN, _DSMAX, _MINCOS, _TARGET = range(6)


@intrinsic
def _call_closed_form(typingctx, addr, Q, w, p, out0, out1, out2):
    """Call the compiled closed form at ``addr``: void f(double *Q, double w, double *p, double *out0..2)."""
    sig = types.void(addr, Q, w, p, out0, out1, out2)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        dptr = dbl.as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [dptr, dbl, dptr, dptr, dptr, dptr])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())

        def data(k):
            return context.make_array(signature.args[k])(context, builder, args[k]).data

        builder.call(fptr, [data(1), args[2], data(3), data(4), data(5), data(6)])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True)
def _evaluate(addr_rj, addr_jp, lam_index, omega, params, pw, Q, lam, R, J, Jw, Jp, Jl, dummy):
    """R, dR/dQ and dR/dlam at (Q, lam) into R, J, Jl."""
    n = R.shape[0]
    if lam_index < 0:
        _call_closed_form(addr_rj, Q, lam, params, R, J, Jw)
        for i in range(n):
            Jl[i] = Jw[i]
    else:
        for k in range(params.shape[0]):
            pw[k] = params[k]
        pw[lam_index] = lam
        _call_closed_form(addr_rj, Q, omega, pw, R, J, Jw)
        _call_closed_form(addr_jp, Q, omega, pw, Jp, dummy, dummy)
        for i in range(n):
            Jl[i] = Jp[i, lam_index]


@numba.njit(cache=True)
def _lu_solve(A, b, x, W, piv, m):
    """x = A^-1 b for the leading m x m block (partial pivoting, like LAPACK's getrf: the
    first largest |pivot|). A and b are not changed. False when a pivot is exactly zero.
    Also returns the sign of det A in piv[m] (+1 or -1)."""
    for i in range(m):
        for j in range(m):
            W[i, j] = A[i, j]
        x[i] = b[i]
    sign = 1
    for c in range(m):
        p = c
        big = abs(W[c, c])
        for i in range(c + 1, m):
            v = abs(W[i, c])
            if v > big:
                big = v
                p = i
        if W[p, c] == 0.0:
            piv[m] = 0
            return False
        if p != c:
            sign = -sign
            for j in range(m):
                tmp = W[c, j]
                W[c, j] = W[p, j]
                W[p, j] = tmp
            tmp = x[c]
            x[c] = x[p]
            x[p] = tmp
        d = W[c, c]
        if d < 0.0:
            sign = -sign
        for i in range(c + 1, m):
            f = W[i, c] / d
            W[i, c] = f
            if f != 0.0:
                for j in range(c + 1, m):
                    W[i, j] -= f * W[c, j]
                x[i] -= f * x[c]
    for i in range(m - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, m):
            s -= W[i, j] * x[j]
        x[i] = s / W[i, i]
    piv[m] = sign
    return True


@numba.njit(cache=True)
def _det_sign(A, W, piv, m):
    """Sign of det A (m x m): +1, -1, or 0 when a pivot is exactly zero."""
    for i in range(m):
        for j in range(m):
            W[i, j] = A[i, j]
    sign = 1
    for c in range(m):
        p = c
        big = abs(W[c, c])
        for i in range(c + 1, m):
            v = abs(W[i, c])
            if v > big:
                big = v
                p = i
        if W[p, c] == 0.0:
            return 0
        if p != c:
            sign = -sign
            for j in range(m):
                tmp = W[c, j]
                W[c, j] = W[p, j]
                W[p, j] = tmp
        d = W[c, c]
        if d < 0.0:
            sign = -sign
        for i in range(c + 1, m):
            f = W[i, c] / d
            if f != 0.0:
                for j in range(c + 1, m):
                    W[i, j] -= f * W[c, j]
    return sign


@numba.njit(cache=True)
def _finite(a):
    for v in a.ravel():
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def _correct(addr_rj, addr_jp, lam_index, omega, params, y, anchor, normal, ds, scale, fixed, fixed_lam, tol,
             max_newton, wk):
    """Newton onto the branch from y (changed in place): on the hyperplane
    normal . (y - anchor) / scale = ds, or at lam = fixed_lam when ``fixed``. Returns the
    iterations (0 on failure); wk holds R, J, Jl at the result."""
    R, J, Jw, Jp, Jl, dummy, pw, A, rhs, dy, W, piv = wk
    m = y.shape[0]
    n = m - 1
    if fixed:
        y[n] = fixed_lam
    for it in range(1, max_newton + 1):
        _evaluate(addr_rj, addr_jp, lam_index, omega, params, pw, y[:n], y[n], R, J, Jw, Jp, Jl, dummy)
        if not (_finite(R) and _finite(J)):
            return 0
        if fixed:
            for i in range(n):
                for j in range(n):
                    A[i, j] = J[i, j]
                rhs[i] = -R[i]
            if not _lu_solve(A, rhs, dy, W, piv, n):
                return 0
            dy[n] = 0.0
        else:
            g = 0.0
            for i in range(m):
                g += normal[i] * ((y[i] - anchor[i]) / scale[i])
            for i in range(n):
                for j in range(n):
                    A[i, j] = J[i, j]
                A[i, n] = Jl[i]
                rhs[i] = -R[i]
            for j in range(m):
                A[n, j] = normal[j] / scale[j]
            rhs[n] = -(g - ds)
            if not _lu_solve(A, rhs, dy, W, piv, m):
                return 0
        big = 0.0
        for i in range(m):
            y[i] += dy[i]
            if not math.isfinite(y[i]):
                return 0
            v = abs(dy[i] / scale[i])
            if v > big:
                big = v
        if big < tol:
            _evaluate(addr_rj, addr_jp, lam_index, omega, params, pw, y[:n], y[n], R, J, Jw, Jp, Jl, dummy)
            return it
    return 0


@numba.njit(cache=True)
def _tangent(J, Jl, scale, border, t, wk):
    """Unit tangent in scaled unknowns with border . t > 0 (border of unit length); False
    when the bordered matrix is singular. Also returns the sign of det [A; t] (branch-point
    test) as the second value."""
    R, Jx, Jw, Jp, Jlx, dummy, pw, A, rhs, dy, W, piv = wk
    m = t.shape[0]
    n = m - 1
    for i in range(n):
        for j in range(n):
            A[i, j] = J[i, j] * scale[j]
        A[i, n] = Jl[i] * scale[n]
        rhs[i] = 0.0
    for j in range(m):
        A[n, j] = border[j]
    rhs[n] = 1.0
    if not _lu_solve(A, rhs, t, W, piv, m):
        return False, 0
    s = 0.0
    for i in range(m):
        s += t[i] * t[i]
    s = math.sqrt(s)
    for i in range(m):
        t[i] /= s
    for j in range(m):
        A[n, j] = t[j]
    return True, _det_sign(A, W, piv, m)


@numba.njit(cache=True)
def _workspace(n, P):
    m = n + 1
    return (np.empty(n), np.empty((n, n)), np.empty(n), np.empty((n, P)), np.empty(n), np.empty(1), np.empty(P),
            np.empty((m, m)), np.empty(m), np.empty(m), np.empty((m, m)), np.zeros(m + 1, dtype=np.int64))


@numba.njit(cache=True)
def _adapt(ds, newton, settings):
    ds_max = settings[_DSMAX]
    target = settings[_TARGET]
    if ds < ds_max:
        if newton <= target - 1:
            ds = min(ds * 1.6, ds_max)
        elif newton == target:
            ds = min(ds * 1.2, ds_max)
    if newton >= target + 3:
        ds *= 0.5
    return ds


@numba.njit(cache=True)
def _scale_of(y, lam_scale, q_floor, scale):
    n = y.shape[0] - 1
    big = 0.0
    for i in range(n):
        v = abs(y[i])
        if v > big:
            big = v
    qs = max(big, q_floor)
    for i in range(n):
        scale[i] = qs
    scale[n] = lam_scale
    return qs


@numba.njit(cache=True)
def _border(t_cur, scale_cur, scale_new, t_old, border):
    """The previous tangent in the new scale (t_old) and its unit vector (border); returns |t_old|."""
    m = t_cur.shape[0]
    s = 0.0
    for i in range(m):
        t_old[i] = t_cur[i] * scale_cur[i] / scale_new[i]
        s += t_old[i] * t_old[i]
    s = math.sqrt(s)
    for i in range(m):
        border[i] = t_old[i] / s
    return s


# long: one pseudo-arclength step loop per lane, kept whole so it reads like continuation._advance
@numba.njit(cache=True)
def trace(addr_rj, addr_jp, lam_index, omega, params, lo, hi, lam_scale, q_floor, settings, budget,
          state, y_last, t_last, qs_last, Y, T, QS, JJ, JL, NEWT, DS, BPS):
    """Advance every lane by up to ``budget`` points.

    Parameters
    ----------
    addr_rj, addr_jp : int
        Addresses of the compiled ``residual_jacobian`` and ``jacobian_params``.
    lam_index : int
        -1: lam is the frequency w; k >= 0: lam is parameter k at the fixed ``omega``.
    omega : ndarray (L,)
        Fixed frequency of each lane (parameter continuation; ignored otherwise).
    params : ndarray (L, P)
        Parameters of each lane.
    lo, hi, lam_scale, q_floor : ndarray (L,)
        Range, scale of lam and floor of the Q scale of each lane.
    settings : ndarray (6,)
        tol, max_newton, ds_min, ds_max, min_cos, target_newton.
    state : ndarray (L, 4), float
        Per lane: [status, ds, Newton iterations so far, points written in this call]; lanes
        whose status is not BUDGET on entry are skipped.
    y_last, t_last : ndarray (L, N + 1); qs_last : ndarray (L,)
        The last point of each lane: (Q, lam), unit tangent in scaled unknowns, Q scale
        (updated in place).
    Y, T : ndarray (L, budget, N + 1); QS : (L, budget); JJ : (L, budget, N, N);
    JL : (L, budget, N); NEWT : (L, budget) int; DS : (L, budget); BPS : (L, budget) int
        The new points: (Q, lam), tangent, Q scale, dR/dQ, dR/dlam, Newton iterations, step
        (arclength from the previous point) and the sign of the branch-point determinant.
    """
    L = params.shape[0]
    m = y_last.shape[1]
    n = m - 1
    P = params.shape[1]
    wk = _workspace(n, P)
    y = np.empty(m)
    y_cur = np.empty(m)
    scale_cur = np.empty(m)
    scale_new = np.empty(m)
    t_cur = np.empty(m)
    t_new = np.empty(m)
    border = np.empty(m)
    t_old = np.empty(m)
    tol = settings[_TOL]
    max_newton = int(settings[_MAXNEWTON])
    ds_min = settings[_DSMIN]
    min_cos = settings[_MINCOS]
    for b in range(L):
        if int(state[b, 0]) != BUDGET:
            continue
        ds = state[b, 1]
        newton = int(state[b, 2])
        count = 0
        status = BUDGET
        pb = params[b]
        for i in range(m):
            y_cur[i] = y_last[b, i]
            t_cur[i] = t_last[b, i]
        for i in range(n):
            scale_cur[i] = qs_last[b]
        scale_cur[n] = lam_scale[b]
        while count < budget:
            # -- predictor and corrector, halving ds on failure or on a sharp turn
            accepted = False
            bp = 0
            qs_new = 0.0
            it = 0
            while ds >= ds_min:
                for i in range(m):
                    y[i] = y_cur[i] + ds * t_cur[i] * scale_cur[i]
                it = _correct(addr_rj, addr_jp, lam_index, omega[b], pb, y, y_cur, t_cur, ds, scale_cur, False, 0.0,
                              tol, max_newton, wk)
                if it == 0:
                    newton += max_newton
                else:
                    newton += it
                    qs_new = _scale_of(y, lam_scale[b], q_floor[b], scale_new)
                    s = _border(t_cur, scale_cur, scale_new, t_old, border)
                    ok, bp = _tangent(wk[1], wk[4], scale_new, border, t_new, wk)
                    if ok:
                        # cosine with the old tangent expressed in the new scale
                        c = 0.0
                        for i in range(m):
                            c += t_old[i] * t_new[i]
                        if c / s >= min_cos:
                            accepted = True
                            break
                ds *= 0.5
            if not accepted:
                status = FAILED_STEP
                break
            step = ds
            leaving = y[n] > hi[b] or y[n] < lo[b]
            if leaving:
                # -- the point exactly on the bound that the step overshot
                bound = hi[b] if y[n] > hi[b] else lo[b]
                f = (bound - y_cur[n]) / (y[n] - y_cur[n])
                for i in range(n):
                    y[i] = y_cur[i] + f * (y[i] - y_cur[i])
                y[n] = bound
                it = _correct(addr_rj, addr_jp, lam_index, omega[b], pb, y, y, t_cur, 0.0, scale_new, True, bound,
                              tol, max_newton, wk)
                if it == 0:
                    status = LANDING_FAILED
                    break
                newton += it
                step = 0.0
                for i in range(m):
                    step += t_cur[i] * ((y[i] - y_cur[i]) / scale_cur[i])
                qs_new = _scale_of(y, lam_scale[b], q_floor[b], scale_new)
                _border(t_cur, scale_cur, scale_new, t_old, border)
                ok, bp = _tangent(wk[1], wk[4], scale_new, border, t_new, wk)
                if not ok:
                    status = LANDING_FAILED
                    break
            # -- record the new point
            for i in range(m):
                Y[b, count, i] = y[i]
                T[b, count, i] = t_new[i]
            QS[b, count] = qs_new
            J, Jl = wk[1], wk[4]
            for i in range(n):
                JL[b, count, i] = Jl[i]
                for j in range(n):
                    JJ[b, count, i, j] = J[i, j]
            NEWT[b, count] = it
            DS[b, count] = step
            BPS[b, count] = bp
            count += 1
            ds = _adapt(ds, it, settings)
            for i in range(m):
                y_cur[i] = y[i]
                t_cur[i] = t_new[i]
                scale_cur[i] = scale_new[i]
            if leaving:
                status = REACHED
                break
        state[b, 0] = status
        state[b, 1] = ds
        state[b, 2] = newton
        state[b, 3] = count
        for i in range(m):
            y_last[b, i] = y_cur[i]
            t_last[b, i] = t_cur[i]
        qs_last[b] = scale_cur[0]


@numba.njit(cache=True)
def correct_on_plane(addr_rj, addr_jp, lam_index, omega, params, y0, anchor, normal, ds, scale, fixed, fixed_lam,
                     tol, max_newton, out_y, out_J, out_Jl):
    """The corrector alone (location of bifurcations, starts): Newton from y0 on the plane
    normal . (y - anchor) / scale = ds (or at lam = fixed_lam); writes y, dR/dQ, dR/dlam and
    returns the iterations (0 on failure)."""
    m = y0.shape[0]
    n = m - 1
    wk = _workspace(n, params.shape[0])
    for i in range(m):
        out_y[i] = y0[i]
    it = _correct(addr_rj, addr_jp, lam_index, omega, params, out_y, anchor, normal, ds, scale, fixed, fixed_lam,
                  tol, max_newton, wk)
    if it:
        J, Jl = wk[1], wk[4]
        for i in range(n):
            out_Jl[i] = Jl[i]
            for j in range(n):
                out_J[i, j] = J[i, j]
    return it


@numba.njit(cache=True)
def point_on_branch(addr_rj, addr_jp, lam_index, omega, params, base_y, base_t, base_scale, sigma, tol, max_newton,
                    out_y, out_J, out_Jl, out_t, out_scale):
    """The branch point at arclength ``sigma`` from the point (base_y, base_t, base_scale):
    corrected on the plane base_t . (y - base_y) / base_scale = sigma, with its unit tangent
    oriented along base_t (Q scale floored at 1e-300, as the location of bifurcations does).
    Returns the Newton iterations, 0 on failure."""
    m = base_y.shape[0]
    n = m - 1
    wk = _workspace(n, params.shape[0])
    for i in range(m):
        out_y[i] = base_y[i] + sigma * base_t[i] * base_scale[i]
    it = _correct(addr_rj, addr_jp, lam_index, omega, params, out_y, base_y, base_t, sigma, base_scale, False, 0.0,
                  tol, max_newton, wk)
    if it == 0:
        return 0
    _scale_of(out_y, base_scale[n], 1e-300, out_scale)
    t_old = np.empty(m)
    border = np.empty(m)
    _border(base_t, base_scale, out_scale, t_old, border)
    J, Jl = wk[1], wk[4]
    for i in range(n):
        out_Jl[i] = Jl[i]
        for j in range(n):
            out_J[i, j] = J[i, j]
    ok, bp = _tangent(out_J, out_Jl, out_scale, border, out_t, wk)
    return it if ok else 0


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


@intrinsic
def _call_closed_form_batch(typingctx, addr, Q, w, p, out0, out1, out2, count):
    """void f(double *Q, double *w, double *p, double *out0..2, int64 B) at ``addr``."""
    sig = types.void(addr, Q, w, p, out0, out1, out2, count)

    def codegen(context, builder, signature, args):
        dbl = ir.DoubleType()
        dptr = dbl.as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [dptr, dptr, dptr, dptr, dptr, dptr, ir.IntType(64)])
        fptr = builder.inttoptr(args[0], fnty.as_pointer())

        def data(k):
            return context.make_array(signature.args[k])(context, builder, args[k]).data

        builder.call(fptr, [data(1), data(2), data(3), data(4), data(5), data(6), args[7]])
        return context.get_dummy_value()

    return sig, codegen


@numba.njit(cache=True)
def closed_form_point(addr, Q, w, p, out0, out1, out2):
    """Call the compiled closed form at ``addr`` on one point (C-contiguous float arrays)."""
    _call_closed_form(addr, Q, w, p, out0, out1, out2)


@numba.njit(cache=True)
def closed_form_batch(addr, Q, w, p, out0, out1, out2, count):
    """Call the compiled batch loop at ``addr`` on ``count`` points (layouts of the numpy module)."""
    _call_closed_form_batch(addr, Q, w, p, out0, out1, out2, count)


@numba.njit(cache=True)
def neglected_jacobian(AK, BK, AC, BC, M, ks, Om, J):
    """J_hh of :func:`qvsym.hb.aft.truncation_ratio` into J (Nh, Nh, count): the Galerkin
    products of df/dq and df/dq' with cos l theta, sin l theta on the harmonics ``ks`` from
    their coefficient tables AK, BK, AC, BC (n, n, 2Hx + 1, count), mass M (n, n, count),
    Om = w / v (count,). The same formulas as the numpy path (qvsym.hb.aft._neglected_jacobian)."""
    n = AK.shape[0]
    count = AK.shape[3]
    nh = ks.shape[0]
    for kh in range(nh):
        k = ks[kh]
        for lh in range(nh):
            l_ = ks[lh]
            d = abs(k - l_)
            t = k + l_
            sg = 1.0 if l_ > k else (-1.0 if l_ < k else 0.0)
            diag = 1.0 if k == l_ else 0.0
            for i in range(n):
                for j in range(n):
                    rc = (kh * 2) * n + i
                    rs = (kh * 2 + 1) * n + i
                    cc = (lh * 2) * n + j
                    cs = (lh * 2 + 1) * n + j
                    for b in range(count):
                        lOm = l_ * Om[b]
                        mass = diag * (l_ * 1.0) ** 2 * Om[b] ** 2 * M[i, j, b]
                        Acc = 0.5 * (AK[i, j, d, b] + AK[i, j, t, b])
                        Ass = 0.5 * (AK[i, j, d, b] - AK[i, j, t, b])
                        Bcs = 0.5 * (BK[i, j, t, b] + sg * BK[i, j, d, b])
                        Bsc = 0.5 * (BK[i, j, t, b] - sg * BK[i, j, d, b])
                        Ccc = 0.5 * (AC[i, j, d, b] + AC[i, j, t, b])
                        Css = 0.5 * (AC[i, j, d, b] - AC[i, j, t, b])
                        Ccs = 0.5 * (BC[i, j, t, b] + sg * BC[i, j, d, b])
                        Csc = 0.5 * (BC[i, j, t, b] - sg * BC[i, j, d, b])
                        J[rc, cc, b] = Acc - lOm * Ccs - mass
                        J[rc, cs, b] = Bcs + lOm * Ccc
                        J[rs, cc, b] = Bsc - lOm * Css
                        J[rs, cs, b] = Ass + lOm * Csc - mass
