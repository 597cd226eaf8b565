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
from qvsym.steady_states.parameter import frequency_start, track_frequencies
from qvsym.steady_states.polynomial import polynomial_system

__all__ = ["solutions", "solutions_at", "frequency_start_for", "SteadyStates", "Completeness", "MAX_PATHS"]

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
        The smallest max |Q| (units of the coordinates) of a path end that is not a finite
        solution (a root of the perturbation, or where a path judged at infinity was left):
        the homotopy's claim covers the well-conditioned finite solutions below it.
    lifted, lift_failed : int
        Real homotopy solutions lifted to H, and those Newton lost on the way.
    starts, second_net_only : int
        Starts of the deflated multistart, and the solutions only it found.
    multistart_diverged, multistart_stalled : int
        Starts that left the bound, starts that did not converge in the iterations.
    skipped : str
        Why the homotopy was not run ("" when it was).
    start_paths, start_failed : int
        With a parameter homotopy (:func:`solutions_at`): the paths of the total-degree solve at
        the complex start frequency and those of them that failed (0 and 0 otherwise; ``paths``
        is then the finite count tracked from there).
    perturbation : float
        Size of the random top-degree perturbation the homotopy solved (0: the exact system):
        its roots that are not roots of the exact system (Newton) are counted at infinity.
    other_runs : int
        Finite solutions that only a run with a smaller perturbation found (their paths are
        counted at infinity in the run whose accounting is shown; finite - other_runs +
        at_infinity + failed = paths).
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
    start_paths: int = 0
    start_failed: int = 0
    perturbation: float = 0.0
    other_runs: int = 0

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
                         f"{ev.lifted} lifted to H = {self.harmonics}, {ev.lift_failed} lost; every solution with "
                         f"max |Q| < {ev.infinity_reach:.3g} found (top-degree perturbation {ev.perturbation:.0e})")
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
    return solutions_at(model, [omega], harmonics, params, subharmonic=subharmonic, method=method, dof=dof,
                        homotopy_harmonics=homotopy_harmonics, starts=starts, seed=seed, stability=stability,
                        parameter_homotopy=False)[0]


# long: the checks, the homotopy (total degree, or once and then a parameter homotopy) and the per-frequency loop
def solutions_at(model, omegas, harmonics=5, params=None, *, subharmonic=1, method="closed-form", dof=0,
                 homotopy_harmonics=1, starts=64, seed=0, stability=True, parameter_homotopy=True,
                 start=None, progress=False) -> list:
    """:func:`solutions` at every frequency of ``omegas`` (rad/s): a list of SteadyStates.

    With ``parameter_homotopy`` (and more than one frequency) the total-degree homotopy of the
    perturbed system runs once, at a generic complex frequency, and its roots are tracked to
    each frequency (:mod:`~qvsym.steady_states.parameter`: no endgame per frequency; the paths
    are the perturbed system's roots, all prod d_i of them); otherwise each frequency gets its
    own total-degree homotopy.
    ``start`` (a :class:`~qvsym.steady_states.parameter.FrequencyStart` of
    :func:`frequency_start_for`, whose range holds ``omegas``) reuses one start solve across
    calls. ``progress`` prints one line per frequency.
    """
    model = load_model(model)
    if params:
        model = model.with_params(**params)
    omegas = [_check(w) for w in np.atleast_1d(omegas)]
    system = harmonic_system(model, harmonics, subharmonic, method)
    system.layout.dof(dof)
    cache = {harmonics: system}

    def system_at(h):
        if h not in cache:
            cache[h] = harmonic_system(model, h, subharmonic, method)
        return cache[h]

    degree = getattr(system.time, "STATE_DEGREE", None)
    skipped = ""
    H0 = min(int(homotopy_harmonics), harmonics)
    if system.method != "closed-form" or degree is None:
        skipped = "the model is not polynomial in the state (or AFT was asked for): no homotopy"
    else:
        low = system_at(H0)
        if max(int(degree), 1) ** low.size > MAX_PATHS:
            skipped = (f"the homotopy at H0 = {H0} has {max(int(degree), 1) ** low.size} paths, above "
                       f"{MAX_PATHS}; lower homotopy_harmonics")
    tracks = None
    if not skipped and parameter_homotopy and (len(omegas) > 1 or start is not None):
        if start is None:
            start = frequency_start(low, (min(omegas), max(omegas)), seed=seed)
        tracks = track_frequencies(start, omegas)
    out = []
    for j, omega in enumerate(omegas):
        scale = linear_response(system, omega)
        found = np.zeros((system.size, 0))
        ev = {}
        if tracks is not None:
            real = tracks.family.scale * tracks.real_solutions(j)
            start = tracks.start
            ev = dict(homotopy_harmonics=H0, paths=int(tracks.paths[j]), finite=int(tracks.solutions[j].shape[1]),
                      at_infinity=int(tracks.at_infinity[j]), failed=int(tracks.failed[j]),
                      start_paths=start.paths, start_failed=start.failed,
                      infinity_reach=float(tracks.family.scale * tracks.infinity_reach[j]),
                      perturbation=start.perturbation)
            text = (f"total-degree homotopy of the perturbed system at the complex w* = {tracks.omega_star:.4g} rad/s "
                    f"({start.paths} paths: {start.finite} finite, {start.at_infinity} at infinity, {start.failed} "
                    f"failed), its roots tracked to w by a parameter homotopy ({tracks.paths[j]} paths) at H0 = {H0}, "
                    f"real solutions lifted to H = {harmonics}, and a deflated Newton multistart at H = "
                    f"{harmonics} ({starts} starts)")
        elif not skipped:
            poly = polynomial_system(low, omega)
            hom = solve_polynomial(poly, seed=seed)
            real = poly.scale * hom.real_solutions()
            ev = dict(homotopy_harmonics=H0, paths=hom.paths, finite=hom.finite,
                      singular=int(hom.singular.shape[1]), at_infinity=hom.at_infinity, failed=hom.failed,
                      infinity_reach=float(poly.scale * hom.infinity_reach), perturbation=hom.perturbation,
                      other_runs=hom.other_runs)
            text = (f"total-degree homotopy at H0 = {H0} ({ev['paths']} paths), real solutions lifted to H = "
                    f"{harmonics}, and a deflated Newton multistart at H = {harmonics} ({starts} starts)")
        else:
            text = f"deflated Newton multistart at H = {harmonics} ({starts} starts), not proven complete"
        if not skipped:
            found, lost = _lift(system_at, real, H0, harmonics, omega, scale)
            ev.update(real=int(real.shape[1]), lifted=int(found.shape[1]), lift_failed=lost)
        out.append(_states(model, system, omega, found, ev, text, skipped, dof=dof, starts=starts, seed=seed,
                           stability=stability, subharmonic=subharmonic, harmonics=harmonics, scale=scale))
        if progress:
            print(f"solutions: w = {omega:.5g} rad/s: {len(out[-1])} solution(s)", flush=True)
    return out


def frequency_start_for(model, omega_range, params=None, *, subharmonic=1, homotopy_harmonics=1, seed=0):
    """The parameter homotopy's start (:func:`~qvsym.steady_states.parameter.frequency_start`)
    for ``model`` over ``omega_range`` (rad/s) at H0 = ``homotopy_harmonics``, to pass to
    :func:`solutions_at` as ``start``; None when the model has no polynomial closed form."""
    model = load_model(model)
    if params:
        model = model.with_params(**params)
    low = harmonic_system(model, homotopy_harmonics, subharmonic, "closed-form")
    degree = getattr(low.time, "STATE_DEGREE", None)
    if low.method != "closed-form" or degree is None or max(int(degree), 1) ** low.size > MAX_PATHS:
        return None
    return frequency_start(low, omega_range, seed=seed)


def _states(model, system, omega, found, ev, text, skipped, *, dof, starts, seed, stability, subharmonic,
            harmonics, scale):
    """The SteadyStates at one frequency from the lifted homotopy solutions ``found`` and the
    evidence ``ev``: the deflated multistart, the ordering, stability and the status."""
    more, info = deflated_multistart(system, omega, scale, known=found, starts=starts, seed=seed)
    Q = np.concatenate([found, more], axis=1)
    # a solution only the second net found is one the homotopy (and the lifting) missed: the
    # homotopy's set was not complete, so nothing is proven
    proven = not skipped and ev["failed"] == 0 and ev.get("start_failed", 0) == 0 and \
        ev["lift_failed"] == 0 and more.shape[1] == 0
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
    if ev.start_failed:
        problems.append(f"{ev.start_failed} of the {ev.start_paths} total-degree paths at the complex start "
                        "frequency failed (not decided finite or at infinity): its finite solutions, and so the "
                        "parameter homotopy's, may be incomplete")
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
