"""Compiled continuation core: the pseudo-arclength steps of :mod:`qvsym.hb.trace` in numba.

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

__all__ = ["trace", "correct_on_plane", "point_on_branch", "closed_form_point", "closed_form_batch",
           "neglected_jacobian", "newton_floor", "REACHED", "LANDING_FAILED", "FAILED_STEP", "BUDGET"]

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


# long: one pseudo-arclength step loop per lane, kept whole so it reads like trace.advance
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
def newton_floor(addr_rj, Q, w, params, repeat):
    """The floor of a continuation step: ``repeat`` Newton iterations of the corrector of
    :func:`trace` at (Q, w) (the compiled residual and Jacobian, the bordered (N + 1) system
    and its solve), each from the same point. Time it and divide by ``repeat``. Returns the
    sum of the lam updates (so that nothing is left out as unused)."""
    n = Q.shape[0]
    m = n + 1
    wk = _workspace(n, params.shape[0])
    y0, y, normal, scale = np.empty(m), np.empty(m), np.zeros(m), np.ones(m)
    for i in range(n):
        y0[i] = Q[i]
    y0[n] = w
    normal[n] = 1.0
    total = 0.0
    for _ in range(repeat):
        for i in range(m):
            y[i] = y0[i]
        _correct(addr_rj, addr_rj, -1, 0.0, params, y, y0, normal, 0.0, scale, False, 0.0, 0.0, 1, wk)
        total += y[n] - w
    return total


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
