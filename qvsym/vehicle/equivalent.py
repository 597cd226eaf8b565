"""Statistical (Gaussian equivalent) linearisation of a nonlinear car on a random road: a fast,
approximate estimate of its RMS responses, labelled as such and checked against simulation.

The car's force f(q, q') is replaced by the linear one whose stiffness and damping are the
Gaussian expectations of its tangents over the response itself (Roberts and Spanos,
*Random Vibration and Statistical Linearization*, Wiley 1990, ch. 5)::

    K_eq = E[df/dq (q, q')],   C_eq = E[df/dq' (q, q')],   (q, q') ~ N(q0, Sigma)

with Sigma the stationary covariance of the state of the linear car (K_eq, C_eq) on the road
(the spectral integral of :mod:`qvsym.vehicle.road_spectral` of [Q; i w Q]); the output rows are
averaged the same way. Starting from the tangent at the static equilibrium, the fixed point is
iterated until the output variances change by less than ``tol``. The expectations use the
third-degree spherical-radial cubature (2 d points x0 +- sqrt(d) L e_i, L L^T = Sigma,
d = 2n; Arasaratnam and Haykin, IEEE Trans. Autom. Control 54 (2009) 1254-1269), exact for
polynomials of degree 3: for tangents of a cubic force (the presets' suspensions) the
expectation is exact, and what remains approximate is the assumption of the method, a
Gaussian response about the static equilibrium (mean shifts from even terms such as ks2 s^2 or
cs2 s'^2 are not modelled). The inputs enter with the matrices of the linearisation at rest.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from qvsym.errors import ConvergenceError

__all__ = ["equivalent_linearization", "state_covariance", "cubature_points"]


def state_covariance(lin, psd, wheels, speed, track_width=None, coherence_model="identical", epsrel=1e-9):
    """Stationary covariance (2n, 2n) of the state [q, q'] of the linear car ``lin`` on the road
    ``psd`` at ``speed``: the spectral integral of X S X^H, X = [Q; i 2 pi f Q] (relative
    tolerance ``epsrel``)."""
    from scipy.integrate import quad_vec

    from qvsym.vehicle.road_transfer import input_cross_psd, output_transfer

    n = lin.M.shape[0]
    lo, hi = psd.band[0] * speed, psd.band[1] * speed
    if not (lo > 0 and math.isfinite(hi)):
        raise ValueError("state_covariance needs a band-limited road PSD")

    def integrand(u):
        f = math.exp(u)
        _, Q = output_transfer(lin, [f])
        X = np.concatenate([Q[0], 2j * np.pi * f * Q[0]], axis=0)
        S = input_cross_psd(psd, wheels, speed, [f], track_width, coherence_model)[0]
        return np.real(X @ S @ X.conj().T).ravel() * f

    fn = lin.natural_frequencies()
    breaks = sorted(math.log(x) for x in fn if lo < x < hi)
    total, _ = quad_vec(integrand, math.log(lo), math.log(hi), epsrel=epsrel, epsabs=0.0, points=breaks or None,
                        limit=2000)
    P = np.asarray(total, dtype=float).reshape(2 * n, 2 * n)
    return (P + P.T) / 2


def cubature_points(mean, cov):
    """The 2 d points (d, 2d) and equal weights of the third-degree spherical-radial rule for
    N(mean, cov), exact for the expectation of polynomials of degree <= 3."""
    d = mean.shape[0]
    w, V = np.linalg.eigh(cov)
    L = V * np.sqrt(np.maximum(w, 0.0))
    offsets = math.sqrt(d) * np.concatenate([L, -L], axis=1)
    return mean[:, None] + offsets, np.full(2 * d, 1.0 / (2 * d))


def _expected_rows(rm, p, X, weights, omega, base):
    """E[K], E[C], E[d output / dq], E[d output / dq'] over the points X (2n, S)."""
    tm, n = rm.tm, rm.model.n_dof
    S = X.shape[1]
    P = np.repeat(p[:, None], S, axis=1)
    q, v = X[:n], X[n:]
    K, C = (np.asarray(a, dtype=float).reshape(n, n, S) for a in tm.force_tangents(q, v, np.zeros(S), omega, P))
    K_eq, C_eq = K @ weights, C @ weights
    if not rm.model.output_names:
        return K_eq, C_eq, base.Dq, base.Dv
    rows = []
    for block in (0, 1):
        cols = []
        for i in range(n):
            h = 1e-6 * max(float(np.max(np.abs(X[block * n + i]))), 1e-3)
            up, down = X.copy(), X.copy()
            up[block * n + i] += h
            down[block * n + i] -= h
            d = (np.asarray(tm.output_values(up[:n], up[n:], np.zeros(S), omega, P), dtype=float)
                 - np.asarray(tm.output_values(down[:n], down[n:], np.zeros(S), omega, P), dtype=float)) / (2 * h)
            cols.append(d.reshape(-1, S) @ weights)
        rows.append(np.stack(cols, axis=1))
    return K_eq, C_eq, rows[0], rows[1]


def _output_covariance(lin, cov):
    """Covariance of the outputs' state part (Dq q + Dv q'), enough to watch the iteration settle."""
    D = np.concatenate([lin.Dq, lin.Dv], axis=1)
    return D @ cov @ D.T


def equivalent_linearization(rm, p, psd, speed, *, track_width=None, coherence_model="identical", omega=0.0,
                             tol=1e-6, max_iter=60):
    """The Gaussian equivalent linearisation of ``rm`` at parameters ``p`` on the road ``psd``
    at ``speed`` (module docstring). Returns (Linearization with K_eq, C_eq and the averaged
    output rows, iterations). Raises ConvergenceError when the fixed point is not reached."""
    from qvsym.vehicle.road_model import linearize

    base = linearize(rm, p, omega=omega)
    p = np.array(p, dtype=float)
    p[rm.slots.ravel()] = 0.0
    n = base.M.shape[0]
    x0 = np.concatenate([base.q0, np.zeros(n)])
    lin, last = base, None
    for it in range(1, max_iter + 1):
        cov = state_covariance(lin, psd, wheels=rm.wheels, speed=speed, track_width=track_width,
                               coherence_model=coherence_model)
        X, weights = cubature_points(x0, cov)
        K, C, Dq, Dv = _expected_rows(rm, p, X, weights, omega, base)
        lin = replace(base, K=K, C=C, Dq=Dq, Dv=Dv)
        if np.any(np.real(lin.eigenvalues()) >= 0):
            raise ConvergenceError(f"the equivalent linear car lost its damping at iteration {it} "
                                   f"({speed:g} m/s): statistical linearisation does not apply here")
        var = np.diag(_output_covariance(lin, cov))
        if last is not None and np.all(np.abs(var - last) <= tol * np.maximum(np.abs(var), 1e-300)):
            return lin, it
        last = var
    raise ConvergenceError(f"statistical linearisation did not settle in {max_iter} iterations at {speed:g} m/s")
