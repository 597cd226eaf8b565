"""Exact location of folds and amplitude peaks on the compiled core, in one compiled call.

The same method as :func:`qvsym.hb.detection.locate_all` with the Python corrector: Brent's
method on the arclength sigma of the step after a point, each trial point corrected onto the
branch on the hyperplane t . (y - y_a) / scale = sigma (:func:`qvsym.hb.kernel.point_on_branch`)
and its test function read from the tangent there. The root finder follows scipy's
``brentq`` (the algorithm of its brentq.c, by Charles Harris) step for step with the same
tolerances, so both paths try the same sigmas and find the same point to round-off; what
goes away is the Python round trip per trial point (about 30 us each, some 60 per curve).

Status codes of :func:`locate_root`:

=====  ==================================================================
0      located: the point at the root is in the output arrays
1      no sign change between sigma = 0 and the step (nothing to locate)
2      the corrector failed at a trial point
3      Brent's method did not converge in ``maxiter`` iterations
4      the corrector failed at the root
=====  ==================================================================
"""

from __future__ import annotations

import math

import numba
import numpy as np

from qvsym.hb.kernel import point_on_branch

__all__ = ["locate_root", "LOCATED", "NO_SIGN_CHANGE", "FAILED_ON_THE_WAY", "NOT_CONVERGED", "FAILED_AT_ROOT",
           "XTOL", "RTOL", "MAXITER"]

LOCATED, NO_SIGN_CHANGE, FAILED_ON_THE_WAY, NOT_CONVERGED, FAILED_AT_ROOT = range(5)

#: the tolerances of the location (those of detection's brentq call)
XTOL, RTOL, MAXITER = 1e-15, 4 * np.finfo(float).eps, 100


@numba.njit(cache=True)
def _test_value(ic, is_, y, t, scale):
    """The fold test t_lam (ic < 0) or the peak test Qc dQc/ds + Qs dQs/ds of harmonic (ic, is_)."""
    if ic < 0:
        return t[t.shape[0] - 1]
    return y[ic] * (t[ic] * scale[ic]) + y[is_] * (t[is_] * scale[is_])


# long: Brent's method as in scipy's brentq.c, kept whole so the two can be read side by side
@numba.njit(cache=True)
def locate_root(addr_rj, addr_jp, lam_index, omega, params, base_y, base_t, base_scale, ds, ic, is_, tol,
                max_newton, out_y, out_J, out_Jl, out_t, out_scale):
    """Root in sigma in (0, ds) of the fold test (``ic`` < 0) or of the peak test of the
    coefficients ``ic``, ``is_``, from the branch point (base_y, base_t, base_scale).

    Returns (status, sigma, Newton iterations at the root); on LOCATED the point (Q, lam),
    dR/dQ, dR/dlam, unit tangent and scale are in out_y, out_J, out_Jl, out_t, out_scale.
    """
    xtol, rtol, maxiter = XTOL, RTOL, MAXITER
    fpre = _test_value(ic, is_, base_y, base_t, base_scale)
    if point_on_branch(addr_rj, addr_jp, lam_index, omega, params, base_y, base_t, base_scale, ds, tol, max_newton,
                       out_y, out_J, out_Jl, out_t, out_scale) == 0:
        return FAILED_ON_THE_WAY, 0.0, 0
    fcur = _test_value(ic, is_, out_y, out_t, out_scale)
    if not fpre * fcur < 0:
        return NO_SIGN_CHANGE, 0.0, 0
    xpre, xcur = 0.0, ds
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    root = math.nan
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and (fpre < 0) != (fcur < 0):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            root = xcur
            break
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:
                stry = -fcur * (xcur - xpre) / (fcur - fpre)   # interpolate
            else:
                dpre = (fpre - fcur) / (xpre - xcur)            # extrapolate
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):
                spre, scur = scur, stry                        # a good short step
            else:
                spre, scur = sbis, sbis                        # bisect
        else:
            spre, scur = sbis, sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        if xcur <= 0.0:
            fcur = _test_value(ic, is_, base_y, base_t, base_scale)
        else:
            if point_on_branch(addr_rj, addr_jp, lam_index, omega, params, base_y, base_t, base_scale, xcur, tol,
                               max_newton, out_y, out_J, out_Jl, out_t, out_scale) == 0:
                return FAILED_ON_THE_WAY, xcur, 0
            fcur = _test_value(ic, is_, out_y, out_t, out_scale)
    if math.isnan(root):
        return NOT_CONVERGED, xcur, 0
    it = point_on_branch(addr_rj, addr_jp, lam_index, omega, params, base_y, base_t, base_scale, root, tol,
                         max_newton, out_y, out_J, out_Jl, out_t, out_scale)
    return (LOCATED if it else FAILED_AT_ROOT), root, it
