"""Backbone curves: the free periodic motions of the conservative system, mode by mode.

``backbone(model, mode=1, amplitude=(0, a_max))`` switches the excitation and the damping
off (by parameter values, :mod:`qvsym.modal.autonomous`), starts at the linear mode and continues
the periodic solutions of ``M q'' + f(q, 0) = 0`` in the amplitude (or the energy) with the
equations of :mod:`qvsym.modal.nonlinear` (the artificial damping xi stays zero to
round-off, which is checked).

Internal resonances. Where a multiple k w of the backbone's frequency meets the frequency
w_l of another mode l, the harmonic k of the motion resonates with that mode: the backbone
meets the tongue of the k:1 internal resonance (Kerschen et al. 2009). It is detected where
``k w - w_l`` changes sign along the branch, w_l being the frequency of mode l linearized
about the orbit (the period-mean tangent stiffness), and reported at the point where the
participation of mode l in harmonic k, ``|phi_l^T M Q_k| / |phi_j^T M Q_1|``, is largest; a
gradual coupling, where that participation grows past 0.1 without a sign change (two close
modes in 1:1 resonance), is reported where it passes 0.1.
A tongue narrower than the continuation step is crossed by the continuation itself. When the
branch instead follows the tongue away from the mode (the reference coordinate's fundamental
becomes negligible), the tracer jumps across it: it mirrors the resonant modal component of
the last point before the tongue, solves at a slightly larger amplitude and continues from
there. The gap is reported; if no solution is found beyond, the branch stops there.

Reference: G. Kerschen, M. Peeters, J. C. Golinval, A. F. Vakakis, "Nonlinear normal modes,
Part I: a useful framework for the structural dynamicist", Mech. Syst. Signal Process. 23
(2009) 170-194.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from qvsym.errors import ConvergenceError
from qvsym.hb.branch import ContinuationSettings, correct, scale_of
from qvsym.modal.epmc import mode_problem
from qvsym.modal.nonlinear import DEFAULT_MAX_STEP, build_mode, mode_range, trace_mode, warn_harmonics
from qvsym.model.catalog import load_model
from qvsym.results import COMPLETE, FAILED, PARTIAL, STOPPED, StatusMixin

__all__ = ["backbone", "InternalResonance", "internal_resonances", "participation", "effective_frequencies",
           "IR_PARTICIPATION", "backbones_for_curve", "CurveBackbones"]

#: an internal resonance is reported when the participation of the other mode reaches this
IR_PARTICIPATION = 1e-3
#: the branch counts as having entered a tongue when the participation exceeds this
_TONGUE = 0.1
#: attempts to jump across a tongue (the amplitude step doubles each time)
_JUMPS = 12


@dataclass(frozen=True)
class InternalResonance:
    """An internal resonance met by a backbone.

    Attributes
    ----------
    order : int
        k: the other mode's frequency is about k times the backbone's (a k:1 resonance).
    mode : int
        The other mode l (1-based).
    omega : float
        Backbone frequency there (rad/s).
    amplitude : float
        First-harmonic amplitude of the reference coordinate there.
    energy : float
        Mean mechanical energy there (J).
    participation : float
        |phi_l^T M Q_k| / |phi_j^T M Q_1| there.
    index : int
        Index of the branch point.
    jumped : bool
        True when the tracer jumped across the tongue here (the branch has a gap).
    """

    order: int
    mode: int
    omega: float
    amplitude: float
    energy: float
    participation: float
    index: int
    jumped: bool = False

    @property
    def label(self) -> str:
        return f"{self.order}:1"

    def as_dict(self):
        return {"ratio": self.label, "order": int(self.order), "mode": int(self.mode), "omega": float(self.omega),
                "amplitude": float(self.amplitude), "energy": float(self.energy),
                "participation": float(self.participation), "index": int(self.index), "jumped": bool(self.jumped)}


def participation(result):
    """|phi_l^T M Q_k| / |phi_j^T M Q_1| for harmonics k = 1..H and modes l, shape (H, n, M)
    (j is the backbone's own mode; entry (0, j) is 1)."""
    return _participation(result.Q, result.layout, result.linear, result.mode)


def _participation(Q, layout, lin, mode):
    C = layout.blocks(Q)                                                  # (2H + 1, n, M)
    Z = C[1::2] - 1j * C[2::2]                                            # (H, n, M)
    eta = np.abs(np.einsum("il,ij,kjm->klm", lin.shapes, lin.mass, Z))   # (H, n, M)
    base = eta[0, mode - 1]
    return eta / np.where(base > 0, base, np.inf)


def effective_frequencies(result):
    """Frequencies (rad/s) of the modes linearized about each orbit of the branch, with the
    period-mean tangent stiffness, shape (n, M), ascending."""
    problem = result.problem
    hs = problem.harmonic
    layout = result.layout
    samples = problem.measure.samples
    theta = 2 * np.pi * np.arange(samples) / samples
    q = layout.synthesize(result.Q, theta)                              # (n, S, M)
    n, S, M = q.shape
    K, _ = hs.time.force_tangents(q.reshape(n, -1), np.zeros((n, S * M)), 0.0, 1.0, hs.params)
    Kbar = np.asarray(K, dtype=float).reshape(n, n, S, M).mean(axis=2)
    Mm = result.linear.mass
    Minv = np.linalg.inv(Mm)
    out = np.empty((n, M))
    for i in range(M):
        lam = np.linalg.eigvals(Minv @ (0.5 * (Kbar[..., i] + Kbar[..., i].T)))
        out[:, i] = np.sqrt(np.sort(np.abs(lam.real)))
    return out


def internal_resonances(result, jumps=()):
    """The internal resonances along a backbone ``result`` (list of InternalResonance).

    A pair (harmonic k, other mode l) is reported where ``k w - w_l`` changes sign with a
    participation of at least :data:`IR_PARTICIPATION` nearby (at its largest value there), or
    where the participation first exceeds the tongue level 0.1 (a strong, gradual coupling such
    as a 1:1 resonance of two close modes). ``jumps`` are indices where the tracer jumped."""
    j = result.mode - 1
    n, H = result.layout.n_dof, result.harmonics
    if n < 2 or len(result) < 2:
        return []
    p = participation(result)
    weff = effective_frequencies(result)
    found = []

    def add(k, l, i):
        if any(r.order == k and r.mode == l + 1 and abs(r.index - i) <= 3 for r in found):
            return
        found.append(InternalResonance(k, l + 1, float(result.omega[i]), float(result.amplitude[i]),
                                       float(result.energy[i]), float(p[k - 1, l, i]), int(i),
                                       any(abs(i - jj) <= 3 for jj in jumps)))

    for l in range(n):
        if l == j:
            continue
        for k in range(1, H + 1):
            g = k * result.omega - weff[l]
            for i in np.nonzero(g[:-1] * g[1:] <= 0)[0]:
                window = slice(max(0, i - 2), min(len(result), i + 4))
                best = int(np.argmax(p[k - 1, l, window])) + window.start
                if p[k - 1, l, best] >= IR_PARTICIPATION:
                    add(k, l, best)
            strong = np.nonzero(p[k - 1, l] > _TONGUE)[0]
            if strong.size:
                add(k, l, int(strong[0]))
    return sorted(found, key=lambda r: r.index)


def _entered_tongue(problem, Y, lin, mode):
    """Index of the last point before the branch (unknowns Y (S, M)) entered a tongue
    (participation above _TONGUE for a pair of harmonic and other mode), with that pair
    (order k, 0-based mode l); None when it did not."""
    N = problem.n_harmonic
    p = _participation(Y[:N], problem.system.layout, lin, mode)          # Psi: Q - q_eq up to the factor a
    p[0, mode - 1] = 0.0
    worst = p.reshape(-1, p.shape[-1]).max(axis=0)
    high = np.nonzero(worst > _TONGUE)[0]
    if high.size == 0 or high[0] == 0:
        return None
    first = int(high[0])
    k, l = np.unravel_index(int(np.argmax(p[..., first].reshape(-1))), p.shape[:2])
    return first - 1, int(k) + 1, int(l)


def _jump(problem, Y, lam, at, order, other, lin, problem_mode, hi):
    """Solve beyond a tongue: from point ``at`` of the branch (Y (S, M), lam (M,)), mirror the
    modal component (harmonic ``order``, mode ``other``) and correct at larger lam (at most
    ``hi``). Returns (y, lam) or None."""
    layout = problem.system.layout
    n = layout.n_dof
    y = Y[:, at].copy()
    phi = lin.shapes[:, other]
    for kind in ("c", "s"):
        i = layout.index(0, order, kind)
        block = y[i:i + n]
        y[i:i + n] = block - 2 * phi * (phi @ lin.mass @ block)
    step = max(abs(lam[at] - lam[max(at - 1, 0)]), 1e-6 * max(abs(lam[at]), 1e-300))
    settings = ContinuationSettings(max_newton=30)
    N = problem.n_harmonic
    for _ in range(_JUMPS):
        target = min(lam[at] + step, hi)
        y0 = np.concatenate([y, [target]])
        out = correct(problem, y0, y0, None, 0.0, scale_of(y, 1.0, 1e-300), settings, fixed_lam=target)
        if out is not None:
            # accept only a solution back on the mode, not one on the tongue
            p = _participation(out[0][:N, None], layout, lin, problem_mode)[order - 1, other, 0]
            if p < _TONGUE:
                return out[0][:-1], target
        if target == hi:
            break
        step *= 2.0
    return None


def _trace(problem, start, lam_range, lin, mode, *, max_points, max_step, progress):
    """Trace with jumps across tongues. Returns (Y, lam, newton, status, message, jump indices)."""
    from qvsym.hb.continuation import continue_branch

    hi = lam_range[1]
    pieces, jumps, newton = [], [], 0
    y, begin = start, None
    while True:
        try:
            if begin is None:
                curve = trace_mode(problem, y, lam_range, max_points=max_points, max_step=max_step, progress=progress)
            else:
                curve = continue_branch(problem, (begin, hi), start=y, start_lam=begin, stability=False, locate=False,
                                        dof=problem.ref, max_points=max_points, max_step=max_step, progress=progress)
            failed = None
        except ConvergenceError as exc:
            if exc.partial is None or len(exc.partial) == 0:
                raise
            curve, failed = exc.partial, exc
        Y, lam = np.asarray(curve.Q), np.asarray(curve.values, dtype=float)
        newton += int(curve.newton_iterations)
        tongue = None if failed is None else _entered_tongue(problem, Y, lin, mode)
        if tongue is None:
            pieces.append((Y, lam))
            status, message = (curve.status, curve.message) if failed is None else (FAILED, str(failed))
            break
        at, order, other = tongue
        pieces.append((Y[:, :at + 1], lam[:at + 1]))
        jumped = _jump(problem, Y, lam, at, order, other, lin, mode, hi)
        if jumped is not None and jumped[1] >= hi:     # landed on the end of the range
            jumps.append(sum(piece[1].size for piece in pieces))
            pieces.append((jumped[0][:, None], np.array([hi])))
            status, message = COMPLETE, "complete"
            break
        if jumped is None:
            status = STOPPED
            message = (f"stopped at the {order}:1 internal resonance with mode {other + 1}: the branch follows its "
                       "tongue away from the mode and no solution was found beyond it")
            break
        jumps.append(sum(piece[1].size for piece in pieces))
        y, begin = jumped
    Y = np.concatenate([piece[0] for piece in pieces], axis=1)
    lam = np.concatenate([piece[1] for piece in pieces])
    return Y, lam, newton, status, message, jumps


def backbone(model, mode=1, *, amplitude=None, energy=None, harmonics=5, dof=None, method="closed-form",
             max_points=2000, max_step=DEFAULT_MAX_STEP, progress=False, equilibrium=None):
    """Backbone curve of ``mode``: free periodic motions of the conservative system.

    Parameters
    ----------
    model : Model or str
        The model as it is; its excitation and damping parameters are set to zero by the tool.
    mode : int
        1-based number of the linear mode the backbone starts from.
    amplitude : (float, float), optional
        Range (lo, hi) of the first-harmonic amplitude of the reference coordinate (its unit).
    energy : (float, float), optional
        Range of the mean mechanical energy (J) instead.
    harmonics : int
    dof : int or str, optional
        Reference coordinate (default: largest kinetic energy in the linear mode).
    method : {"closed-form", "aft"}
    max_points : int
        Largest number of points per continued segment.
    max_step : float
        Largest arclength step in scaled unknowns.
    progress : bool
    equilibrium : array_like (n,), optional
        Guess of the static equilibrium.

    Returns
    -------
    NonlinearMode
        With ``conservative`` True, frequency and energy along the branch, and the internal
        resonances met (``internal_resonances``).

    Raises
    ------
    InputError
        Bad ranges or mode, no stable equilibrium, singular stiffness, or damping without a
        parameter of its own.
    ConvergenceError
        The continuation failed; ``partial`` holds the backbone computed so far.
    """
    model = load_model(model)
    lam_range, by_energy, top = mode_range(amplitude, energy)
    problem, start, lin, free = mode_problem(model, mode, harmonics=harmonics, dof=dof, conservative=True,
                                             energy=by_energy, method=method, a_scale=top, equilibrium=equilibrium)
    Y, lam, newton, status, message, jumps = _trace(problem, start, lam_range, lin, mode, max_points=max_points,
                                                    max_step=max_step, progress=progress)
    result = build_mode(problem, Y, lam, lin=lin, free=free, mode=mode, model=model, newton_iterations=newton,
                        status=status, message=message)
    found = internal_resonances(result, jumps)
    if found:
        text = "; ".join(f"{r.label} internal resonance with mode {r.mode} at w = {r.omega:.6g} rad/s"
                         + (" (jumped across its tongue)" if r.jumped else "") for r in found)
        message = f"{message}; {text}"
    result.internal_resonances.extend(found)
    object.__setattr__(result, "message", message)
    warn_harmonics(result)
    if status == FAILED:
        raise ConvergenceError(f"backbone of mode {mode} of {model.name}: {message}", partial=result)
    return result


@dataclass(frozen=True)
class CurveBackbones(StatusMixin):
    """The backbones of :func:`backbones_for_curve`; iterates over ``modes``.

    Attributes
    ----------
    modes : tuple of NonlinearMode
        One per mode in the curve's frequency range (a failed backbone as its partial branch).
    messages : tuple of str
        One line per mode skipped or stopped early (the mode, and why).
    """

    modes: tuple = ()
    messages: tuple = ()

    @property
    def status(self) -> int:
        """PARTIAL when some mode was skipped or failed (see ``messages``), else COMPLETE."""
        return PARTIAL if self.messages else COMPLETE

    @property
    def message(self) -> str:
        return "; ".join(self.messages) if self.messages else "complete"

    def __iter__(self):
        return iter(self.modes)

    def __len__(self):
        return len(self.modes)

    def __getitem__(self, i):
        return self.modes[i]


def backbones_for_curve(curve, *, margin=1.05, harmonics=None):
    """Backbones of the modes whose linear frequency lies in the frequency range of a
    frequency-response ``curve``, up to the largest amplitude of the harmonic at w the curve
    reaches in each mode's reference coordinate (times ``margin``).

    Returns
    -------
    CurveBackbones
        The backbones (a failed one contributes its partial branch); a mode of the range that
        is skipped (not excited by the curve) or whose backbone fails is named in ``messages``.
    """
    from qvsym.modal.linear import modes as linear_modes

    lin = linear_modes(curve.model)
    lo, hi = float(np.min(curve.omega)), float(np.max(curve.omega))
    out, messages = [], []
    for j in range(lin.n_modes):
        if not lo <= lin.omega[j] <= hi:
            continue
        ref = lin.dominant_dof(j + 1)
        if curve.subharmonic > curve.harmonics:
            messages.append(f"no backbones: the curve has no harmonic of w (v = {curve.subharmonic} > "
                            f"H = {curve.harmonics})")
            break
        a_max = margin * float(np.max(curve.amplitudes(ref)[:, curve.subharmonic]))   # harmonic of w itself
        if not a_max > 0:
            messages.append(f"mode {j + 1} (w = {lin.omega[j]:.6g} rad/s) skipped: the curve does not excite "
                            f"its reference coordinate at the harmonic of w")
            continue
        try:
            out.append(backbone(curve.model, j + 1, amplitude=(0.0, a_max), harmonics=harmonics or curve.harmonics,
                                method=curve.method))
        except ConvergenceError as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            if exc.partial is not None:
                out.append(exc.partial)
                messages.append(f"mode {j + 1}: backbone stopped early ({first}); its computed part is kept")
            else:
                messages.append(f"mode {j + 1}: no backbone ({first})")
    return CurveBackbones(tuple(out), tuple(messages))
