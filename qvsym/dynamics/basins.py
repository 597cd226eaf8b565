"""Basins of attraction: which coexisting attractor each initial condition of a grid reaches.

A grid of initial displacements and velocities of one coordinate (the others start from
``base``) is integrated in one batched Newmark run (:func:`qvsym.time.newmark.integrate`). After
the transient, the trajectories are sorted onto periodic attractors by the rules of
:func:`qvsym.classify` (:func:`qvsym.dynamics.cycles.settled_cycle`): a trajectory whose
return distances propose a candidate period is examined by Newton shooting on the Newmark
map, and the stable orbit of minimal period found becomes an attractor; every other
trajectory whose samples have reached that orbit or are converging to it (within ``gate`` of
its size, not moving away) belongs to it. Trajectories on no confirmed periodic attractor
form one "non-periodic" class (chaotic, quasi-periodic or not yet settled), diverged ones
another. The map is drawn with one colour per attractor.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.dynamics.cycles import GATE, return_distances, settled_cycle
from qvsym.dynamics.shooting import NewmarkMap
from qvsym.errors import InputError
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields

__all__ = ["Attractor", "BasinMap", "basins_of_attraction", "DIVERGED", "NON_PERIODIC"]

DIVERGED = -1
NON_PERIODIC = -2


@dataclass(frozen=True)
class Attractor:
    """One periodic attractor: ``period`` (forcing periods), ``points`` (2n, period) Poincare
    points, ``count`` initial conditions reaching it, ``max_abs`` max |q_dof| over its points."""

    label: int
    period: int
    points: np.ndarray
    count: int
    max_abs: float


@dataclass(frozen=True)
class BasinMap(StatusMixin):
    """Basin map: ``labels`` (Nv, Nx) int, the attractor index per initial condition
    (``DIVERGED`` = -1, ``NON_PERIODIC`` = -2), on the grid ``x0`` (Nx,) m by ``v0`` (Nv,) m/s
    of coordinate ``dof``; ``attractors`` (list of :class:`Attractor`); ``omega`` rad/s;
    ``model`` the Model; ``status``, ``message``, ``success`` as in :mod:`qvsym.results`
    (PARTIAL when some initial conditions diverged)."""

    model: object
    omega: float
    dof: int
    x0: np.ndarray
    v0: np.ndarray
    labels: np.ndarray
    attractors: list
    extra: dict = field(default_factory=dict)

    @property
    def status(self) -> int:
        return PARTIAL if np.any(self.labels == DIVERGED) else COMPLETE

    @property
    def message(self) -> str:
        count = int(np.count_nonzero(self.labels == DIVERGED))
        return f"{count} of {self.labels.size} initial conditions diverged" if count else "complete"

    @property
    def coordinates(self) -> tuple:
        """The model's coordinate names."""
        return tuple(self.model.coordinates)

    def fractions(self):
        """Share of the grid per label (dict label -> fraction)."""
        lab, cnt = np.unique(self.labels, return_counts=True)
        return {int(k): float(c) / self.labels.size for k, c in zip(lab, cnt)}

    def to_json(self):
        return {
            "model": self.model.name, "omega": self.omega, "dof": self.dof, **status_fields(self),
            "x0": self.x0.tolist(), "v0": self.v0.tolist(), "labels": self.labels.tolist(),
            "attractors": [{"label": a.label, "period": a.period, "points": a.points.T.tolist(),
                            "count": a.count, "max_abs": a.max_abs} for a in self.attractors],
        }

    def plot(self, ax=None):
        """Colour map of the basins with the attractors' Poincare points on top."""
        from qvsym.plotting.dynamics import plot_basins

        return plot_basins(self, ax=ax)


def _members(orbit, P, idx, scale, gate, rtol):
    """Trajectories idx (of P (2n, K, B)) that have reached or converge to ``orbit``."""
    K = P.shape[1]
    out = []
    for b in idx:
        dist = orbit.distance(P[:, :, b], scale)
        if dist[-1] <= rtol or (dist[-1] <= gate and np.max(dist[K // 2:]) <= np.max(dist[:K // 2]) * (1 + 1e-6)):
            out.append(b)
    return np.array(out, dtype=int)


def _attractors(P, finite, pmap, max_period, gate, rtol, dof):
    """Label (B,) and the list of confirmed periodic attractors of the samples P (2n, K, B)."""
    B = P.shape[2]
    labels = np.full(B, NON_PERIODIC, dtype=int)
    labels[~finite] = DIVERGED
    proposing = np.array([b for b in np.nonzero(finite)[0]
                          if np.min(return_distances(P[:, :, b], max_period)) <= gate], dtype=int)
    attractors, tried = [], 0
    while proposing.size and tried < 4 * max_period:
        b = proposing[0]
        tried += 1
        test = settled_cycle(P[:, :, b], pmap, max_period=max_period, gate=gate, rtol=rtol)
        if not test.accepted:
            proposing = proposing[1:]
            continue
        orbit = test.orbit
        member = _members(orbit, P, proposing, test.scale, gate, rtol)
        member = member if b in member else np.append(member, b)
        k = len(attractors)
        labels[member] = k
        attractors.append(Attractor(label=k, period=int(orbit.period), points=orbit.cycle.copy(),
                                    count=int(member.size), max_abs=float(np.max(np.abs(orbit.cycle[dof])))))
        proposing = np.setdiff1d(proposing, member, assume_unique=True)
    return labels, attractors


def basins_of_attraction(model, omega, x_range, v_range, grid=(100, 100), dof=0, base=None,
                         params=None, transient=150, samples=32, steps_per_period=128, max_period=8,
                         rtol=1e-5, bound=None, backend="auto", gate=GATE):
    """Basins of attraction over a grid of initial conditions of coordinate ``dof``.

    Parameters
    ----------
    model : Model or preset name
    omega : float
        Exciter frequency, rad/s.
    x_range, v_range : (lo, hi)
        Initial displacement (m) and velocity (m/s) ranges of coordinate ``dof``.
    grid : (Nx, Nv)
        Grid points along x and v.
    base : array (2n,), optional
        State [q, q'] of the other coordinates (default rest).
    params : dict, optional
        Parameter overrides.
    transient, samples, steps_per_period : int
        Newmark periods discarded, Poincare samples kept, steps per period.
    max_period, rtol, gate : int, float, float
        The period decision of :func:`qvsym.dynamics.cycles.settled_cycle` (largest period,
        settled distance and candidate gate, relative to the attractor size).

    Returns
    -------
    BasinMap
    """
    from qvsym.model.catalog import load_model
    from qvsym.time.newmark import integrate

    model = load_model(model)
    if params:
        model = model.with_params(**params)
    n = model.n_dof
    if not 0 <= int(dof) < n:
        raise InputError(f"dof {dof}: the model has {n} coordinates")
    dof = int(dof)
    Nx, Nv = (int(g) for g in grid)
    if Nx < 1 or Nv < 1:
        raise InputError("grid sizes must be positive")
    (xl, xh), (vl, vh) = x_range, v_range
    xs, vs = np.linspace(float(xl), float(xh), Nx), np.linspace(float(vl), float(vh), Nv)
    X, V = np.meshgrid(xs, vs)  # (Nv, Nx)
    B = X.size
    y0 = np.zeros(2 * n) if base is None else np.asarray(base, dtype=float)
    q0 = np.repeat(y0[:n, None], B, axis=1)
    v0 = np.repeat(y0[n:, None], B, axis=1)
    q0[dof], v0[dof] = X.ravel(), V.ravel()
    samples = max(2 * int(max_period), int(samples))
    sim = integrate(model, float(omega), x0=q0, v0=v0, params=None,
                    periods=int(transient) + samples - 1, transient=int(transient) - 1,
                    steps_per_period=int(steps_per_period), bound=bound, backend=backend)
    P = sim.poincare[:, -samples:, :]  # (2n, K, B)
    finite = np.all(np.isfinite(P), axis=(0, 1)) & ~np.asarray(sim.diverged)
    pmap = NewmarkMap(model, float(omega), int(steps_per_period), bound=bound, backend=backend)
    labels, attractors = _attractors(P, finite, pmap, int(max_period), float(gate), float(rtol), dof)
    order = sorted(range(len(attractors)), key=lambda i: -attractors[i].count)
    remap = {old: new for new, old in enumerate(order)}
    labels = np.array([remap.get(int(lab), int(lab)) for lab in labels])
    attractors = [Attractor(label=remap[a.label], period=a.period, points=a.points, count=a.count,
                            max_abs=a.max_abs) for a in (attractors[i] for i in order)]
    return BasinMap(model=model, omega=float(omega), dof=dof, x0=xs, v0=vs,
                    labels=labels.reshape(Nv, Nx), attractors=attractors,
                    extra={"transient": int(transient), "samples": samples,
                           "steps_per_period": int(steps_per_period)})
