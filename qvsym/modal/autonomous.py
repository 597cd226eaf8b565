"""The free system of a model: its excitation, and for backbones its damping, switched off.

Modes are properties of the free system ``M q'' + f(q, q') = 0``; backbones of the
conservative one ``M q'' + f(q, 0) = 0``. The generated modules take the parameter values
at run time, so both are reached by setting parameters to zero, never by regenerating
code. Which parameters to zero is read from the generated derivative ``df/dp`` at a few
probe states (no SymPy):

- an **excitation parameter** enters f only through a term that depends on time and not
  on the state (``me`` in ``me w^2 cos(w t)``, a road amplitude in ``kt (zu - Y cos w t)``);
- a **damping parameter** enters f only through terms that vanish at zero velocity (``c1``
  in ``c1 x'``, ``c2`` in ``c2 x'^2``), once the excitation is off.

After zeroing, the result is checked at the probe states: the free system must not depend
on time, the conservative one not on the velocities. A model whose excitation or damping
has no parameter of its own is refused with a message that says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvsym.errors import InputError

__all__ = ["FreeParameters", "free_parameters", "PROBE_STATES"]

#: number of random probe states (fixed seed: the classification is reproducible)
PROBE_STATES = 6
#: a derivative counts as zero below this fraction of the largest force at the probe states
_ZERO = 1e-12


@dataclass(frozen=True)
class FreeParameters:
    """Parameter values of the free (or conservative) system of a model.

    Attributes
    ----------
    params : ndarray, shape (P,)
        Parameter vector, in the model's order, with the switched-off entries at zero.
    forcing : tuple of str
        Names of the excitation parameters set to zero.
    damping : tuple of str
        Names of the damping parameters set to zero (empty unless ``conservative``).
    conservative : bool
        True when the damping was switched off too.
    """

    params: np.ndarray
    forcing: tuple
    damping: tuple
    conservative: bool

    @property
    def switched_off(self) -> tuple:
        """All parameter names set to zero."""
        return self.forcing + self.damping


def _probes(time, omega):
    rng = np.random.default_rng(20261215)
    n, B = int(time.N_DOF), PROBE_STATES
    q = rng.uniform(-0.3, 0.3, (n, B))
    qd = rng.uniform(-0.3, 0.3, (n, B))
    t = rng.uniform(0.0, 2 * np.pi / omega, B)
    t2 = t + rng.uniform(0.1, 0.9, B) * 2 * np.pi / omega
    return q, qd, t, t2


def _batch(p, B):
    return np.repeat(np.asarray(p, dtype=float)[:, None], B, axis=1)


def _time_dependence(time, p, probes):
    """Largest change of the force between the probe times (inf when the force is not finite)."""
    q, qd, t, t2, w = probes
    B = q.shape[1]
    with np.errstate(all="ignore"):
        f1 = np.asarray(time.force(q, qd, t, w, _batch(p, B)))
        f2 = np.asarray(time.force(q, qd, t2, w, _batch(p, B)))
    if not (np.all(np.isfinite(f1)) and np.all(np.isfinite(f2))):
        return np.inf
    return float(np.max(np.abs(f1 - f2)))


def _switch_off_forcing(time, p, candidates, probes, tol):
    """Zero the excitation candidates one at a time until the force no longer depends on time.

    A candidate whose zero makes the force non-finite (a speed in a road delay ``L/V``) is
    kept, as is every candidate not needed once the force is time-independent (so a half car's
    road amplitude ``Y`` is switched off and its speed ``V`` is not). Returns the parameters and
    the indices switched off, or (p, None) when the force stays time-dependent.
    """
    p = np.array(p, dtype=float)
    off = []
    if _time_dependence(time, p, probes) <= tol:
        return p, off
    for j in candidates:
        trial = p.copy()
        trial[j] = 0.0
        change = _time_dependence(time, trial, probes)
        if np.isfinite(change):
            p = trial
            off.append(j)
            if change <= tol:
                return p, off
    return p, None


def free_parameters(time, params, names, *, conservative=False, model_name="the model", omega=1.7):
    """Switch off the excitation (and with ``conservative`` the damping) of a model.

    Parameters
    ----------
    time : module
        The model's generated time-domain module (``force``, ``force_params``).
    params : array_like, shape (P,)
        Parameter values in the order ``names``.
    names : sequence of str
        The parameter names.
    conservative : bool
        Also switch off the damping (for backbone curves).
    model_name : str
        For messages.
    omega : float
        Exciter frequency (rad/s) at which the probe states are taken; any positive value.

    Returns
    -------
    FreeParameters

    Raises
    ------
    InputError
        The model keeps a time-dependent force (or, with ``conservative``, a velocity-dependent
        one) after the parameters found are set to zero.
    """
    p = np.array(params, dtype=float)
    q, qd, t, t2 = _probes(time, omega)
    B = q.shape[1]
    zero = np.zeros_like(q)
    w = np.full(B, float(omega))
    scale = max(float(np.max(np.abs(time.force(q, qd, t, w, _batch(p, B))))), 1e-300)
    fp = np.asarray(time.force_params(q, qd, t, w, _batch(p, B)))          # (n, P, B)
    fp0 = np.asarray(time.force_params(zero, zero, t, w, _batch(p, B)))
    fp0_late = np.asarray(time.force_params(zero, zero, t2, w, _batch(p, B)))
    tol = _ZERO * scale
    candidates = [j for j in range(len(names))
                  if np.max(np.abs(fp[:, j] - fp0[:, j])) <= tol and np.max(np.abs(fp0[:, j] - fp0_late[:, j])) > tol]
    p, forcing = _switch_off_forcing(time, p, candidates, (q, qd, t, t2, w), tol)
    if forcing is None:
        off = ", ".join(names[j] for j in candidates) or "none found"
        raise InputError(f"{model_name} keeps a time-dependent force with its excitation parameters set to zero "
                         f"({off}): modes need the free system; give the excitation amplitude a parameter of its own")
    damping = []
    if conservative:
        fp = np.asarray(time.force_params(q, qd, t, w, _batch(p, B)))
        fp_still = np.asarray(time.force_params(q, zero, t, w, _batch(p, B)))
        damping = [j for j in range(len(names)) if j not in forcing
                   and np.max(np.abs(fp_still[:, j])) <= tol and np.max(np.abs(fp[:, j])) > tol]
        p[damping] = 0.0
        moving = np.asarray(time.force(q, qd, t, w, _batch(p, B)))
        still = np.asarray(time.force(q, zero, t, w, _batch(p, B)))
        if np.max(np.abs(moving - still)) > tol:
            off = ", ".join(names[j] for j in damping) or "none found"
            raise InputError(f"{model_name} keeps a velocity-dependent force with its damping parameters set to zero "
                             f"({off}): a backbone needs the conservative system; give every damping term a "
                             "coefficient parameter of its own")
    return FreeParameters(p, tuple(names[j] for j in forcing), tuple(names[j] for j in damping), bool(conservative))
