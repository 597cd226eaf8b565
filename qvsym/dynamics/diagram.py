"""Bifurcation diagrams: stroboscopic Poincare points against a swept parameter.

The swept parameter is the exciter frequency ``"omega"`` (rad/s) or any model parameter
(c1, c2, me, ...; then omega is fixed). For each value the batched Newmark integrator
(:func:`qvsym.newmark.integrate`) runs ``transient`` forcing periods, then ``samples``
Poincare samples are kept. Two consecutive blocks of those samples (halves) are compared: they
agree if both repeat with the same period (relative tolerance ``rtol``) or, for non-periodic
motion, if their bounding boxes agree within 10 % of the attractor size; if not, the
transient is extended (``extend`` more times at most) and the value is flagged ``settled =
False`` if the blocks still differ.

Sweeps run ``"forward"`` (increasing values), ``"backward"`` or ``"both"`` (the two run side
by side in one batch). With ``carry=True`` (default) each value starts from the final state of
the previous one, so that coexisting attractors and hysteresis show; with ``carry=False`` every
value starts from the same initial condition and the whole sweep is one batch.

:data:`CHAOS_EXAMPLE` documents a parameter set of quarter-vehicle whose diagram in omega
shows a route to chaos (see its comment for the evidence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.poincare import attractor_scale, detect_period
from qvsym.errors import InputError
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields

__all__ = ["BifurcationDiagram", "bifurcation_diagram", "blocks_agree"]


@dataclass(frozen=True)
class BifurcationDiagram(StatusMixin):
    """Poincare points against a swept parameter.

    Attributes
    ----------
    model : Model
    parameter : str
        "omega" or the name of the swept model parameter.
    values : ndarray (M,)
        Parameter value of each point, in sweep order (forward values then backward ones for
        ``direction="both"``).
    poincare : list of M arrays (K, 2n)
        Poincare samples [q, q'] at t = k T after the transient, per value.
    direction : str
        "forward", "backward" or "both".
    sweep : ndarray (M,) of str
        "forward" or "backward" for each point.
    period : ndarray (M,) int
        Detected period (0: none up to ``max_period``, -1: diverged).
    settled : ndarray (M,) bool
        Two consecutive blocks of Poincare points agreed.
    diverged : ndarray (M,) bool
    omega : float or None
        Fixed exciter frequency (rad/s) when the parameter is not omega.
    status, message, success :
        As in :mod:`qvsym.results`: PARTIAL when some values diverged.
    """

    model: object
    parameter: str
    values: np.ndarray
    poincare: list
    direction: str
    sweep: np.ndarray
    period: np.ndarray
    settled: np.ndarray
    diverged: np.ndarray
    omega: float | None = None
    extra: dict = field(default_factory=dict)

    @property
    def status(self) -> int:
        return PARTIAL if np.any(self.diverged) else COMPLETE

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.diverged))
        return f"{count} of {len(self.diverged)} values diverged" if count else "complete"

    @property
    def coordinates(self) -> tuple:
        """The model's coordinate names."""
        return tuple(self.model.coordinates)

    def to_json(self):
        """The documented ``bifurcation --json`` fields: values, poincare (list of sample lists per value), direction."""
        return {
            "model": self.model.name,
            **status_fields(self),
            "parameter": self.parameter,
            "omega": self.omega,
            "values": [float(v) for v in self.values],
            "poincare": [[[float(v) if np.isfinite(v) else None for v in row] for row in np.asarray(p)]
                         for p in self.poincare],
            "direction": self.direction,
            "sweep": [str(s) for s in self.sweep],
            "period": [int(p) for p in self.period],
            "settled": [bool(s) for s in self.settled],
            "diverged": [bool(d) for d in self.diverged],
            "coordinates": list(self.coordinates),
        }

    def plot(self, ax=None, dof=0, velocity=False, scale=None, unit=None):
        """Draw q_dof (or q'_dof) at the Poincare section against the parameter.

        Forward and backward sweeps get two colours; ``scale`` divides the parameter axis (e.g.
        w_n for w / w_n). Returns the matplotlib Axes.
        """
        from qvsym.plotting.dynamics import plot_bifurcation_diagram

        return plot_bifurcation_diagram(self, ax=ax, dof=dof, velocity=velocity, scale=scale, unit=unit)


def blocks_agree(first, second, rtol=1e-4, max_period=16, box_tol=0.1):
    """Do two consecutive blocks of Poincare points (d, K) describe the same steady motion?

    True if both repeat with the same period (relative tolerance ``rtol``) and the second
    repeats the first, or if neither is periodic and their bounding boxes agree within
    ``box_tol`` of the attractor size. Returns (agree, period or 0).
    """
    first, second = np.asarray(first, dtype=float), np.asarray(second, dtype=float)
    if not (np.all(np.isfinite(first)) and np.all(np.isfinite(second))):
        return False, -1
    mp = max(1, min(int(max_period), first.shape[1] // 2, second.shape[1] // 2))
    both = np.concatenate([first, second], axis=1)
    scale = attractor_scale(both)
    a = detect_period(first, mp, rtol, scale)
    b = detect_period(second, mp, rtol, scale)
    if a.period is not None or b.period is not None:
        if a.period == b.period:
            whole = detect_period(both, mp, rtol, scale)
            return whole.period == a.period, a.period
        return False, b.period or 0
    size = np.ptp(both, axis=1)
    size = np.where(size > 0, size, scale)
    lo = np.abs(first.min(axis=1) - second.min(axis=1)) / size
    hi = np.abs(first.max(axis=1) - second.max(axis=1)) / size
    return bool(np.all(lo <= box_tol) and np.all(hi <= box_tol)), 0


def _sweep_values(values):
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0 or not np.all(np.isfinite(v)):
        raise InputError("bifurcation values must be a non-empty list of finite numbers")
    return v


# long: split with the classifier rework, which gives diagrams the same settling and period decisions
def bifurcation_diagram(model, param, values, direction="forward", omega=None, carry=True,
                        x0=None, v0=None, transient=200, samples=64, steps_per_period=128,
                        extend=3, rtol=1e-4, max_period=16, bound=None, backend="auto",
                        progress=None):
    """Bifurcation diagram of ``model`` in ``param`` over ``values``.

    Parameters
    ----------
    model : Model or preset name
    param : str
        "omega" (exciter frequency, rad/s) or a model parameter name.
    values : array (M,)
        Values of the parameter; sorted increasing for the forward sweep.
    direction : "forward" | "backward" | "both"
    omega : float
        Fixed exciter frequency (rad/s) when ``param`` is a model parameter.
    carry : bool
        Start each value from the previous final state (hysteresis shows) instead of (x0, v0).
    x0, v0 : None, float or array (n,)
        Initial state of the first value (and of every value when not ``carry``).
    transient : int
        Forcing periods discarded per value (the first carried value gets twice as many).
    samples : int
        Poincare samples kept per value (two blocks of samples / 2 are compared).
    steps_per_period : int
        Newmark steps per forcing period.
    extend : int
        Extra transients (of ``transient`` periods) allowed while the blocks disagree.
    rtol, max_period : float, int
        Tolerance (relative to the attractor size) and largest period of the block comparison.
    bound : float, optional
        Divergence bound on |q| (default 1e6).
    progress : callable, optional
        Called with (done, total) after each value of a carried sweep.

    Returns
    -------
    BifurcationDiagram
    """
    from qvsym.model.catalog import load_model
    from qvsym.time.newmark import integrate

    model = load_model(model)
    names = model.parameter_names
    if param in ("omega", "w"):
        param = "omega"
    elif param not in names:
        raise InputError(f"unknown parameter {param!r}: use 'omega' or one of {', '.join(names)}")
    if param != "omega":
        if omega is None:
            raise InputError(f"sweeping {param} needs a fixed exciter frequency: give omega (rad/s)")
        omega = float(omega)
        if not math.isfinite(omega) or omega <= 0:
            raise InputError("omega must be a positive exciter frequency in rad/s")
    if direction not in ("forward", "backward", "both"):
        raise InputError(f"direction {direction!r}: use 'forward', 'backward' or 'both'")
    v = np.sort(_sweep_values(values))
    if param == "omega" and np.any(v <= 0):
        raise InputError("omega values must be positive (rad/s)")
    samples = int(samples)
    if samples < 4:
        raise InputError("samples must be at least 4 (two blocks of two)")
    transient = int(transient)
    if transient < 1:
        raise InputError("transient must be at least one period")
    n = model.n_dof
    lanes = []
    if direction in ("forward", "both"):
        lanes.append(("forward", v))
    if direction in ("backward", "both"):
        lanes.append(("backward", v[::-1]))
    L, M = len(lanes), v.size
    kw = dict(steps_per_period=int(steps_per_period), bound=bound, backend=backend)

    def run(vals, q, qd, periods, first_transient):
        om = vals if param == "omega" else np.full(vals.shape, omega)
        params = None if param == "omega" else {param: vals}
        return integrate(model, om, x0=q, v0=qd, params=params, periods=periods,
                         transient=first_transient, **kw)

    def state(value, B):
        a = np.zeros((n, B)) if value is None else np.asarray(value, dtype=float)
        if a.ndim == 0:
            a = np.full((n, B), float(a))
        elif a.ndim == 1:
            a = np.repeat(a.reshape(n, 1), B, axis=1)
        return np.array(np.broadcast_to(a, (n, B)), dtype=float)

    half = samples // 2
    out_points = np.full((L, M, 2 * n, samples), np.nan)
    out_period = np.zeros((L, M), dtype=int)
    out_settled = np.zeros((L, M), dtype=bool)
    out_div = np.zeros((L, M), dtype=bool)

    def settle(vals, q, qd, tr):
        """Run, then extend while the two blocks disagree; returns points (2n, samples, B)..."""
        B = vals.size
        sim = run(vals, q, qd, tr + samples - 1, tr - 1)
        P = sim.poincare[:, 1:, :] if sim.poincare.shape[1] > samples else sim.poincare
        P = np.array(P[:, -samples:, :])
        fq, fqd, div = np.array(sim.final_q), np.array(sim.final_qd), np.array(sim.diverged)
        agree = np.zeros(B, dtype=bool)
        per = np.zeros(B, dtype=int)
        for it in range(int(extend) + 1):
            todo = []
            for b in range(B):
                if div[b]:
                    per[b], agree[b] = -1, False
                    continue
                ok, p = blocks_agree(P[:, :half, b], P[:, half:, b], rtol, max_period)
                agree[b], per[b] = ok, p
                if not ok:
                    todo.append(b)
            if not todo or it == int(extend):
                break
            idx = np.array(todo)
            more = run(vals[idx], fq[:, idx], fqd[:, idx], transient + samples - 1, transient - 1)
            Pm = more.poincare[:, -samples:, :]
            P[:, :, idx] = Pm
            fq[:, idx], fqd[:, idx] = more.final_q, more.final_qd
            div[idx] = more.diverged
        return P, per, agree, div, fq, fqd

    if carry:
        q = np.concatenate([state(x0, 1)] * L, axis=1)
        qd = np.concatenate([state(v0, 1)] * L, axis=1)
        for i in range(M):
            vals = np.array([lane[1][i] for lane in lanes])
            tr = 2 * transient if i == 0 else transient
            P, per, agree, div, fq, fqd = settle(vals, q, qd, tr)
            out_points[:, i] = np.moveaxis(P, 2, 0)
            out_period[:, i], out_settled[:, i], out_div[:, i] = per, agree, div
            # a diverged lane restarts from the initial state
            restart = div | ~np.all(np.isfinite(fq), axis=0)
            q = np.where(restart, state(x0, L), fq)
            qd = np.where(restart, state(v0, L), fqd)
            if progress:
                progress(i + 1, M)
    else:
        vals = np.concatenate([lane[1] for lane in lanes])
        P, per, agree, div, _, _ = settle(vals, state(x0, vals.size), state(v0, vals.size), transient)
        out_points = np.moveaxis(P, 2, 0).reshape(L, M, 2 * n, samples)
        out_period = per.reshape(L, M)
        out_settled = agree.reshape(L, M)
        out_div = div.reshape(L, M)

    values_out = np.concatenate([lane[1] for lane in lanes])
    sweep = np.concatenate([np.full(M, lane[0]) for lane in lanes])
    points = [out_points[l, i].T for l in range(L) for i in range(M)]
    return BifurcationDiagram(
        model=model, parameter=param, values=values_out, poincare=points, direction=direction,
        sweep=sweep, period=out_period.ravel(), settled=out_settled.ravel(), diverged=out_div.ravel(),
        omega=omega,
        extra={"transient": transient, "samples": samples, "steps_per_period": int(steps_per_period),
               "carry": bool(carry)},
    )


