"""Responses of a Newmark run that are true to its motion: from the harmonics of the forcing
when the motion has the declared period, else from the stored time series, else refused.

A :class:`~qvsym.time.newmark.Simulation` keeps the DFT of the steady state at the harmonics
k w / v only: for a motion of v forcing periods that is its whole spectrum (up to
``max_harmonic``), but a period-2 motion of a v = 1 run, or a quasi-periodic one, has content
between those lines, which the harmonics drop (the quarter vehicle at w = 15.5 rad/s,
period 2: RMS of x 0.0148 from the harmonics against 0.0223 from the time history).

Whether the motion has the declared period is read from the Poincare samples q(k T), k after
the transient: they repeat with lag v to :data:`PERIODIC_TOLERANCE` of their size. When
they do not, the response comes from the stored steady-state time series: the output is
evaluated at every stored sample (the generated ``output_values``), and its DFT over the
whole record of P forcing periods is written as a :class:`~qvsym.hb.response.Response` with
``subharmonic`` = P (harmonic k of theta = w t / P is the DFT bin at k w / P), so ``rms()``
is the RMS of the samples (Parseval; the Nyquist bin is left out) and a frequency weighting
is applied at every bin of the record's spectrum. Without a stored history the response is
refused with the fix (``record="steady"``).
"""

from __future__ import annotations

import numpy as np

from qvsym.errors import InputError

__all__ = ["PERIODIC_TOLERANCE", "periodic_trajectories", "series_response", "simulation_output"]

#: Poincare samples that repeat with lag v to this share of their size are a period-v motion
PERIODIC_TOLERANCE = 1e-3
#: the last Poincare samples compared (lag v)
_LAST = 17


def periodic_trajectories(sim):
    """(B,) bool: trajectory b repeats with the declared period v T (v = ``sim.subharmonic``)
    over its last Poincare samples; False for a diverged one or too few samples to tell."""
    v = int(sim.subharmonic)
    pc = np.asarray(sim.poincare, dtype=float)[:, -max(_LAST, 2 * v + 1):]   # (2n, K, B)
    if pc.shape[1] <= v:
        return np.zeros(sim.batch, dtype=bool)
    scale = np.max(np.abs(pc), axis=(0, 1))
    spread = np.max(np.abs(pc[:, v:] - pc[:, :-v]), axis=(0, 1))
    with np.errstate(invalid="ignore"):
        ok = spread <= PERIODIC_TOLERANCE * np.maximum(scale, 1e-300)
    return ok & np.isfinite(spread) & ~np.asarray(sim.diverged, dtype=bool)


def simulation_output(sim, name):
    """The :class:`~qvsym.hb.response.Response` of output, input or coordinate ``name`` of
    every trajectory of ``sim`` (module docstring): from the harmonics when every trajectory
    has the declared period, else from the time series; InputError when neither applies."""
    from qvsym.hb.response import simulation_response

    periodic = periodic_trajectories(sim) | np.asarray(sim.diverged, dtype=bool)
    if np.all(periodic):
        return simulation_response(sim, name)
    if sim.t.shape[0] > 0:
        return series_response(sim, name)
    bad = np.flatnonzero(~periodic)
    listed = ", ".join(f"{b} (w = {sim.omega[b]:.6g} rad/s)" for b in bad[:3]) + (" ..." if bad.size > 3 else "")
    raise InputError(f"trajectory {listed} does not repeat with the period {sim.subharmonic} T of its harmonics "
                     "(its Poincare samples do not repeat): the harmonics k w miss the rest of the motion; run "
                     "simulate with record='steady' for statistics from the time series (or subharmonic=v for a "
                     "period-v motion)")


def series_response(sim, name):
    """:func:`simulation_output` from the stored steady-state time series of every trajectory
    (``record`` "all" or "steady"): a Response with ``subharmonic`` = the record's P periods."""
    from qvsym.codegen.loader import time_domain
    from qvsym.hb.response import Response

    model = sim.model
    S, B = int(sim.steps_per_period), sim.batch
    t = np.asarray(sim.t, dtype=float)
    T = 2 * np.pi / np.asarray(sim.omega, dtype=float)
    if t.shape[0] < 2:
        raise InputError("no time series was stored; run simulate with record='steady' or 'all'")
    decimate = int(round((t[1, 0] - t[0, 0]) / (T[0] / S)))
    first = int(np.argmax(t[:, 0] >= sim.transient * T[0] - 0.25 * T[0] / S))
    periods = int(sim.periods) - int(sim.transient)
    if S % decimate or periods < 1:
        raise InputError(f"the stored history (every {decimate}-th of {S} steps per period) does not cover whole "
                         "forcing periods; use a decimate that divides steps_per_period")
    L = periods * S // decimate
    idx = first + np.arange(L)
    q, qd, tt = sim.q[:, idx, :], sim.qd[:, idx, :], t[idx, :]
    p = np.asarray(sim.params, dtype=float)
    w = np.asarray(sim.omega, dtype=float)
    tm = time_domain(model)
    outputs, inputs = tuple(getattr(tm, "OUTPUTS", ())), tuple(getattr(tm, "INPUTS", ()))
    if name in outputs:
        kind, x = "output", tm.output_values(q, qd, tt, w[None, :], p[:, None, :])[outputs.index(name)]
    elif name in inputs:
        kind, x = "input", tm.input_values(tt, w[None, :], p[:, None, :])[inputs.index(name)]
    elif name in model.coordinates:
        kind, x = "coordinate", q[model.dof_index(name)]
    else:
        known = list(outputs) + list(inputs) + list(model.coordinates)
        raise InputError(f"unknown output {name!r}; the model {model.name!r} has {', '.join(known)}")
    x = np.broadcast_to(np.asarray(x, dtype=float), (L, B))
    X = np.fft.rfft(x, axis=0)                                  # bins k w / P, k = 0..L/2
    H = (L - 1) // 2
    k = np.arange(1, H + 1)[:, None]
    theta0 = w[None, :] * tt[0][None, :] / periods              # theta = w t / P at the first sample
    A = 2.0 / L * X[1:H + 1] * np.exp(-1j * k * theta0)
    coef = np.empty((2 * H + 1, B))
    coef[0] = X[0].real / L
    coef[1::2], coef[2::2] = A.real, -A.imag
    return Response(name, kind, model.unit_of(name), w, coef, H, periods)
