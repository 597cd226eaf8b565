"""Two-parameter bifurcation loci: where the jumps, the period doubling and the torus live.

``loci(model, omega=(lo, hi), param={"me": (lo, hi)}, kinds=("fold", "period-doubling"))``
traces the curves of fold (jump), period-doubling and Neimark-Sacker points of the periodic
response in the plane of two parameters, a and b: the exciter frequency w and a model
parameter, or two model parameters at a fixed w. Each locus is the solution curve of an
augmented system (:mod:`qvsym.locus.augmented`) with exact derivatives, continued by
pseudo-arclength with the continuation core (:func:`qvsym.hb.branch.correct`,
:func:`qvsym.hb.branch.tangent`) inside the box of the two parameter ranges. A locus stops
exactly on the edge of the box, or closes on itself.

Starting points are the bifurcations located on single curves along a (frequency responses,
or parameter curves at fixed w): curves given by the caller, or traced up and down the range
of a at a few values of b. A start that lies on a locus already traced is skipped.

Special points located on the loci (Brent's method on the arclength of a step, each trial
point corrected onto the locus):

============================= ======================================== ==================
kind                          test function (sign change)              on loci of kind
============================= ======================================== ==================
cusp                          w^T B(v, v), normal-form coefficient      fold
fold-flip                     det of the odd block (v = 2) / det J_Q    fold / period-doubling
fold-neimark-sacker           det J_Q                                   neimark-sacker
1:2, 1:3, 1:4 resonance       kappa v / w - 1/2, 1/3, 1/4               neimark-sacker
extremum                      the b component of the tangent            all
end                           the locus leaves the box (on its edge)    all
============================= ======================================== ==================

An extremum is where a locus turns in b: the tip of a region, such as the smallest exciter
amplitude with period doubling.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field

import numpy as np

from qvsym.codegen.loader import load_second_order
from qvsym.errors import ConvergenceError, InputError
from qvsym.locus.augmented import (
    LOCUS_KINDS,
    OMEGA,
    FoldProblem,
    LocusParameters,
    NeimarkSackerProblem,
    PeriodDoubling,
    PeriodDoublingProblem,
)
from qvsym.hb.branch import ContinuationSettings, correct
from qvsym.locus.regions import regions
from qvsym.locus.starts import starts_from, trace_start_curves
from qvsym.locus.tracer import LOCUS_SETTINGS, Box, locate_special_points, locus_point, locus_scale, trace_locus
from qvsym.hb.curve import max_abs
from qvsym.hb.system import harmonic_system
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, PARTIAL, STOPPED, StatusMixin, status_fields

__all__ = ["loci", "LociResult", "Locus", "SpecialPoint", "point_on_locus", "LOCUS_SETTINGS"]

log = logging.getLogger(__name__)



@dataclass(frozen=True, eq=False)
class SpecialPoint:
    """A located special point of a locus (codimension 2, an extremum in b, or an end point).

    Attributes
    ----------
    kind : str
        ``"cusp"``, ``"fold-flip"``, ``"fold-neimark-sacker"``, ``"1:2 resonance"`` (1:3, 1:4),
        ``"extremum"`` or ``"end"``.
    a, b : float
        Values of the two parameters (units of each: rad/s for omega).
    locus : int
        Index of the locus in :attr:`LociResult.loci`.
    index : int
        The point lies between locus points ``index`` and ``index + 1``.
    amplitude : float
        max |q(t)| of the reported DOF there.
    Q : ndarray, shape (N,)
    note : str
        What else is known (the edge of the box of an end point, kappa of a resonance).
    """

    kind: str
    a: float
    b: float
    locus: int
    index: int
    amplitude: float
    Q: np.ndarray = field(repr=False)
    note: str = ""

    def as_dict(self, names):
        return {"type": self.kind, names[0]: float(self.a), names[1]: float(self.b), "locus": int(self.locus),
                "index": int(self.index), "amplitude": float(self.amplitude), "note": self.note}


@dataclass(frozen=True, eq=False)
class Locus(StatusMixin):
    """One continued locus of bifurcation points.

    Attributes
    ----------
    kind : str
        ``"fold"``, ``"period-doubling"`` or ``"neimark-sacker"``.
    parameters : (str, str)
        Names of a and b (``"omega"`` or model parameters).
    a, b : ndarray, shape (M,)
        The two parameters along the locus.
    Q : ndarray, shape (N, M)
        Harmonic coefficients of the bifurcating orbit at each point.
    amplitude : ndarray, shape (M,)
        max |q(t)| of the reported DOF.
    kappa : ndarray, shape (M,) or None
        Neimark-Sacker loci: the imaginary part of the critical Floquet exponent (rad/s).
    closed : bool
        The locus is a closed curve (its last point is its first).
    inside : (float, float) or None
        A point (a, b) of the region the locus bounds: three periodic solutions (fold),
        the period-1 orbit unstable through a multiplier below -1 (period doubling) or through
        a complex pair (Neimark-Sacker); taken from the curve the locus started on.
    status, message :
        COMPLETE (ends on the box or closed), STOPPED (``max_points``) or FAILED (the
        continuation could not proceed; the locus holds what was traced).
    truncation : ndarray, shape (M,), or None
        The estimate of the harmonics above H relative to the response at each point
        (:func:`qvsym.hb.aft.truncation_ratio`).
    valid : ndarray of bool, shape (M,), or None
        Points where H is enough (``truncation`` at most
        :data:`~qvsym.hb.frc.TRUNCATION_WARNING`) and, when given, max |q| of every
        coordinate is within ``max_amplitude``. A region bounded by a locus with invalid
        points is left out of the chart (:func:`qvsym.locus.regions.regions`).
    """

    kind: str
    parameters: tuple
    a: np.ndarray
    b: np.ndarray
    Q: np.ndarray = field(repr=False)
    amplitude: np.ndarray = field(repr=False)
    kappa: np.ndarray | None = field(default=None, repr=False)
    closed: bool = False
    inside: tuple | None = None
    status: int = COMPLETE
    message: str = "complete"
    truncation: np.ndarray | None = field(default=None, repr=False)
    valid: np.ndarray | None = field(default=None, repr=False)

    def __len__(self):
        return int(np.size(self.a))

    def values(self, name):
        """The values of parameter ``name`` along the locus, shape (M,)."""
        if name not in self.parameters:
            raise InputError(f"this locus is in {self.parameters}, not in {name!r}")
        return self.a if name == self.parameters[0] else self.b

    def to_json(self):
        a, b = self.parameters
        return {"kind": self.kind, "parameters": list(self.parameters), a: self.a.tolist(), b: self.b.tolist(),
                "max_abs": self.amplitude.tolist(), "kappa": None if self.kappa is None else self.kappa.tolist(),
                "closed": bool(self.closed), "inside": None if self.inside is None else list(self.inside),
                "truncation": None if self.truncation is None else self.truncation.tolist(),
                "valid": None if self.valid is None else self.valid.tolist(),
                "points": len(self), **status_fields(self)}


@dataclass(frozen=True, eq=False)
class LociResult(StatusMixin):
    """The loci of a model in the plane of two parameters, with their special points.

    Attributes
    ----------
    model : Model
        The model with the fixed values of the other parameters.
    harmonics : int
    parameters : (str, str)
        a and b.
    ranges : ((float, float), (float, float))
        The box of the continuation.
    omega : float or None
        The fixed exciter frequency (rad/s) when neither parameter is omega.
    kinds : tuple of str
    loci : list of Locus
    points : list of SpecialPoint
    starts : list of Curve
        The single curves the loci started from.
    dof : int
        The DOF of the reported amplitudes.
    status, message :
        COMPLETE; STOPPED when a locus reached ``max_points``; PARTIAL when some loci failed
        (what they traced is kept); FAILED when every locus failed.
    """

    model: object
    harmonics: int
    parameters: tuple
    ranges: tuple
    omega: float | None
    kinds: tuple
    loci: list
    points: list
    starts: list = field(default_factory=list, repr=False)
    dof: int = 0
    status: int = COMPLETE
    message: str = "complete"

    def of_kind(self, kind):
        """The loci of one kind (``"fold"``, ``"period-doubling"``, ``"neimark-sacker"``)."""
        return [c for c in self.loci if c.kind == _kind(kind)]

    def points_of_kind(self, kind):
        return [p for p in self.points if p.kind == kind]

    def regions(self):
        """The regions the loci bound: list of (kind, polygon (K, 2) in the two parameters);
        see :mod:`qvsym.locus.regions`."""
        return regions(self.loci, self.ranges)

    def to_json(self):
        """Everything as JSON data: parameters, ranges, each locus and every special point."""
        a, b = self.parameters
        return {"model": self.model.name, "params": dict(self.model.params), "harmonics": self.harmonics,
                "parameters": [a, b], "ranges": {a: list(self.ranges[0]), b: list(self.ranges[1])},
                "omega": self.omega, "kinds": list(self.kinds),
                "dof": self.model.coordinates[self.dof], "loci": [c.to_json() for c in self.loci],
                "points": [p.as_dict(self.parameters) for p in self.points], **status_fields(self)}

    def to_xarray(self):
        """The loci as an ``xarray.Dataset`` (:mod:`qvsym.locus.loci_labelled`); needs ``qvsym[xarray]``."""
        from qvsym.locus.loci_labelled import loci_dataset

        return loci_dataset(self)

    def save(self, path):
        """Write :meth:`to_xarray` to ``path``: ``.nc`` netCDF or ``.zarr`` Zarr. Returns the path."""
        from qvsym.labelled import save_dataset

        return save_dataset(self.to_xarray(), path)

    def plot(self, ax=None, overlay=None, regions=True):
        """The stability chart: loci, special points and the regions they bound, with the
        parameters in the model's units; ``overlay`` a 2-D :class:`~qvsym.sweep.engine.SweepResult`
        over the same axes drawn underneath. Returns the matplotlib Axes."""
        from qvsym.plotting.loci import plot_loci

        return plot_loci(self, ax=ax, overlay=overlay, regions=regions)


def _kind(kind):
    kind = str(kind).lower()
    kind = LOCUS_KINDS.get(kind, kind)
    if kind not in LOCUS_KINDS.values():
        raise InputError(f"unknown kind of locus {kind!r}: use fold, pd (period-doubling) or ns (neimark-sacker)")
    return kind


def _on_traced(start, y, loci_points, box, problem):
    """The index of the locus already traced that the corrected start y = (Y, b) lies on, or None."""
    N = problem.system.size
    wa, wb = box.widths()
    for k, (kind, pts) in enumerate(loci_points):
        if kind != start.kind or len(pts) < 2:
            continue
        Y = np.array([np.concatenate([p.Q, [p.lam]]) for p in pts])
        for i in range(len(pts) - 1):
            b0, b1 = Y[i, -1], Y[i + 1, -1]
            if not (min(b0, b1) - 1e-12 * wb <= y[-1] <= max(b0, b1) + 1e-12 * wb):
                continue
            f = 0.0 if b1 == b0 else (y[-1] - b0) / (b1 - b0)
            guess = Y[i] + f * (Y[i + 1] - Y[i])
            qs = max(np.max(np.abs(y[:N])), 1e-300)
            if abs(guess[N] - y[N]) < 1e-3 * wa and np.max(np.abs(guess[:N] - y[:N])) < 1e-2 * qs:
                return k
    return None


def _problem_for(kind, space, second, doubling):
    if kind == "fold":
        return FoldProblem(space.system, space.names[1], space.omega, space=space, second=second)
    if kind == "period-doubling":
        return PeriodDoublingProblem(space.system, space.names[1], space.omega, space=space, second=second,
                                     doubling=doubling)
    return NeimarkSackerProblem(space.system, space.names[1], space.omega, space=space, second=second)


def _first_point(start, space, box, second, doubling, settings):
    """The start corrected onto its locus at fixed b (None when Newton fails there)."""
    parts = [start.Q, [start.a]] + ([[start.kappa]] if start.kind == "neimark-sacker" else [])
    Y = np.concatenate(parts)
    problem = _problem_for(start.kind, space, second, doubling).at(Y, start.b)
    y0 = np.concatenate([Y, [start.b]])
    out = correct(problem, y0, y0, None, 0.0, locus_scale(problem, y0, box),
                  ContinuationSettings(tol=settings.tol, max_newton=30), fixed_lam=start.b)
    if out is None:
        return None
    return locus_point(problem.renewed(problem.evaluate_all(out[0][:-1], start.b)[3]), out[0], box, None)


# ============================================================================ the front door
def _check_inputs(model, omega, param):
    """(a name, b name, range a, range b, fixed omega) from the user's omega and param."""
    if isinstance(param, str):
        raise InputError(f"param must be a mapping {{name: (lo, hi)}} or (name, lo, hi), got {param!r}")
    if isinstance(param, dict):
        items = list(param.items())
    elif len(param) == 3 and isinstance(param[0], str):
        items = [(param[0], (param[1], param[2]))]
    else:
        items = [(p[0], (p[1], p[2])) for p in param]
    rng = lambda r, what: _range(r, what)  # noqa: E731
    if np.ndim(omega) == 0 and omega is not None:
        w = float(omega)
        if not (math.isfinite(w) and w > 0):
            raise InputError(f"omega = {omega!r} must be a positive frequency (rad/s) or a range (lo, hi)")
        if len(items) != 2:
            raise InputError("at a fixed omega a locus needs two parameters: param={name_a: (lo, hi), name_b: (lo, hi)}")
        (na, ra), (nb, rb) = items
        return na, nb, rng(ra, na), rng(rb, nb), w
    if len(items) != 1:
        raise InputError("with an omega range give one parameter: param={name: (lo, hi)}")
    ra = rng(omega, "omega range")
    if ra[0] <= 0:
        raise InputError(f"omega range {ra} must be positive (rad/s)")
    return OMEGA, items[0][0], ra, rng(items[0][1], items[0][0]), None


def _range(r, what):
    try:
        lo, hi = (float(x) for x in r)
    except (TypeError, ValueError):
        raise InputError(f"the range of {what} must be a pair (lo, hi) of numbers, got {r!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        raise InputError(f"the range of {what} ({lo:g}, {hi:g}) must be finite with lo < hi")
    return lo, hi


def _default_values(model, name, rng):
    """b values of the automatic start curves: a quarter, half and three quarters of the range,
    and the model's own value when it is inside."""
    lo, hi = rng
    vals = [lo + f * (hi - lo) for f in (0.25, 0.5, 0.75)]
    own = model.params.get(name)
    if own is not None and lo < own < hi and all(abs(own - v) > 1e-6 * (hi - lo) for v in vals):
        vals.append(float(own))
    return sorted(vals)


def loci(model, omega, param, *, kinds=("fold",), harmonics=5, start=None, start_values=None, dof=0,
         max_points=2000, max_step=None, progress=False, max_amplitude=None):
    """Two-parameter loci of fold, period-doubling and Neimark-Sacker points.

    Parameters
    ----------
    model : Model or str
        A model or a preset name / .toml path; its values fix the other parameters.
    omega : (float, float) or float
        The range of the exciter frequency (rad/s), the first parameter a; or a fixed
        frequency, when ``param`` names two parameters.
    param : dict or (str, float, float)
        ``{name: (lo, hi)}``: the second parameter b and its range (SI units); at a fixed
        ``omega`` two entries, a then b.
    kinds : iterable of str
        ``"fold"``, ``"period-doubling"`` (``"pd"``) and/or ``"neimark-sacker"`` (``"ns"``).
    harmonics : int
        H. Period-doubling loci also use the v = 2 system with 2H harmonics.
    start : Curve or list of Curve, optional
        Curves along a (frequency responses, or parameter curves at fixed w) whose located
        bifurcations start the loci; by default they are traced up and down the range of a
        at the b values ``start_values`` (default: 1/4, 1/2 and 3/4 of the range of b, and
        the model's value of b when inside).
    dof : int or str
        DOF of the reported amplitudes.
    max_points : int
        Largest number of points per locus and direction.
    max_step : float, optional
        Largest step in scaled unknowns (default 0.02: 2 % of the box).
    progress : bool
        Progress bars on stderr.
    max_amplitude : float, optional
        Largest max |q| (any coordinate, its units) that counts: start curves stop there
        (as :func:`qvsym.frc`), locus points beyond it are marked invalid (``Locus.valid``)
        and the regions they bound are left out of the chart.

    Returns
    -------
    LociResult

    Raises
    ------
    InputError
        Bad ranges, unknown parameters or kinds, a model with non-polynomial terms.
    """
    model = load_model(model)
    a_name, b_name, ra, rb, w_fixed = _check_inputs(model, omega, param)
    kinds = tuple(dict.fromkeys(_kind(k) for k in ((kinds,) if isinstance(kinds, str) else kinds)))
    if isinstance(max_points, bool) or not isinstance(max_points, (int, np.integer)) or max_points < 2:
        raise InputError(f"max_points must be an integer of at least 2, got {max_points!r}")
    system = harmonic_system(model, harmonics, method="closed-form")
    dof = system.layout.dof(dof)
    space = LocusParameters(system, (a_name, b_name), w_fixed)
    box = Box(ra, rb)
    settings = ContinuationSettings(**{**LOCUS_SETTINGS.__dict__, **({"ds_max": float(max_step)} if max_step else {})})
    second = load_second_order(model, harmonics, 1)
    # the v = 2 system: period-doubling loci, and fold-flip points on the fold loci
    doubling = PeriodDoubling.of(system) if "period-doubling" in kinds else None
    if start is None:
        values = start_values if start_values is not None else _default_values(model, b_name, rb)
        stability = any(k != "fold" for k in kinds)
        curves, notes = trace_start_curves(space, box, [float(v) for v in values], stability, progress,
                                           max_amplitude)
    else:
        curves, notes = [start] if not isinstance(start, (list, tuple)) else list(start), []
        _check_start_curves(curves, model, a_name, b_name, w_fixed)
    starts = starts_from(curves, space, kinds, box)
    traced = _trace_all(starts, space, box, second, doubling, settings, max_points, dof, progress, notes)
    return _result(model, harmonics, space, box, kinds, traced, curves, dof, doubling, settings, notes,
                   max_amplitude)


def _check_start_curves(curves, model, a_name, b_name, w_fixed):
    from qvsym.hb.curve import Curve

    for c in curves:
        if not isinstance(c, Curve):
            raise InputError(f"start must be a Curve (or a list of them), got {type(c).__name__}")
        if c.model.fingerprint != model.fingerprint:
            raise InputError(f"the start curve is of model {c.model.name!r}, not {model.name!r}")
        along = OMEGA if c.parameter is None else c.parameter
        if along != a_name:
            raise InputError(f"a start curve must run along {a_name}, this one runs along {along}")
        if w_fixed is not None and b_name != OMEGA and abs(float(c.omega[0]) - w_fixed) > 1e-12 * w_fixed:
            raise InputError(f"the start curve is at w = {float(c.omega[0]):g} rad/s, not at {w_fixed:g}")
        other = [k for k in model.parameter_names if k not in (a_name, b_name) and c.model.params[k] != model.params[k]]
        if other:
            raise InputError(f"the start curve has other values of {', '.join(other)} than the model; "
                             "give the model those values")


def _trace_all(starts, space, box, second, doubling, settings, max_points, dof, progress, notes):
    """Trace a locus from every start not on a locus already traced: list of
    (kind, points, status, message, closed, start index, inside, halves); a start that could
    not be corrected onto its locus is a line of ``notes``."""
    traced = []
    bar = None
    if progress and starts:
        from tqdm.auto import tqdm

        bar = tqdm(total=len(starts), desc="loci", unit="start", leave=False)
    for s in starts:
        if bar is not None:
            bar.update(1)
        first = _first_point(s, space, box, second, doubling, settings)
        if first is None:
            notes.append(f"the {s.kind} at ({s.a:g}, {s.b:g}) could not be corrected onto its locus; no locus from it")
            log.warning("qvsym: %s", notes[-1])
            continue
        y = np.concatenate([first.Q, [first.lam]])
        k = _on_traced(s, y, [(t[0], t[1]) for t in traced], box, first.problem)
        if k is not None:
            if traced[k][6] is None and s.inside is not None:  # this start knows the side of the region
                traced[k] = traced[k][:6] + (s.inside,) + traced[k][7:]
            continue
        fwd = trace_locus(first, box, settings, max_points, 1.0)
        halves = [fwd]
        if not fwd[3]:
            halves.append(trace_locus(first, box, settings, max_points, -1.0))
        traced.append(_join(s, halves))
        log.info("qvsym: %s locus from (%g, %g): %d points", s.kind, s.a, s.b, len(traced[-1][1]))
    if bar is not None:
        bar.close()
    return traced


def _join(start, halves):
    """One point list from the forward half and the reversed backward half."""
    fwd = halves[0]
    if len(halves) == 1:
        return (start.kind, fwd[0], fwd[1], fwd[2], True, 0, start.inside, halves)
    bwd = halves[1]
    points = list(reversed(bwd[0][1:])) + list(fwd[0])
    worst = min((fwd[1], bwd[1]), key=lambda s: {FAILED: 0, STOPPED: 1}.get(s, 2))
    message = fwd[2] if worst == fwd[1] else bwd[2]
    return (start.kind, points, worst, message, False, len(bwd[0]) - 1, start.inside, halves)


def _validity(space, Y, b, max_amplitude):
    """(truncation (M,), valid (M,)) of the locus points Y (rows Q, a, ...) at b (M,)."""
    from qvsym.codegen.loader import time_domain
    from qvsym.hb.aft import truncation_ratio
    from qvsym.hb.frc import TRUNCATION_WARNING

    system = space.system
    N, layout = system.size, system.layout
    pairs = [space.point(a, bb) for a, bb in zip(Y[N], b)]
    omega = np.array([w for w, _ in pairs])
    params = np.array([p for _, p in pairs]).T
    ratio = np.atleast_1d(truncation_ratio(time_domain(system.model), layout, Y[:N], omega, params, per_point=True))
    valid = np.nan_to_num(ratio, nan=0.0) <= TRUNCATION_WARNING
    if max_amplitude is not None:
        size = np.max([np.atleast_1d(max_abs(layout, Y[:N], i)) for i in range(layout.n_dof)], axis=0)
        valid &= size <= float(max_amplitude)
    return ratio, valid


def _result(model, harmonics, space, box, kinds, traced, curves, dof, doubling, settings, notes=(),
            max_amplitude=None):
    """The LociResult: each locus as arrays, with its special and end points."""
    system = space.system
    N = system.size
    loci_out, special = [], []
    for li, (kind, pts, status, message, closed, s0, inside, halves) in enumerate(traced):
        Y = np.array([p.Q for p in pts]).T
        Q = Y[:N]
        b = np.array([p.lam for p in pts])
        ratio, valid = _validity(space, Y, b, max_amplitude)
        missed = []
        found = _special_points(li, halves, s0, box, settings, doubling, system, dof, missed)
        if missed:
            message += "; " + "; ".join(missed)
        if not valid.all():
            message += (f"; {np.count_nonzero(~valid)} of {len(valid)} points outside the validity of H = "
                        f"{harmonics}" + ("" if max_amplitude is None else f" or max_amplitude = {max_amplitude:g}")
                        + " (marked, and the regions they bound are left out of the chart)")
        locus = Locus(kind, space.names, Y[N].copy(), b, Q,
                      np.atleast_1d(max_abs(system.layout, Q, dof)), Y[N + 1].copy() if kind == "neimark-sacker"
                      else None, closed, inside, status, message, ratio, valid)
        loci_out.append(locus)
        special += found + _end_points(li, locus, box)
    special = _dedupe(special, box)
    statuses = [c.status for c in loci_out]
    if statuses and all(s == FAILED for s in statuses):
        status, message = FAILED, "every locus failed: " + loci_out[0].message
    elif FAILED in statuses:
        status = PARTIAL
        message = f"{statuses.count(FAILED)} of {len(statuses)} loci failed; what they traced is kept"
    elif STOPPED in statuses:
        status, message = STOPPED, "a locus stopped at max_points"
    else:
        status = COMPLETE
        message = "complete" if loci_out else (f"complete: no {', '.join(kinds)} point on the start curves; "
                                               "try other start values or a wider range")
    if notes:   # failed start curves, starts without a locus: loci may be missing
        if status == COMPLETE:
            status = PARTIAL
            message = "partial: loci may be missing" + ("" if loci_out else message.partition("complete")[2])
        message += "; " + "; ".join(notes)
    return LociResult(model, harmonics, space.names, (box.a, box.b), space.omega, kinds, loci_out, special,
                      curves, dof, status, message)


def _special_points(li, halves, s0, box, settings, doubling, system, dof, missed):
    """Located special points of one locus (indices into the joined arrays); one line of
    ``missed`` for each sign change of a test function that could not be located."""
    N = system.size
    out = []
    for h, (pts, status, message, closed) in enumerate(halves):
        lost = []
        for name, i, p in locate_special_points(pts, box, settings, doubling, lost):
            index = s0 + i if h == 0 else s0 - i - 1
            note = ""
            if name.endswith("resonance"):
                note = f"kappa = {p.Q[N + 1]:.6g} rad/s"
            out.append(SpecialPoint(name, float(p.Q[N]), float(p.lam), li, index,
                                    float(max_abs(system.layout, p.Q[:N], dof)), p.Q[:N].copy(), note))
        for name, i, why in lost:
            a = pts[i]
            missed.append(f"a {name} between ({a.Q[N]:.6g}, {a.lam:.6g}) and the next point was not located ({why})")
    return out


def _end_points(li, locus, box):
    """The end points of an open locus on the edge of the box."""
    out = []
    if not locus.closed:
        for j in (0, len(locus) - 1):
            edge = _edge(locus.a[j], locus.b[j], box, locus.parameters)
            if edge:
                out.append(SpecialPoint("end", float(locus.a[j]), float(locus.b[j]), li, j,
                                        float(locus.amplitude[j]), locus.Q[:, j].copy(), edge))
    return out


def _edge(a, b, box, names):
    """The edge of the box a point lies on ("" if inside)."""
    for name, x, (lo, hi) in ((names[0], a, box.a), (names[1], b, box.b)):
        for bound, what in ((lo, "lower"), (hi, "upper")):
            if abs(x - bound) <= 1e-9 * (hi - lo):
                return f"{name} = {bound:g} ({what} bound)"
    return ""


def _dedupe(points, box):
    """One entry per special point: a fold-flip is found on both of its loci; an extremum at a
    cusp is the cusp."""
    wa, wb = box.widths()
    kept = []
    for p in sorted(points, key=lambda p: (p.kind != "cusp", p.locus, p.index)):
        near = [q for q in kept if abs(q.a - p.a) < 1e-6 * wa and abs(q.b - p.b) < 1e-6 * wb]
        if any(q.kind == p.kind for q in near):
            continue
        if p.kind == "extremum" and any(q.kind == "cusp" and abs(q.a - p.a) < 1e-3 * wa and abs(q.b - p.b) < 1e-3 * wb
                                        for q in kept):
            continue
        kept.append(p)
    return sorted(kept, key=lambda p: (p.locus, p.index))


def point_on_locus(result, locus, value, near=None):
    """The exact point of ``result.loci[locus]`` at b = ``value``, corrected onto the locus (the
    augmented system solved at fixed b) from the step of the locus that brackets ``value``;
    where the locus crosses b = ``value`` several times, the crossing with a nearest ``near``.
    Returns (a, Q (N,))."""
    c = result.loci[locus]
    system = harmonic_system(result.model, result.harmonics, method="closed-form")
    space = LocusParameters(system, result.parameters, result.omega)
    box = Box(*result.ranges)
    doubling = PeriodDoubling.of(system) if c.kind == "period-doubling" else None
    second = load_second_order(result.model, result.harmonics, 1)
    hits = [i for i in range(len(c) - 1) if (c.b[i] - value) * (c.b[i + 1] - value) <= 0]
    if not hits:
        raise InputError(f"the locus does not reach {result.parameters[1]} = {value:g}")

    def frac(i):
        return 0.0 if c.b[i + 1] == c.b[i] else (value - c.b[i]) / (c.b[i + 1] - c.b[i])

    i = hits[0] if near is None else min(hits, key=lambda i: abs(c.a[i] + frac(i) * (c.a[i + 1] - c.a[i]) - near))
    f = frac(i)
    parts = [c.Q[:, i] + f * (c.Q[:, i + 1] - c.Q[:, i]), [c.a[i] + f * (c.a[i + 1] - c.a[i])]]
    if c.kappa is not None:
        parts.append([c.kappa[i] + f * (c.kappa[i + 1] - c.kappa[i])])
    Y = np.concatenate(parts)
    problem = _problem_for(c.kind, space, second, doubling).at(Y, value)
    y0 = np.concatenate([Y, [value]])
    out = correct(problem, y0, y0, None, 0.0, locus_scale(problem, y0, box),
                  ContinuationSettings(tol=1e-12, max_newton=30), fixed_lam=value)
    if out is None:
        raise ConvergenceError(f"no point of the locus found at {result.parameters[1]} = {value:g}")
    N = system.size
    return float(out[0][N]), out[0][:N]
