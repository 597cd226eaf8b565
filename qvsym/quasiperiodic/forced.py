"""Quasi-periodic forced responses to two incommensurate excitation frequencies w and r w.

The model declares the second tone through a phase parameter (``F2*cos(phi)``, read as
phi = r w t: the model language admits only functions periodic in w t); the response is
sought on the 2-torus theta1 = w t, theta2 = r w t (both frequencies fixed by the forcing, no
phase condition) and continued in w at fixed r by pseudo-arclength
(:mod:`qvsym.quasiperiodic.continuation`).
"""

from __future__ import annotations

import logging

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.quasiperiodic.continuation import ArclengthSettings, arclength, newton, null_tangent
from qvsym.quasiperiodic.solution import QuasiPeriodicBranch, Torus
from qvsym.quasiperiodic.system import two_frequency_system
from qvsym.results import COMPLETE, FAILED, STOPPED

__all__ = ["two_tone_response", "solve_two_tone"]

log = logging.getLogger(__name__)


def solve_two_tone(system, omega, ratio, guess=None, tol=1e-12):
    """The two-tone response at w = ``omega`` (rad/s), w2 = ``ratio`` w, as a :class:`Torus`."""
    r = float(ratio)
    x0 = np.zeros(system.size) if guess is None else np.asarray(guess, dtype=float).ravel()

    def fun(x):
        R, J, _, _ = system.residual_jacobian(x, omega, r * omega)
        return R, J

    x, its, ok = newton(fun, x0, tol, 50)
    if not ok:
        raise ConvergenceError(f"two-tone harmonic balance did not converge at w = {omega:g} rad/s in {its} "
                               "iterations: start from a nearer guess or use more harmonics")
    return Torus(system.model, system.truncation, system.truncation.blocks(x), float(omega), float(r * omega))


def two_tone_response(model, phase, ratio, omega=(1.0, 2.0), harmonics=(3, 3), samples=None, step=0.02,
                      max_points=400, progress=None):
    """Quasi-periodic response of ``model`` to forcing at w and r w, continued over ``omega``.

    Parameters
    ----------
    model : Model or str
        Forced at w (terms in w t) and through the phase parameter ``phase`` (any periodic
        function of it, for example ``F2*cos(phi)``).
    phase : str
        Name of the phase parameter, set to r w t.
    ratio : float
        r, the second frequency over the first (irrational for a quasi-periodic response;
        a rational p/q gives a periodic response that the series represents too).
    omega : (lo, hi)
        Range of w (rad/s); the branch starts at lo.
    harmonics : (H1, H2)
        Box truncation (:mod:`qvsym.quasiperiodic.basis`).
    samples : (N1, N2), optional
        AFT grid (default exact for polynomial models).
    step : float
        First step in scaled arclength.
    max_points : int
    progress : callable (count, omega) or None

    Returns
    -------
    QuasiPeriodicBranch (kind "two-tone")
    """
    lo, hi = (float(v) for v in omega)
    if not 0 < lo < hi:
        raise InputError(f"omega must be a range 0 < lo < hi (rad/s), got {omega!r}")
    system = two_frequency_system(model, harmonics, "phase", phase, samples)
    r = float(ratio)
    if not r > 0:
        raise InputError(f"ratio must be positive, got {ratio!r}")
    start = solve_two_tone(system, lo, r)
    x0 = start.coefficients.ravel()
    size = max(float(np.max(np.abs(x0))), 1e-12)
    scale = np.append(np.full(system.size, size), hi - lo)

    def fun(y):
        R, J, Jw, Jw2 = system.residual_jacobian(y[:-1], y[-1], r * y[-1])
        return R, np.column_stack([J, Jw + r * Jw2])

    y0 = np.append(x0, lo)
    t0 = null_tangent(fun(y0)[1], scale)
    if t0[-1] < 0:
        t0 = -t0

    def stop(y, _previous):
        return "reached the end of the range" if y[-1] >= hi or y[-1] <= lo - 1e-9 * hi else None

    settings = ArclengthSettings(step=step, max_points=max_points)
    points, reason, code, retries = arclength(fun, y0, t0, scale, settings, stop,
                                              None if progress is None else lambda k, y: progress(k, y[-1]))
    status = {0: COMPLETE, 1: STOPPED, -1: FAILED}[code]
    if retries:
        reason += f"; {retries} corrector failure(s) retried with a halved step"
    if status != COMPLETE:
        log.warning("two-tone response of %s: %s", system.model.name, reason)
    w = points[:, -1]
    C = points[:, :-1].reshape(len(points), system.truncation.width, system.truncation.n_dof)
    amp = np.array([system.quasi_amplitude(c) for c in C])
    return QuasiPeriodicBranch(system.model, system.truncation, w, r * w, C, amp, [], status, reason, retries,
                               "two-tone", lambda tor: solve_two_tone(system, tor.omega, r, tor.coefficients))
