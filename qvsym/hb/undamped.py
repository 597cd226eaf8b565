"""Modes without damping in the linearisation at rest, named before a forced response is solved.

At q = 0, q' = 0 the model is M dq'' + C dq' + K dq = (forcing), K = df/dq, C = df/dq' from
the generated time-domain tangents. A mode phi of K phi = w^2 M phi with phi^T C phi = 0 has no
modal damping; C is positive semidefinite (it comes from a dissipation function), so then
C phi = 0 and phi is an exact, undamped mode of the damped linearisation: its linear resonance
at w is unbounded, and a forced response near it is held only by nonlinear damping, if any.
A branch that climbs it runs away (see :data:`qvsym.hb.trace.RUNAWAY_GROWTH`).
"""

from __future__ import annotations

import logging
import math

import numpy as np

__all__ = ["undamped_modes", "undamped_note", "UNDAMPED_TOLERANCE"]

#: phi^T C phi counts as zero below this share of ||C|| |phi|^2 (round-off of the product)
UNDAMPED_TOLERANCE = 1e-12


def undamped_modes(system, params=None, omega=1.0):
    """Natural frequencies (rad/s, ascending) of the modes of the linearisation at rest that
    have no modal damping, shape (k,); empty when every mode is damped (or the model has a
    zero or negative stiffness there, which this check does not judge)."""
    import scipy.linalg

    p = system._p(params)
    n = system.layout.n_dof
    zeros = np.zeros(n)
    _, K, C = system.time.force_and_tangents(zeros, zeros, 0.0, float(omega), p)
    M = np.atleast_2d(np.asarray(system.time.mass(p), dtype=float)).reshape(n, n)
    K = np.asarray(K, dtype=float).reshape(n, n)
    C = np.asarray(C, dtype=float).reshape(n, n)
    try:
        w2, phi = scipy.linalg.eigh(0.5 * (K + K.T), 0.5 * (M + M.T))
    except (np.linalg.LinAlgError, ValueError):  # fallback: a singular mass matrix is judged elsewhere (no modes here)
        return np.zeros(0)
    size = np.linalg.norm(C, 2)
    out = []
    for j in range(n):
        v = phi[:, j]
        if w2[j] > 0 and v @ C @ v <= UNDAMPED_TOLERANCE * size * (v @ v):
            out.append(math.sqrt(w2[j]))
    return np.array(out)


def undamped_note(system, omega_range=None):
    """One line naming the undamped modes of ``system`` (logged as a warning), or None."""
    omega = 1.0 if omega_range is None else float(omega_range[0])
    w = undamped_modes(system, omega=omega)
    if w.size == 0:
        return None
    listed = ", ".join(f"{x:.6g} rad/s ({x / (2 * math.pi):.4g} Hz)" for x in w)
    where = ""
    if omega_range is not None:
        lo, hi = omega_range
        inside = [x for x in w if lo <= x <= hi]
        where = (f"; {len(inside)} of them in the range {lo:g}..{hi:g} rad/s" if inside else
                 f"; none in the range {lo:g}..{hi:g} rad/s, but sub- and superharmonic resonances can reach them")
    text = (f"undamped mode{'s' if w.size > 1 else ''} at {listed} in the linearisation at rest (zero modal "
            f"damping){where}: a resonance there is bounded only by nonlinear damping, if any; add damping to "
            f"{'these modes' if w.size > 1 else 'this mode'}")
    logging.getLogger(__name__).warning("qvsym: warning: %s", text)
    return text
