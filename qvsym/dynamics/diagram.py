"""Bifurcation diagrams: stroboscopic Poincare points against a swept parameter.

The swept parameter is the exciter frequency ``"omega"`` (rad/s) or any model parameter
(c1, c2, me, ...; then omega is fixed). For each value the batched Newmark integrator
(:func:`qvsym.time.newmark.integrate`) runs ``transient`` forcing periods, then ``samples``
Poincare samples are kept. Each value's samples are judged by the same rules as
:func:`qvsym.classify` (:func:`steady_period`): a period only for a stable orbit of the
Newmark map, confirmed by Newton shooting and of minimal period, that the samples have reached
or are converging to (:func:`qvsym.dynamics.cycles.settled_cycle`); non-periodic motion counts
as settled when the two halves of the samples agree (their extent and mean within 10 % of the
attractor size). While a value is not settled its transient is extended (``extend`` more
times at most); it is flagged ``settled = False`` if it still is not.

Sweeps run ``"forward"`` (increasing values), ``"backward"`` or ``"both"`` (the two run side
by side in one batch). With ``carry=True`` (default) each value starts from the final state of
the previous one, so that coexisting attractors and hysteresis show; with ``carry=False`` every
value starts from the same initial condition and the whole sweep is one batch.

:data:`qvsym.studies.examples.CHAOS_EXAMPLE` documents a parameter set of quarter-vehicle
whose diagram in omega shows a route to chaos (see its comment for the evidence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.cycles import GATE, settled_cycle, window_drift
from qvsym.dynamics.shooting import NewmarkMap
from qvsym.errors import InputError
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields

__all__ = ["BifurcationDiagram", "bifurcation_diagram", "steady_period", "value_map"]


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
        The value's motion was judged steady (:func:`steady_period`).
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

    def to_xarray(self):
        """The diagram as an ``xarray.Dataset`` (:mod:`qvsym.dynamics.diagram_labelled`); needs ``qvsym[xarray]``."""
        from qvsym.dynamics.diagram_labelled import diagram_dataset

        return diagram_dataset(self)

    def save(self, path):
        """Write :meth:`to_xarray` to ``path``: ``.nc`` netCDF or ``.zarr`` Zarr. Returns the path."""
        from qvsym.labelled import save_dataset

        return save_dataset(self.to_xarray(), path)

    def plot(self, ax=None, dof=0, velocity=False, scale=None, unit=None):
        """Draw q_dof (or q'_dof) at the Poincare section against the parameter.

        Forward and backward sweeps get two colours; ``scale`` divides the parameter axis (e.g.
        w_n for w / w_n). Returns the matplotlib Axes.
        """
        from qvsym.plotting.dynamics import plot_bifurcation_diagram

        return plot_bifurcation_diagram(self, ax=ax, dof=dof, velocity=velocity, scale=scale, unit=unit)


def steady_period(points, pmap, *, max_period=16, gate=GATE, rtol=1e-5, box_tol=0.1):
    """The decision a diagram takes for one value: (settled, period, CycleTest).

    ``period`` is the minimal period of a Newton-confirmed stable orbit of ``pmap`` that the
    samples ``points`` (d, K) sit on or converge to (:func:`qvsym.dynamics.cycles.settled_cycle`),
    0 for non-periodic motion and -1 for samples that are not finite; ``settled`` is True for
    such an orbit, and for non-periodic samples whose two halves agree within ``box_tol`` of
    the attractor size (and that are near no periodic orbit still being approached).
    """
    P = np.asarray(points, dtype=float)
    if not np.all(np.isfinite(P)):
        return False, -1, None
    test = settled_cycle(P, pmap, max_period=max_period, longest=min(int(max_period), P.shape[1] // 2),
                         gate=gate, rtol=rtol)
    if test.accepted:
        return True, test.period, test
    half = P.shape[1] // 2
    steady = test.status == "none" and window_drift(P[:, :half], P[:, half:2 * half]) <= box_tol
    return bool(steady), 0, test


def value_map(model, param, value, omega, steps_per_period, bound=None, backend="auto"):
    """The Newmark stroboscopic map of ``model`` at one diagram value (``param`` = ``value``)."""
    if param == "omega":
        return NewmarkMap(model, float(value), steps_per_period, bound=bound, backend=backend)
    return NewmarkMap(model.with_params(**{param: float(value)}), float(omega), steps_per_period, bound=bound,
                      backend=backend)


def _sweep_values(values):
    v = np.asarray(values, dtype=float).ravel()
    if v.size == 0 or not np.all(np.isfinite(v)):
        raise InputError("bifurcation values must be a non-empty list of finite numbers")
    return v


def _checked(model, param, values, direction, omega, samples, transient):
    """Validated (param, omega, sorted values, samples, transient)."""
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
    if int(samples) < 4:
        raise InputError("samples must be at least 4 (two blocks of two)")
    if int(transient) < 1:
        raise InputError("transient must be at least one period")
    return param, omega, v, int(samples), int(transient)


class _Sweep:
    """The Newmark runs and per-value decisions of one diagram."""

    def __init__(self, model, param, omega, transient, samples, extend, rtol, gate, max_period, kw):
        self.model, self.param, self.omega = model, param, omega
        self.transient, self.samples, self.extend = transient, samples, int(extend)
        self.rtol, self.gate, self.max_period, self.kw = rtol, gate, max_period, kw

    def run(self, vals, q, qd, periods, first_transient):
        from qvsym.time.newmark import integrate

        om = vals if self.param == "omega" else np.full(vals.shape, self.omega)
        params = None if self.param == "omega" else {self.param: vals}
        return integrate(self.model, om, x0=q, v0=qd, params=params, periods=periods, transient=first_transient,
                         **self.kw)

    def decide(self, value, P):
        pmap = value_map(self.model, self.param, value, self.omega, self.kw["steps_per_period"],
                         self.kw.get("bound"), self.kw.get("backend", "auto"))
        ok, period, _ = steady_period(P, pmap, max_period=self.max_period, gate=self.gate, rtol=self.rtol)
        return ok, period

    def settle(self, vals, q, qd, tr):
        """Run, then extend the values that are not steady; (points (2n, samples, B), period,
        settled, diverged, final q, final q')."""
        samples = self.samples
        sim = self.run(vals, q, qd, tr + samples - 1, tr - 1)
        P = sim.poincare[:, 1:, :] if sim.poincare.shape[1] > samples else sim.poincare
        P = np.array(P[:, -samples:, :])
        fq, fqd, div = np.array(sim.final_q), np.array(sim.final_qd), np.array(sim.diverged)
        B = vals.size
        agree, per = np.zeros(B, dtype=bool), np.zeros(B, dtype=int)
        for it in range(self.extend + 1):
            todo = []
            for b in range(B):
                if div[b]:
                    per[b], agree[b] = -1, False
                    continue
                agree[b], per[b] = self.decide(vals[b], P[:, :, b])
                if not agree[b]:
                    todo.append(b)
            if not todo or it == self.extend:
                break
            idx = np.array(todo)
            more = self.run(vals[idx], fq[:, idx], fqd[:, idx], self.transient + samples - 1, self.transient - 1)
            P[:, :, idx] = more.poincare[:, -samples:, :]
            fq[:, idx], fqd[:, idx] = more.final_q, more.final_qd
            div[idx] = more.diverged
        return P, per, agree, div, fq, fqd


def _initial(value, n, B):
    a = np.zeros((n, B)) if value is None else np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full((n, B), float(a))
    elif a.ndim == 1:
        a = np.repeat(a.reshape(n, 1), B, axis=1)
    return np.array(np.broadcast_to(a, (n, B)), dtype=float)


def _carried(sweep, lanes, x0, v0, n, progress):
    """Each value from the previous one's final state; returns (points, period, settled, diverged) (L, M, ...)."""
    L, M = len(lanes), lanes[0][1].size
    points = np.full((L, M, 2 * n, sweep.samples), np.nan)
    period, settled, diverged = np.zeros((L, M), dtype=int), np.zeros((L, M), dtype=bool), np.zeros((L, M), dtype=bool)
    q = np.concatenate([_initial(x0, n, 1)] * L, axis=1)
    qd = np.concatenate([_initial(v0, n, 1)] * L, axis=1)
    for i in range(M):
        vals = np.array([lane[1][i] for lane in lanes])
        tr = 2 * sweep.transient if i == 0 else sweep.transient
        P, per, agree, div, fq, fqd = sweep.settle(vals, q, qd, tr)
        points[:, i] = np.moveaxis(P, 2, 0)
        period[:, i], settled[:, i], diverged[:, i] = per, agree, div
        restart = div | ~np.all(np.isfinite(fq), axis=0)  # a diverged lane restarts from the initial state
        q = np.where(restart, _initial(x0, n, L), fq)
        qd = np.where(restart, _initial(v0, n, L), fqd)
        if progress:
            progress(i + 1, M)
    return points, period, settled, diverged


def bifurcation_diagram(model, param, values, *, direction="forward", omega=None, carry=True,
                        x0=None, v0=None, transient=200, samples=64, steps_per_period=128,
                        extend=3, rtol=1e-5, max_period=16, bound=None, backend="auto",
                        progress=None, gate=GATE):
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
        Poincare samples kept per value.
    steps_per_period : int
        Newmark steps per forcing period.
    extend : int
        Extra transients (of ``transient`` periods) allowed while a value is not steady.
    rtol, gate, max_period : float, float, int
        Of :func:`steady_period` (distance to the orbit that counts as settled, candidate
        gate, largest period), relative to the attractor size.
    bound : float, optional
        Divergence bound on |q| (default 1e6).
    progress : callable, optional
        Called with (done, total) after each value of a carried sweep.

    Returns
    -------
    BifurcationDiagram
    """
    from qvsym.model.catalog import load_model

    model = load_model(model)
    param, omega, v, samples, transient = _checked(model, param, values, direction, omega, samples, transient)
    n = model.n_dof
    lanes = [(name, vals) for name, vals in (("forward", v), ("backward", v[::-1]))
             if direction in (name, "both")]
    L, M = len(lanes), v.size
    kw = dict(steps_per_period=int(steps_per_period), bound=bound, backend=backend)
    sweep = _Sweep(model, param, omega, transient, samples, extend, rtol, gate, max_period, kw)
    if carry:
        points, period, settled, diverged = _carried(sweep, lanes, x0, v0, n, progress)
    else:
        vals = np.concatenate([lane[1] for lane in lanes])
        P, per, agree, div, _, _ = sweep.settle(vals, _initial(x0, n, vals.size), _initial(v0, n, vals.size),
                                                transient)
        points = np.moveaxis(P, 2, 0).reshape(L, M, 2 * n, samples)
        period, settled, diverged = per.reshape(L, M), agree.reshape(L, M), div.reshape(L, M)
    return BifurcationDiagram(
        model=model, parameter=param, values=np.concatenate([lane[1] for lane in lanes]),
        poincare=[points[lane, i].T for lane in range(L) for i in range(M)], direction=direction,
        sweep=np.concatenate([np.full(M, lane[0]) for lane in lanes]), period=period.ravel(),
        settled=settled.ravel(), diverged=diverged.ravel(), omega=omega,
        extra={"transient": transient, "samples": samples, "steps_per_period": int(steps_per_period),
               "carry": bool(carry)},
    )
