"""Every periodic solution at one frequency: :func:`solutions` and its result :class:`SteadyStates`.

For a polynomial model (closed form) the harmonic-balance system at the homotopy harmonics
H0 (default 1) is solved completely by the total-degree homotopy
(:mod:`~qvsym.steady_states.homotopy`, every path accounted for); its real solutions are
lifted to the requested H by Newton, one harmonic at a time (the higher harmonics start at
zero); a deflated Newton multistart at H (:mod:`~qvsym.steady_states.deflation`), deflated by
the lifted solutions, is the second net. A model that is not polynomial (AFT) has only the
multistart, labelled "not proven complete".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.hb.stability import floquet_multipliers, is_stable
from qvsym.hb.system import harmonic_system
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, PARTIAL, StatusMixin, status_fields, to_jsonable
from qvsym.steady_states.deflation import deflated_multistart, distinct_columns, polish
from qvsym.steady_states.homotopy import solve_polynomial
from qvsym.steady_states.polynomial import polynomial_system

__all__ = ["solutions", "SteadyStates", "Completeness", "MAX_PATHS"]

#: the total-degree homotopy is skipped (and the skip reported) above this many paths
MAX_PATHS = 5000


@dataclass(frozen=True)
class Completeness:
    """The evidence that no periodic solution was missed.

    Attributes
    ----------
    method : str
        What was run, in words.
    proven : bool
        True when the homotopy accounted for every path at ``homotopy_harmonics`` (none
        failed), every one of its real solutions was lifted to H, and the second net found
        nothing more: the set is then every solution at H0 continued to H. A solution found
        only by the second net (one that exists only at higher H, or one the homotopy missed)
        makes it False and the status PARTIAL.
    homotopy_harmonics : int or None
        H0 of the homotopy (None: no homotopy).
    paths, finite, real, singular, at_infinity, failed : int
        The homotopy's paths (the Bezout number) and where they ended; ``real`` counts the
        real finite solutions.
    infinity_reach : float
        The smallest max |Q| (units of the coordinates) at which a path judged at infinity was
        left: the homotopy's claim covers the finite solutions below it.
    lifted, lift_failed : int
        Real homotopy solutions lifted to H, and those Newton lost on the way.
    starts, second_net_only : int
        Starts of the deflated multistart, and the solutions only it found.
    multistart_diverged, multistart_stalled : int
        Starts that left the bound, starts that did not converge in the iterations.
    skipped : str
        Why the homotopy was not run ("" when it was).
    """

    method: str
    proven: bool
    homotopy_harmonics: int | None = None
    paths: int = 0
    finite: int = 0
    real: int = 0
    singular: int = 0
    at_infinity: int = 0
    failed: int = 0
    infinity_reach: float = float("inf")
    lifted: int = 0
    lift_failed: int = 0
    starts: int = 0
    second_net_only: int = 0
    multistart_diverged: int = 0
    multistart_stalled: int = 0
    skipped: str = ""

    def as_dict(self):
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class SteadyStates(StatusMixin):
    """All periodic solutions found at one frequency.

    Attributes
    ----------
    model : Model
    omega : float
        Excitation frequency (rad/s).
    harmonics, subharmonic : int
    method : str
        ``"closed-form"`` or ``"aft"``.
    layout : Layout
    points : ndarray, shape (S, N)
        The harmonic coefficients of each solution (a row each), sorted by increasing
        amplitude of harmonic 1 of ``dof``.
    stable : ndarray, shape (S,), bool
    multipliers : ndarray, shape (S, 2n), complex
        Floquet multipliers (Hill's method checked against Liouville's formula, else the
        monodromy matrix).
    evidence : Completeness
    dof : int
    status : int
        COMPLETE (0), or PARTIAL (2) when a homotopy path failed, a homotopy solution could not
        be lifted, the multistart found a solution the homotopy missed, or the homotopy was
        skipped: ``message`` says which.
    message : str
    """

    model: object
    omega: float
    harmonics: int
    subharmonic: int
    method: str
    layout: object = field(repr=False)
    points: np.ndarray = field(repr=False)
    stable: np.ndarray = field(repr=False)
    multipliers: np.ndarray = field(repr=False)
    evidence: Completeness = field(repr=False)
    dof: int = 0
    status: int = COMPLETE
    message: str = "complete"

    def __len__(self):
        return int(self.points.shape[0])

    def __repr__(self):
        return (f"SteadyStates({self.model.name}, w = {self.omega:g} rad/s, H = {self.harmonics}: "
                f"{len(self)} solutions, {int(np.sum(self.stable))} stable; {self.evidence.method})")

    @property
    def Q(self) -> np.ndarray:
        """The solutions as columns, shape (N, S) (the layout of ``Curve.Q``)."""
        return self.points.T

    def amplitudes(self, dof=None):
        """Amplitudes of harmonics k = 0..H of ``dof`` of every solution, shape (S, H + 1)."""
        return self.layout.amplitudes(self.Q, self.dof if dof is None else dof).T

    def to_json(self, dof=None):
        """The solutions, amplitudes, stability and the evidence as plain JSON values (a dict)."""
        return to_jsonable({"model": self.model.name, "omega": self.omega, "harmonics": self.harmonics,
                      "subharmonic": self.subharmonic, "method": self.method, "points": self.points,
                      "amplitudes": self.amplitudes(dof), "stable": self.stable,
                      "multipliers": self.multipliers, "evidence": to_jsonable(self.evidence.as_dict()),
                      **status_fields(self)})

    def summary(self, dof=None) -> str:
        """A table of the solutions (amplitude of harmonic 1, max |multiplier|, stable) and
        the evidence of completeness, as text."""
        name = self.layout.coordinates[self.dof if dof is None else self.layout.dof(dof)]
        lines = [f"{self.model.name}: {len(self)} periodic solution(s) at w = {self.omega:g} rad/s "
                 f"({self.omega / (2 * np.pi):.4g} Hz), H = {self.harmonics}",
                 f"  {'#':>3}  {'A1 of ' + name:>14}  {'A0':>11}  {'max|mu|':>9}  stable"]
        amps = self.amplitudes(dof)
        for j in range(len(self)):
            mu = float(np.max(np.abs(self.multipliers[j]))) if np.all(np.isfinite(self.multipliers[j])) else np.nan
            lines.append(f"  {j:>3}  {amps[j, 1]:>14.6g}  {amps[j, 0]:>11.4g}  {mu:>9.4f}  "
                         f"{'yes' if self.stable[j] else 'no'}")
        ev = self.evidence
        lines.append(f"method: {ev.method}")
        if ev.homotopy_harmonics is not None:
            lines.append(f"homotopy at H0 = {ev.homotopy_harmonics}: {ev.paths} paths, {ev.finite} finite "
                         f"({ev.real} real, {ev.singular} singular), {ev.at_infinity} at infinity, {ev.failed} failed; "
                         f"{ev.lifted} lifted to H = {self.harmonics}, {ev.lift_failed} lost; paths at infinity "
                         f"left at |Q| >= {ev.infinity_reach:.3g}")
        lines.append(f"second net: {ev.starts} starts, {ev.second_net_only} solution(s) only it found, "
                     f"{ev.multistart_diverged} diverged, {ev.multistart_stalled} stalled (deflated)")
        lines.append(self.message)
        return "\n".join(lines)


def _lift(system_at, Q0, H0, H, omega, scale):
    """Real solutions Q0 (N0, K) at H0 continued to H one harmonic at a time (Newton from the
    solution at h - 1 with harmonic h at zero): (Q (N, K'), lost count)."""
    Q = np.array(Q0, dtype=float)
    n = Q.shape[0] // (2 * H0 + 1)
    for h in range(H0 + 1, H + 1):
        Q = np.concatenate([Q, np.zeros((2 * n, Q.shape[1]))])
        Q, conv = polish(system_at(h), Q, omega, scale)
        Q = Q[:, conv]
    Q, conv = polish(system_at(H), Q, omega, scale)
    kept = distinct_columns(Q[:, conv], scale)
    return kept, int(Q0.shape[1] - kept.shape[1])


def linear_response(system, omega):
    """max |Q| of the linear response -J(0)^-1 R(0) at ``omega`` (the size the multistart's
    starts are drawn around); the size of R(0) over that of J(0) when J(0) is singular."""
    R, J, _ = system.residual_jacobian(np.zeros(system.size), omega)
    R, J = np.asarray(R, dtype=float), np.asarray(J, dtype=float)
    try:
        size = float(np.max(np.abs(np.linalg.solve(J, R))))
    except np.linalg.LinAlgError:  # fallback: an undamped resonance exactly at omega; the ratio of norms is a size
        size = float(np.max(np.abs(R)) / max(float(np.max(np.abs(J))), 1e-300))
    return size if np.isfinite(size) and size > 0 else 1.0


def _check(omega):
    try:
        omega = float(omega)
    except (TypeError, ValueError):
        raise InputError(f"omega must be a number (rad/s), got {omega!r}") from None
    if not (np.isfinite(omega) and omega > 0):
        raise InputError(f"omega = {omega!r} must be a positive frequency (rad/s)")
    return omega


def solutions(model, omega, harmonics=5, params=None, *, subharmonic=1, method="closed-form", dof=0,
              homotopy_harmonics=1, starts=64, seed=0, stability=True) -> SteadyStates:
    """Every periodic solution of ``model`` at the frequency ``omega`` (rad/s), with stability.

    Parameters
    ----------
    model : Model or str
    omega : float
        Excitation frequency, rad/s.
    harmonics : int
        H of the solutions returned.
    params : dict, optional
        Parameter values to override (``Model.with_params``).
    method : {"closed-form", "aft"}
        The closed form of a polynomial model runs the homotopy; AFT only the multistart.
    homotopy_harmonics : int
        H0 of the total-degree homotopy (its Bezout number d^(n (2 H0 + 1)) grows fast: 27
        paths for a Duffing at H0 = 1, 75 for degree-5 damping, 2187 for the Duffing at 3).
    starts : int
        Starts of the deflated multistart (the second net).
    seed : int
        Seed of the homotopy's gamma and patch and of the starts.

    Returns
    -------
    SteadyStates
    """
    model = load_model(model)
    if params:
        model = model.with_params(**params)
    omega = _check(omega)
    system = harmonic_system(model, harmonics, subharmonic, method)
    system.layout.dof(dof)
    cache = {harmonics: system}

    def system_at(h):
        if h not in cache:
            cache[h] = harmonic_system(model, h, subharmonic, method)
        return cache[h]

    degree = getattr(system.time, "STATE_DEGREE", None)
    found = np.zeros((system.size, 0))
    ev = {}
    skipped = ""
    H0 = min(int(homotopy_harmonics), harmonics)
    if system.method != "closed-form" or degree is None:
        skipped = "the model is not polynomial in the state (or AFT was asked for): no homotopy"
    else:
        low = system_at(H0)
        if max(int(degree), 1) ** low.size > MAX_PATHS:
            skipped = (f"the homotopy at H0 = {H0} has {max(int(degree), 1) ** low.size} paths, above "
                       f"{MAX_PATHS}; lower homotopy_harmonics")
    scale = linear_response(system, omega)
    if not skipped:
        poly = polynomial_system(low, omega)
        hom = solve_polynomial(poly, seed=seed)
        real = poly.scale * hom.real_solutions()
        found, lost = _lift(system_at, real, H0, harmonics, omega, scale)
        ev = dict(homotopy_harmonics=H0, paths=hom.paths, finite=hom.finite, real=int(real.shape[1]),
                  singular=int(hom.singular.shape[1]), at_infinity=hom.at_infinity, failed=hom.failed,
                  infinity_reach=float(poly.scale * hom.infinity_reach),
                  lifted=int(found.shape[1]), lift_failed=lost)
    more, info = deflated_multistart(system, omega, scale, known=found, starts=starts, seed=seed)
    Q = np.concatenate([found, more], axis=1)
    # a solution only the second net found is one the homotopy (and the lifting) missed: the
    # homotopy's set was not complete, so nothing is proven
    proven = not skipped and ev["failed"] == 0 and ev["lift_failed"] == 0 and more.shape[1] == 0
    if skipped:
        text = f"deflated Newton multistart at H = {harmonics} ({starts} starts), not proven complete"
    else:
        text = (f"total-degree homotopy at H0 = {H0} ({ev['paths']} paths), real solutions lifted to H = "
                f"{harmonics}, and a deflated Newton multistart at H = {harmonics} ({starts} starts)")
    evidence = Completeness(method=text, proven=proven, starts=starts, second_net_only=int(more.shape[1]),
                            multistart_diverged=info["diverged"], multistart_stalled=info["stalled"],
                            skipped=skipped, **ev)
    order = np.argsort(system.layout.amplitudes(Q, dof)[1]) if Q.shape[1] else np.zeros(0, dtype=int)
    Q = Q[:, order]
    mults = np.full((Q.shape[1], 2 * system.layout.n_dof), np.nan + 0j)
    if stability:
        for j in range(Q.shape[1]):
            mults[j] = floquet_multipliers(system, Q[:, j], omega)[0]
    stable = np.array([bool(is_stable(m)) for m in mults], dtype=bool) if stability else \
        np.zeros(Q.shape[1], dtype=bool)
    status, message = _status(evidence)
    return SteadyStates(model, omega, int(harmonics), int(subharmonic), system.method, system.layout, Q.T.copy(),
                        stable, mults, evidence, int(system.layout.dof(dof)), status, message)


def _status(ev):
    problems = []
    if ev.skipped:
        problems.append(ev.skipped)
    if ev.failed:
        problems.append(f"{ev.failed} of {ev.paths} homotopy paths failed (lost, or not decided finite or at "
                        "infinity by 1 - t = 5e-12)")
    if ev.lift_failed:
        problems.append(f"{ev.lift_failed} homotopy solution(s) could not be lifted to the requested H")
    if ev.homotopy_harmonics is not None and ev.second_net_only:
        problems.append(f"{ev.second_net_only} solution(s) found only by the multistart: the homotopy at H0 = "
                        f"{ev.homotopy_harmonics} and its lifting missed them, so the homotopy was not complete")
    if not problems:
        return COMPLETE, "complete: every homotopy path accounted for, every real solution lifted"
    return PARTIAL, "not proven complete: " + "; ".join(problems)
