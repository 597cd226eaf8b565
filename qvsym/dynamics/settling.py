"""Settling a trajectory onto its attractor, and checking that the attractor does not depend
on the integrator's step.

:func:`settle` integrates from a start in windows of Poincare samples (RK4 at S steps per
forcing period) until one of three things happens:

- the window sits on a stable periodic orbit (:func:`qvsym.dynamics.cycles.settled_cycle`:
  Newton-confirmed, minimal period, stable, samples settled or converging): ``"periodic"``;
- no periodic orbit is near the samples and two successive windows of at least 256 periods
  agree (the largest relative change of a component's minimum, maximum or mean is below
  ``drift_tol``): the motion is non-periodic and stationary, ``"non-periodic"``;
- the budget ``max_transient`` is spent: ``"non-periodic"`` with reason ``"budget"``.

Settling is thus judged by the samples, not by a fixed transient; the windows grow from
``window`` periods by doubling (up to 1024) while the trajectory is still moving.

Where the transient is strongly nonlinear and several attractors coexist, the integrator's
error can move a trajectory into another basin: RK4 at 128 steps per period then lands on a
different orbit than the exact flow. :func:`identify` therefore settles the same start at S
and 2S (and 4S, 8S, ... up to ``max_steps_per_period`` while they disagree) and takes the
attractor of the finest pair that agrees; every step's attractor is kept as evidence. When
no pair agrees, the start lies where the basins mix on a finer scale than any step resolves
(the transient amplifies perturbations by 1e7 and more); then 8 starts within 1e-8 of it are
settled at the finest step and the attractor most of them reach is the label, with the
counts as evidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.cycles import settled_cycle, window_drift
from qvsym.dynamics.shooting import RK4Map

__all__ = ["Settled", "Identification", "settle", "identify", "same_attractor", "start_sensitivity"]

#: largest window of the settling loop, forcing periods
MAX_WINDOW = 1024
#: shortest window whose agreement with the next one counts as stationary: a slow drift (a
#: trajectory spiralling out of an unstable orbit onto a torus) grows with the window, the
#: sampling noise of a chaotic attractor's extent shrinks
STATIONARY_WINDOW = 256


@dataclass(frozen=True)
class Settled:
    """Where :func:`settle` stopped.

    Attributes
    ----------
    kind : str
        "periodic", "non-periodic" or "unbounded".
    reason : str
        "settled" / "converging" (periodic), "stationary" or "budget" (non-periodic),
        "diverged".
    steps_per_period : int
    state : ndarray (d,)
        State at the end (forcing phase 0), NaN if unbounded.
    done : int
        Forcing periods integrated from the start.
    cycle : CycleTest or None
        The last cycle test (the accepted one for periodic motion).
    window : ndarray (d, K)
        Poincare samples of the last window.
    history : list of dict
        Per window: periods done, drift to the previous window, cycle status.
    """

    kind: str
    reason: str
    steps_per_period: int
    state: np.ndarray
    done: int
    cycle: object
    window: np.ndarray
    history: list = field(default_factory=list)

    @property
    def orbit(self):
        """The accepted periodic orbit (None unless periodic)."""
        return self.cycle.orbit if self.kind == "periodic" else None

    def describe(self) -> str:
        """One phrase: "period-2 at x = (0.1859, -0.309)", "non-periodic (stationary)", ..."""
        if self.kind == "periodic":
            pt = ", ".join(f"{v:.6g}" for v in self.orbit.point)
            return f"period-{self.orbit.period} at ({pt}), {self.reason}"
        if self.kind == "unbounded":
            return "unbounded"
        return f"non-periodic ({self.reason} after {self.done} periods)"


def _periods_run(pmap, y, done, periods):
    return pmap.run(y, periods, done * 2 * math.pi / pmap.omega, tangent=False)


def settle(model, omega, y0, steps_per_period, *, transient=200, max_transient=20000, max_period=16,
           gate=1e-3, rtol=1e-5, window=128, drift_tol=0.05, bound=None, backend="auto", start=0):
    """Integrate from y0 until the attractor is identified or the budget is spent.

    Parameters
    ----------
    model : Model
    omega : float
        Exciter frequency, rad/s.
    y0 : array (d,)
        Start [q, q'] at forcing phase 0 (time ``start`` T).
    steps_per_period : int
        RK4 steps per forcing period.
    transient : int
        Periods integrated before the first window is examined.
    max_transient : int
        Periods after which settling stops in any case (counted from ``start``).
    max_period, gate, rtol :
        Of :func:`qvsym.dynamics.cycles.settled_cycle`.
    window : int
        First window length, periods (doubles while the trajectory still moves).
    drift_tol : float
        Window-to-window change below which non-periodic motion counts as stationary.
    start : int
        Forcing periods already integrated before y0 (sets the time of the first step).

    Returns
    -------
    Settled
    """
    S = int(steps_per_period)
    pmap = RK4Map(model, omega, S, bound=bound, backend=backend)
    y = np.asarray(y0, dtype=float)
    d = y.size
    done, history, prev = 0, [], None

    def unbounded(k):
        return Settled("unbounded", "diverged", S, np.full(d, np.nan), done + k, None, np.zeros((d, 0)),
                       history + [{"periods": done + k, "status": "diverged"}])

    if transient > 0:
        run = _periods_run(pmap, y, start, transient)
        if run.diverged[0]:
            return unbounded(int(run.diverged_period[0]) + 1)
        y, done = run.final[:, 0], int(transient)
    W = int(window)
    while True:
        run = _periods_run(pmap, y, start + done, W)
        if run.diverged[0]:
            return unbounded(int(run.diverged_period[0]) + 1)
        P = run.poincare[:, :, 0]
        y, done = run.final[:, 0], done + W
        test = settled_cycle(P, pmap, max_period=max_period, gate=gate, rtol=rtol)
        drift = window_drift(prev, P[:, -prev.shape[1]:]) if prev is not None else math.inf
        history.append({"periods": done, "drift": drift, "status": test.status,
                        "best_return": float(np.min(test.distances))})
        if test.accepted:
            return Settled("periodic", test.status, S, y, done, test, P, history)
        if prev is not None and drift <= drift_tol and prev.shape[1] >= STATIONARY_WINDOW and test.status == "none":
            return Settled("non-periodic", "stationary", S, y, done, test, P, history)
        if done >= max_transient:
            return Settled("non-periodic", "budget", S, y, done, test, P, history)
        prev = P
        W = int(min(2 * W, MAX_WINDOW, max(max_transient - done, 1)))


def same_attractor(a, b, tol=1e-3):
    """Do two settled runs (of the same start at two steps) describe the same attractor?

    Periodic: the same minimal period and b's orbit point within ``tol`` (relative) of a's
    cycle. Otherwise the same kind (non-periodic or unbounded).
    """
    if a.kind != b.kind:
        return False
    if a.kind != "periodic":
        return True
    oa, ob = a.orbit, b.orbit
    if oa.period != ob.period:
        return False
    return oa.distance(ob.point, a.cycle.scale) <= tol


@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify`: ``runs`` maps steps per period to its :class:`Settled`;
    ``pair`` the two step counts whose attractors agreed (or the last two tried, or one);
    ``agreed``; ``notes``."""

    runs: dict
    pair: tuple
    agreed: bool
    notes: list = field(default_factory=list)
    sensitivity: dict | None = None
    chosen: object = None

    @property
    def fine(self):
        """The run the label is taken from (the finest of the pair, or the majority attractor of
        the perturbed starts when no pair agreed)."""
        return self.chosen if self.chosen is not None else self.runs[self.pair[-1]]

    @property
    def coarse(self):
        return self.runs[self.pair[0]]

    def by_step(self):
        """Evidence: steps per period -> {"text", "kind", "period", "point", "periods"} of the attractor reached."""
        out = {}
        for S, r in sorted(self.runs.items()):
            orbit = r.orbit
            out[int(S)] = {"text": r.describe(), "kind": r.kind, "period": None if orbit is None else orbit.period,
                           "point": None if orbit is None else orbit.point.tolist(), "periods": int(r.done)}
        return out


def identify(model, omega, y0, steps_per_period, *, step_check=True, max_steps_per_period=1024, tol=1e-3,
             **settle_options):
    """Settle y0 at S, 2S, 4S, ... until two successive step counts reach the same attractor.

    With ``step_check=False`` only S is run. Returns an :class:`Identification`; when no pair
    agrees up to ``max_steps_per_period`` the finest run is used and a note says so.
    """
    S = int(steps_per_period)
    runs = {S: settle(model, omega, y0, S, **settle_options)}
    if not step_check:
        return Identification(runs, (S,), True)
    notes = []
    while 2 * S <= int(max_steps_per_period):
        runs[2 * S] = settle(model, omega, y0, 2 * S, **settle_options)
        if same_attractor(runs[S], runs[2 * S], tol):
            if len(runs) > 2:
                notes.append("the attractor reached from this start changed with the step (" +
                             "; ".join(f"S = {k}: {v.describe()}" for k, v in sorted(runs.items())) +
                             f"); labelled with S = {S} and {2 * S}, which agree")
            return Identification(runs, (S, 2 * S), True, notes)
        S *= 2
    if len(runs) == 1:
        return Identification(runs, (S,), True, notes)
    sens, example = start_sensitivity(model, omega, y0, S, **settle_options)
    majority = next(iter(sens))
    notes.append("the attractor reached from this start changes with every step tried (" +
                 "; ".join(f"S = {k}: {v.describe()}" for k, v in sorted(runs.items())) +
                 "): the start lies where basins mix finer than the integrator resolves. Of "
                 f"{sum(sens.values())} starts within {SENSITIVITY_PERTURBATION:g} of it (S = {S}) " +
                 ", ".join(f"{v} reach {k}" for k, v in sens.items()) + f"; labelled {majority}, the majority")
    return Identification(runs, (S // 2, S), False, notes, sens, example[majority])


#: relative size of the perturbed starts of :func:`start_sensitivity`
SENSITIVITY_PERTURBATION = 1e-8


def start_sensitivity(model, omega, y0, steps_per_period, count=8, perturbation=SENSITIVITY_PERTURBATION,
                      seed=0, **settle_options):
    """How many of ``count`` starts within ``perturbation`` (relative) of y0 reach each attractor
    (settled at ``steps_per_period``): ({"period-2": 5, "period-1": 3, ...} most frequent first,
    {label: the first Settled run that reached it})."""
    y0 = np.asarray(y0, dtype=float)
    rng = np.random.default_rng(seed)
    size = np.maximum(np.abs(y0), 1e-3 * max(float(np.max(np.abs(y0))), 1.0))
    found, example = {}, {}
    for _ in range(int(count)):
        start = y0 + perturbation * size * rng.standard_normal(y0.size)
        r = settle(model, omega, start, steps_per_period, **settle_options)
        key = f"period-{r.orbit.period}" if r.kind == "periodic" else r.kind
        found[key] = found.get(key, 0) + 1
        example.setdefault(key, r)
    return dict(sorted(found.items(), key=lambda kv: -kv[1])), example
