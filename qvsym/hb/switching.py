"""Branch switching at a period-doubling point onto the period-2 (v = 2) branch."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb.branch import ContinuationSettings, Problem, correct
from qvsym.hb.continuation import continue_branch
from qvsym.hb.curve import Bifurcation, max_abs
from qvsym.hb.layout import Layout
from qvsym.hb.stability import floquet_multipliers
from qvsym.hb.system import harmonic_system

__all__ = ["switch_to_period_doubled", "embed_subharmonic"]


def embed_subharmonic(Q, layout, subharmonic):
    """Coefficients Q of a branch with order v (layout) written in the ansatz of order
    ``subharmonic`` = m v with m H harmonics: harmonic k -> harmonic m k.

    Returns
    -------
    Q_new : ndarray, shape (n (2 m H + 1),)
    """
    m = subharmonic // layout.subharmonic
    if m * layout.subharmonic != subharmonic:
        raise InputError(f"subharmonic {subharmonic} is not a multiple of {layout.subharmonic}")
    new = Layout(layout.coordinates, m * layout.harmonics, subharmonic)
    out = np.zeros(new.size)
    for i in range(layout.n_dof):
        out[new.index(i, 0)] = Q[layout.index(i, 0)]
        for k in range(1, layout.harmonics + 1):
            out[new.index(i, m * k, "c")] = Q[layout.index(i, k, "c")]
            out[new.index(i, m * k, "s")] = Q[layout.index(i, k, "s")]
    return out, new


def switch_to_period_doubled(curve, bifurcation, omega=None, harmonics=None, direction=None,
                             method=None, max_points=5000, stability=True, amplitude=None):
    """Branch switching at a period-doubling point onto the period-2 (v = 2) branch.

    The period-1 solution at the bifurcation is written in the v = 2 ansatz with 2H
    harmonics; there its extended Jacobian [dR/dQ, dR/dw] has a two-dimensional null
    space: the embedded period-1 tangent and the period-doubled mode (odd harmonics of
    theta = w t / 2). The new branch starts along the latter.

    Parameters
    ----------
    curve : Curve
        A v = 1 frequency response.
    bifurcation : Bifurcation
        One of ``curve.bifurcations`` of kind "period-doubling".
    omega : (float, float), optional
        Range of the new branch (default: that of ``curve``).
    harmonics : int, optional
        H of the v = 2 branch (default 2 H of the curve).
    direction : float, optional
        +1 or -1: the side of the null vector to start on (default: +1, else -1). The
        two sides give the same orbit shifted by one forcing period.
    amplitude : float, optional
        Size of the first step along the period-doubled mode (default 1e-2 of the orbit).

    Returns
    -------
    Curve
        The v = 2 branch, from the bifurcation (its first point, listed as a
        "branch-point") to a bound of ``omega``.
    """
    if bifurcation.kind != "period-doubling":
        raise InputError(f"branch switching onto v = 2 needs a period-doubling point, got a {bifurcation.kind}")
    if curve.parameter is not None or curve.subharmonic != 1:
        raise InputError("branch switching onto v = 2 starts from a v = 1 frequency response")
    H2 = harmonics or 2 * curve.harmonics
    system = harmonic_system(curve.model, H2, 2, method or curve.method)
    Q2, _ = embed_subharmonic(bifurcation.Q, curve.layout, 2)
    if H2 != 2 * curve.harmonics:
        Qfull = np.zeros(system.size)
        n = curve.layout.n_dof
        m = min(Q2.size, Qfull.size)
        Qfull[:m] = Q2[:m]
        Q2 = Qfull
        del n
    w0 = float(bifurcation.omega)
    R, J, Jw = system.residual_jacobian(Q2, w0)
    A = np.column_stack([np.asarray(J), np.asarray(Jw)])
    scale = np.concatenate([np.full(system.size, max(np.max(np.abs(Q2)), 1e-300)), [1.0]])
    _, sv, Vt = np.linalg.svd(A * scale)
    # the period-doubled mode lives in the odd harmonics of theta = w t / 2
    odd = np.zeros(system.size + 1, dtype=bool)
    for i in range(curve.layout.n_dof):
        for k in range(1, H2 + 1, 2):
            odd[system.layout.index(i, k, "c")] = odd[system.layout.index(i, k, "s")] = True
    cands = Vt[-2:]
    weights = [np.linalg.norm(v[odd]) for v in cands]
    phi = cands[int(np.argmax(weights))] * scale
    size = amplitude if amplitude is not None else 1e-2 * max(np.max(np.abs(Q2)), 1e-300)
    phi = phi / np.max(np.abs(phi[:-1]))
    lo, hi = (float(curve.omega.min()), float(curve.omega.max())) if omega is None else omega
    problem = Problem(system)
    y = None
    for sgn in ((direction,) if direction else (1.0, -1.0)):
        y0 = np.concatenate([Q2, [w0]]) + sgn * size * phi
        # correct at fixed w: the period-doubled branch leaves transversally to w
        out = correct(problem, y0, y0, None, 0.0, scale, ContinuationSettings(tol=1e-10, max_newton=50), fixed_lam=y0[-1])
        if out is not None and np.linalg.norm(out[0][:-1][odd[:-1]]) >= 1e-3 * size:
            y, phi = out[0], sgn * phi
            break
    if y is None:
        raise ConvergenceError(f"no period-doubled branch found next to w = {w0:.6g} rad/s; try another amplitude")
    # trace away from the bifurcation only: the other side is the same orbit shifted by
    # one forcing period (theta -> theta + pi), not a new branch
    try:
        half = continue_branch(problem, (lo, hi), start=y[:-1], start_lam=float(y[-1]), dof=curve.dof,
                              max_points=max_points, stability=stability, first_tangent=phi)
    except ConvergenceError as exc:  # fallback: the traced part is returned with its FAILED status and message
        if exc.partial is None:   # nothing traced away from the point: the failure itself is the answer
            raise
        half = exc.partial
    mu0 = floquet_multipliers(system, Q2, w0, J_Q=np.asarray(J))[0] if stability else \
        np.full(2 * curve.layout.n_dof, np.nan + 0j)
    start = Bifurcation("branch-point", w0, max_abs(system.layout, Q2, curve.dof), 0, Q2, w0, mu0)
    shift = [replace(x, index=x.index + 1) for x in half.bifurcations]
    return replace(half, Q=np.column_stack([Q2, half.Q]), omega=np.concatenate([[w0], half.omega]),
                   values=np.concatenate([[w0], half.values]),
                   stable=np.concatenate([half.stable[:1], half.stable]),  # mu0 is on the unit circle
                   multipliers=np.vstack([mu0[None, :], half.multipliers]),
                   bifurcations=[start] + shift, peaks=[replace(x, index=x.index + 1) for x in half.peaks])
