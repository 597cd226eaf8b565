"""The linear car's transfer functions on a road and the spectral integral of its variances:
the pieces :mod:`qvsym.vehicle.road_spectral` (the exact answer) and
:mod:`qvsym.vehicle.equivalent` (statistical linearisation) share (formulas in the former's
docstring)."""

from __future__ import annotations

import math

import numpy as np

from qvsym.road.iso8608 import coherence

__all__ = ["output_transfer", "input_cross_psd", "spectral_variance", "EPSREL"]

#: relative tolerance of the spectral quadrature
EPSREL = 1e-11


def output_transfer(lin, f):
    """Output transfer functions O(i 2 pi f) per unit input, shape (NF, NO, NI), and the
    coordinates' Q, (NF, n, NI), at frequencies ``f`` (Hz, shape (NF,))."""
    w = 2 * np.pi * np.atleast_1d(np.asarray(f, dtype=float))
    Z = lin.K[None] - (w ** 2)[:, None, None] * lin.M[None] + 1j * w[:, None, None] * lin.C[None]
    rhs = -(lin.Fy[None] + 1j * w[:, None, None] * lin.Fyd[None])
    Q = np.linalg.solve(Z, rhs)
    iw = (1j * w)[:, None, None]
    O = (lin.Dq[None] + iw * lin.Dv[None]) @ Q + lin.Dy[None] + iw * lin.Dyd[None] + iw ** 2 * lin.Dydd[None]
    return O, Q


def input_cross_psd(psd, wheels, speed, f, track_width=None, coherence_model="identical"):
    """Cross-PSD S_ij(f) (m^2/Hz) of the wheels' inputs at ``speed``, shape (NF, NI, NI)."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    V = float(speed)
    n = f / V
    g = psd(n) / V
    tracks = [w.track for w in wheels]
    d = np.array([w.offset for w in wheels])
    same = np.array([[a == b for b in tracks] for a in tracks])
    coh = np.ones_like(n) if all(same.ravel()) else coherence(n, track_width, coherence_model, psd.waviness)
    mix = np.where(same[None], 1.0, coh[:, None, None])
    phase = np.exp(-2j * np.pi * f[:, None, None] * (d[:, None] - d[None, :])[None] / V)
    return g[:, None, None] * mix * phase


def spectral_variance(lin, psd, wheels, speed, weighting=None, track_width=None, coherence_model="identical"):
    """Variance of every output (NO,) by the spectral integral over the band (module docstring);
    ``weighting`` (a :class:`~qvsym.vehicle.comfort.Weighting`) multiplies the integrand by |W(f)|^2.
    Returns (variance, converged (NO,) bool): False where the integral grows without bound."""
    from scipy.integrate import quad_vec

    lo, hi = psd.band[0] * speed, psd.band[1] * speed
    finite = math.isfinite(hi)
    fn = lin.natural_frequencies()
    f_lo = lo if lo > 0 else 1e-6 * max(min(fn[fn > 0], default=1.0), psd.cut_on * speed or 1.0)
    f_hi = hi if finite else 1e6 * max(float(np.max(fn)) if fn.size else 1.0, (psd.cut_off or 1.0) * speed)

    def integrand(u):
        f = math.exp(u)
        O, _ = output_transfer(lin, [f])
        S = input_cross_psd(psd, wheels, speed, [f], track_width, coherence_model)
        # a Hermitian form of the positive semi-definite S: below 0 only by rounding (a roll
        # output on identical tracks), so clipped there
        s = np.maximum(np.real(np.einsum("ki,ij,kj->k", O[0], S[0], np.conj(O[0]))), 0.0)
        if weighting is not None:
            s = s * float(weighting(f)) ** 2
        return s * f

    breaks = sorted({math.log(x) for x in list(fn) + [psd.cut_on * speed, (psd.cut_off or 0) * speed]
                     if x and f_lo < x < f_hi})
    total, _ = quad_vec(integrand, math.log(f_lo), math.log(f_hi), epsrel=EPSREL, epsabs=0.0, points=breaks or None,
                        limit=2000)
    converged = np.ones(total.shape, dtype=bool)
    if not finite:
        tail = integrand(math.log(f_hi))
        converged = tail <= 1e-9 * np.maximum(total, 1e-300)
    return np.asarray(total, dtype=float), converged
