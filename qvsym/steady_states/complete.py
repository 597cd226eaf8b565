"""Complete response curves: every branch in a frequency range, isolas included.

Continuation from the low-frequency end finds the main curve and nothing detached from it.
:func:`complete_frc` traces the main curve, then computes every solution (:func:`solutions`)
on a frequency sample, seeds a continuation from each one that no traced branch passes
through, and refines the sample (midpoints) until a round finds no new solution. A branch
traced from a seed that comes back to the seed is a closed loop; inside the range and not
meeting the main curve it is an isola.

``frc(..., complete=True)`` is the front door ``qvsym.frc``: it calls :func:`complete_frc`
and otherwise :func:`qvsym.hb.frc.frc` unchanged (the harmonic-balance floor cannot import
this package, which sits above it).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields, replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError
from qvsym.hb import frc as hb_frc
from qvsym.hb.curve import Curve
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, PARTIAL, StatusMixin
from qvsym.steady_states.states import frequency_start_for, solutions, solutions_at

__all__ = ["complete_frc", "complete_parameter", "CompleteResponse", "Branch", "frc", "continue_parameter"]

#: a sample solution within this (relative to the amplitude) of a traced branch is on it
ON_BRANCH = 1e-6


@dataclass(frozen=True, repr=False)
class Branch(Curve):
    """A :class:`~qvsym.hb.curve.Curve` of a complete response, with what kind of branch it is.

    Attributes
    ----------
    closed : bool
        The branch came back to its seed: a closed loop.
    isola : bool
        A closed loop inside the range that does not meet the main curve.
    """

    closed: bool = False
    isola: bool = False


@dataclass(frozen=True, eq=False)
class CompleteResponse(StatusMixin):
    """Every branch found in a frequency range.

    Attributes
    ----------
    branches : list of Branch
        The main curve first, then one branch per seed no earlier branch passed through.
    samples : ndarray
        The frequencies (rad/s) where every solution was computed, in the order computed.
    counts : ndarray of int
        Solutions found at each of ``samples``.
    rounds : int
        Sampling rounds (the last found no solution off the traced branches, unless
        ``status`` says otherwise).
    status, message
        COMPLETE, or PARTIAL when a round limit stopped the refinement, a sample was not
        proven complete or a branch failed (``message`` says which).
    """

    branches: list
    samples: np.ndarray = field(repr=False)
    counts: np.ndarray = field(repr=False)
    rounds: int
    status: int = COMPLETE
    message: str = "complete"

    @property
    def main(self) -> Branch:
        return self.branches[0]

    @property
    def isolas(self) -> list:
        return [b for b in self.branches if b.isola]

    def plot(self, ax=None, dof=None, harmonic=1):
        """Every branch, stable solid, unstable dashed, isolas in red
        (:func:`qvsym.plotting.steady_states.plot_complete`). Returns the Axes."""
        from qvsym.plotting.steady_states import plot_complete

        return plot_complete(self, ax=ax, dof=dof, harmonic=harmonic)

    def table(self, dof=None):
        """One row per branch: kind, frequency range (rad/s), amplitude range of harmonic 1,
        whether a stable part exists."""
        rows = []
        for i, b in enumerate(self.branches):
            a = b.amplitudes(dof)[:, 1]
            kind = "main" if i == 0 else ("isola" if b.isola else ("closed" if b.closed else "branch"))
            var = "omega" if b.parameter is None else b.parameter
            rows.append({"branch": i, "kind": kind, f"{var}_min": float(np.min(b.values)),
                         f"{var}_max": float(np.max(b.values)), "amplitude_min": float(np.min(a)),
                         "amplitude_max": float(np.max(a)), "stable_part": bool(np.any(b.stable)),
                         "points": len(b)})
        return rows


def _as_branch(curve, closed=False, isola=False):
    return Branch(**{f.name: getattr(curve, f.name) for f in fields(Curve)}, closed=closed, isola=isola)


def _cut(curve, stop):
    """The first ``stop`` points of ``curve``."""
    keep = {"omega": curve.omega[:stop], "values": curve.values[:stop], "Q": curve.Q[:, :stop],
            "stable": curve.stable[:stop], "multipliers": curve.multipliers[:stop],
            "bifurcations": [b for b in curve.bifurcations if b.index < stop],
            "peaks": [p for p in curve.peaks if p.index < stop]}
    return Curve(**{**{f.name: getattr(curve, f.name) for f in fields(Curve)}, **keep})


def _joined(down, up):
    """One curve from the part traced downwards (reversed) and the part traced upwards, with
    their bifurcations and peaks (indices renumbered)."""
    rev = slice(None, None, -1)
    shift = len(down) - 1
    keep = {"omega": np.concatenate([down.omega[rev], up.omega[1:]]),
            "values": np.concatenate([down.values[rev], up.values[1:]]),
            "Q": np.concatenate([down.Q[:, rev], up.Q[:, 1:]], axis=1),
            "stable": np.concatenate([down.stable[rev], up.stable[1:]]),
            "multipliers": np.concatenate([down.multipliers[rev], up.multipliers[1:]]),
            "bifurcations": [replace(b, index=shift - b.index) for b in down.bifurcations] +
                            [replace(b, index=shift + b.index) for b in up.bifurcations if b.index > 0],
            "peaks": [replace(p, index=shift - p.index) for p in down.peaks] +
                     [replace(p, index=shift + p.index) for p in up.peaks if p.index > 0],
            "status": _worse(down.status, up.status),
            "message": f"down: {down.message}; up: {up.message}"}
    return Curve(**{**{f.name: getattr(up, f.name) for f in fields(Curve)}, **keep})


def _worse(a, b):
    """The worse of two Curve statuses: FAILED over STOPPED over COMPLETE."""
    return FAILED if FAILED in (a, b) else max(a, b)


def _return_index(curve, scale, span):
    """The first point after the branch has left its start where it comes back to it, or None
    (``span``: the width of the range of the continuation variable)."""
    Q0 = curve.Q[:, 0]
    d = np.max(np.abs(curve.Q - Q0[:, None]), axis=0) / scale
    w = np.abs(np.asarray(curve.values) - curve.values[0]) / span
    gone = np.flatnonzero(d > 0.05)
    if gone.size == 0:
        return None
    back = np.flatnonzero((np.arange(len(d)) > gone[0]) & (d < 0.02) & (w < 1e-3))
    return int(back[0]) + 1 if back.size else None


def _on_branch(branch, q, value, scale):
    """True when ``branch`` crosses ``value`` of its continuation variable at the solution ``q``."""
    w = np.asarray(branch.values)
    for i in np.flatnonzero((w[:-1] - value) * (w[1:] - value) <= 0):
        if w[i] == w[i + 1]:
            continue
        f = (value - w[i]) / (w[i + 1] - w[i])
        guess = branch.Q[:, i] + f * (branch.Q[:, i + 1] - branch.Q[:, i])
        if np.max(np.abs(guess - q)) > 0.05 * scale:
            continue
        system = _system(branch)
        try:
            if branch.parameter is None:
                exact = hb_frc.solve_at(system, guess, value)
            else:
                # the system with the parameter set (solve_at's own params argument is not used:
                # it builds its fixed-parameter problem with the vector in the parameter-name slot)
                exact = hb_frc.solve_at(system.with_params(**{branch.parameter: value}), guess, branch.omega[0])
        except ConvergenceError:  # fallback: the interpolated guess is not in Newton's basin; the next crossing is tried
            continue
        if np.max(np.abs(exact - q)) <= ON_BRANCH * scale:
            return True
    return False


@functools.lru_cache(maxsize=8)
def _cached_system(model, harmonics, subharmonic, method):
    from qvsym.hb.system import harmonic_system

    return harmonic_system(model, harmonics, subharmonic, method)


def _system(curve):
    return _cached_system(curve.model, curve.harmonics, curve.subharmonic, curve.method)


def _trace_seed(sweep, q, w, scale, messages):
    """The branch through the seed (q, w): traced upwards; if it does not come back to the
    seed, downwards too and joined. Returns a Branch or None (both directions failed)."""
    parts = []
    for direction in (1.0, -1.0):
        try:
            curve = sweep.trace(q, w, direction)
        except ConvergenceError as err:
            messages.append(f"the branch from {sweep.name} = {w:.6g} failed going {'up' if direction > 0 else 'down'}: "
                            f"{err}")
            curve = err.partial
        if curve is None or len(curve) < 2:
            parts.append(None)
            continue
        back = _return_index(curve, scale, sweep.hi - sweep.lo)
        if back is not None and direction > 0:
            return _as_branch(_cut(curve, back), closed=True)
        parts.append(curve)
    up, down = parts
    if up is None and down is None:
        return None
    if up is None or down is None:
        return _as_branch(up if down is None else down)
    return _as_branch(_joined(down, up))


def _meets(branch, main, scale):
    """True when ``branch`` comes within 1e-3 scale of a point of ``main``."""
    for j in range(0, len(branch), max(1, len(branch) // 200)):
        if np.min(np.max(np.abs(main.Q - branch.Q[:, j:j + 1]), axis=0)) < 1e-3 * scale:
            return True
    return False


@dataclass(frozen=True)
class _Sweep:
    """What the sampling loop needs of one continuation variable: its name and range, every
    solution at each of a list of values (``solve``: a list of SteadyStates), the branch
    through a seed (``trace``)."""

    name: str
    lo: float
    hi: float
    solve: object
    trace: object


def _frequency_sweep(model, lo, hi, options, method, dof, starts, parameter_homotopy):
    # one total-degree solve at a complex frequency for the whole range, then a parameter
    # homotopy to every sample (None for a model without a polynomial closed form)
    start = frequency_start_for(model, (lo, hi)) if method == "closed-form" and parameter_homotopy else None

    def solve(points):
        return solutions_at(model, points, harmonics=options["harmonics"], method=method, dof=dof, starts=starts,
                            stability=False, start=start, parameter_homotopy=parameter_homotopy)

    def trace(q, w, direction):
        return hb_frc.frc(model, (lo, hi), start=(q, w), direction=direction, **options)

    return _Sweep("w", lo, hi, solve, trace)


def _parameter_sweep(model, name, lo, hi, omega, options, method, dof, starts):
    def solve(points):
        return [solutions(model, omega, harmonics=options["harmonics"], params={name: v}, method=method, dof=dof,
                          starts=starts, stability=False) for v in points]

    def trace(q, v, direction):
        return hb_frc.continue_parameter(model, name, (lo, hi), omega, start=(q, v), direction=direction, **options)

    return _Sweep(name, lo, hi, solve, trace)


# long: the sampling rounds, the seeding and the bookkeeping of what was skipped read best as one loop
def _complete(sweep, main, samples, max_rounds, progress):
    """Every branch over sweep.lo..sweep.hi: ``main`` first, then one per seed off the traced
    branches, on a sample refined by midpoints until a round finds no new solution."""
    lo, hi = sweep.lo, sweep.hi
    branches = [_as_branch(main)]
    scale = max(float(np.max(np.abs(main.Q))), 1e-300)
    messages, grid, counts, evaluated = [], np.zeros(0), [], []
    points = np.linspace(lo, hi, int(samples) + 2)[1:-1]
    unproven = 0
    rounds = 0
    for rounds in range(1, int(max_rounds) + 1):
        new_found = 0
        for w, states in zip(points, sweep.solve(points)):
            unproven += not states.evidence.proven
            counts.append(len(states))
            evaluated.append(w)
            for q in states.points:
                if any(_on_branch(b, q, w, scale) for b in branches):
                    continue
                new_found += 1
                branch = _trace_seed(sweep, q, w, scale, messages)
                if branch is None:
                    messages.append(f"no branch could be traced from the solution at {sweep.name} = {w:.6g}")
                    continue
                if branch.closed:
                    inside = np.min(branch.values) > lo and np.max(branch.values) < hi
                    branch = _as_branch(branch, closed=True, isola=inside and not _meets(branch, main, scale))
                branches.append(branch)
            if progress:
                print(f"complete: round {rounds}, {sweep.name} = {w:.4g}: {len(states)} solutions, "
                      f"{len(branches)} branches", flush=True)
        grid = np.sort(np.concatenate([grid, points]))
        if new_found == 0:
            break
        edges = np.concatenate([[lo], grid, [hi]])
        points = 0.5 * (edges[:-1] + edges[1:])
    else:
        messages.append(f"the refinement stopped at max_rounds = {max_rounds} with new solutions in the last round")
    if unproven:
        messages.append(f"{unproven} sample(s) not proven complete (see SteadyStates.evidence)")
    status = PARTIAL if messages else COMPLETE
    message = "; ".join(messages) if messages else (f"complete: {len(branches)} branch(es), no new solution at "
                                                    f"the last of {rounds} sampling round(s)")
    return CompleteResponse(branches, np.array(evaluated), np.array(counts, dtype=int), rounds, status, message)


def _check_sampling(samples):
    if isinstance(samples, bool) or int(samples) < 1:
        raise InputError(f"samples must be an integer of at least 1, got {samples!r}")


def complete_frc(model, omega=(0.2, 6.0), harmonics=5, *, samples=9, max_rounds=4, dof=0, starts=32,
                 progress=False, parameter_homotopy=True, **options) -> CompleteResponse:
    """Every branch of periodic solutions of ``model`` over ``omega`` = (lo, hi) rad/s.

    Parameters
    ----------
    model : Model or str
    omega : (float, float)
        Frequency range, rad/s.
    harmonics : int
    samples : int
        Frequencies of the first sampling round (the bounds excluded); each later round adds
        the midpoints.
    max_rounds : int
        Rounds at most; the refinement stops earlier at a round that finds no new solution.
    starts : int
        Multistart starts of each :func:`solutions` call.
    parameter_homotopy : bool
        One total-degree homotopy at a complex frequency for the whole range, and a parameter
        homotopy from it to every sample (default); False: a total-degree homotopy per sample.
    options
        Passed on to :func:`qvsym.hb.frc.frc` (``max_points``, ``method``, ``stability`` ...).

    Returns
    -------
    CompleteResponse
    """
    model = load_model(model)
    lo, hi = (float(v) for v in omega)
    if not (0 < lo < hi):
        raise InputError(f"omega range ({lo:g}, {hi:g}) must be increasing and positive (rad/s)")
    _check_sampling(samples)
    options = {"harmonics": harmonics, "dof": dof, **options}
    sweep = _frequency_sweep(model, lo, hi, options, options.get("method", "closed-form"), dof, starts,
                             parameter_homotopy)
    return _complete(sweep, hb_frc.frc(model, (lo, hi), **options), samples, max_rounds, progress)


def complete_parameter(model, name, values, omega, harmonics=5, *, samples=9, max_rounds=4, dof=0, starts=32,
                       progress=False, **options) -> CompleteResponse:
    """Every branch of periodic solutions of ``model`` at the fixed frequency ``omega`` (rad/s)
    over the parameter range ``values`` = (lo, hi) of ``name``: :func:`complete_frc` with the
    parameter as the continuation variable (every solution at sampled parameter values, a
    continuation seeded from each one off the traced branches). ``options`` go to
    :func:`qvsym.hb.frc.continue_parameter`.

    Returns
    -------
    CompleteResponse
        Its branches are parameter curves (``Curve.values`` holds the parameter).
    """
    model = load_model(model)
    if name not in model.parameter_names:
        raise InputError(f"unknown parameter {name!r}; the parameters of {model.name} are "
                         f"{', '.join(model.parameter_names)}")
    lo, hi = (float(v) for v in values)
    if not lo < hi:
        raise InputError(f"range of {name} ({lo:g}, {hi:g}) must be increasing")
    _check_sampling(samples)
    options = {"harmonics": harmonics, "dof": dof, **options}
    sweep = _parameter_sweep(model, name, lo, hi, omega, options, options.get("method", "closed-form"), dof, starts)
    main = hb_frc.continue_parameter(model, name, (lo, hi), omega, **options)
    return _complete(sweep, main, samples, max_rounds, progress)


@functools.wraps(hb_frc.frc)
def frc(*args, complete=False, **kwargs):
    if complete:
        return complete_frc(*args, **kwargs)
    return hb_frc.frc(*args, **kwargs)


frc.__doc__ = (hb_frc.frc.__doc__ or "") + """
    With ``complete=True`` (keyword): :func:`qvsym.steady_states.complete.complete_frc`, every
    branch in the range, isolas included (a :class:`CompleteResponse`; ``samples``,
    ``max_rounds`` and ``starts`` are its own keywords).
"""


@functools.wraps(hb_frc.continue_parameter)
def continue_parameter(*args, complete=False, **kwargs):
    if complete:
        return complete_parameter(*args, **kwargs)
    return hb_frc.continue_parameter(*args, **kwargs)


continue_parameter.__doc__ = (hb_frc.continue_parameter.__doc__ or "") + """
    With ``complete=True`` (keyword): :func:`qvsym.steady_states.complete.complete_parameter`,
    continuation seeded from every solution at the fixed frequency on a refined sample of the
    parameter range (a :class:`CompleteResponse`).
"""
