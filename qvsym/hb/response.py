"""Response quantities of periodic solutions: outputs, inputs and coordinates as harmonics,
transmissibility, and the linear frequency response.

A :class:`Response` holds the harmonics of one quantity (a declared output such as a tire
force, a prescribed input such as the road, or a coordinate) at every point of a result: a
frequency-response curve, the points of a verification or the trajectories of a Newmark run.
Its layout is that of one coordinate of the ansatz, theta = w t / v::

    O(theta) = O0 + sum_{k=1..H} Oc_k cos(k theta) + Os_k sin(k theta)

so the RMS over a period is exact from the harmonics (Parseval):
rms^2 = O0^2 + sum_k (Oc_k^2 + Os_k^2) / 2.

The transmissibility of an output O with respect to an input y is the ratio of their complex
fundamental amplitudes (Oc_v - i Os_v) / (yc_v - i ys_v) at the exciter frequency (harmonic v
of theta); for a linear model it is the frequency response function.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from qvsym.errors import InputError
from qvsym.hb.layout import Layout

__all__ = ["Response", "response_harmonics", "curve_response", "simulation_response", "linear_response",
           "linear_curve_response", "transmissibility", "default_reference"]


@dataclass(frozen=True, eq=False)
class Response:
    """Harmonics of one response quantity at the points of a result.

    Attributes
    ----------
    name : str
        The output, input or coordinate name.
    kind : str
        ``"output"``, ``"input"`` or ``"coordinate"``.
    unit : str
        Its unit (from the model's ``[units]``; m or rad for a coordinate).
    omega : ndarray, shape (M,)
        Exciter frequency at each point (rad/s).
    coefficients : ndarray, shape (2H + 1, M)
        [O0, Oc1, Os1, ..., OcH, OsH] of theta = w t / v at each point.
    harmonics, subharmonic : int
        H and v.
    stable : ndarray of bool, shape (M,), optional
        Stability of the solution at each point (None when not known).
    """

    name: str
    kind: str
    unit: str
    omega: np.ndarray
    coefficients: np.ndarray = field(repr=False)
    harmonics: int
    subharmonic: int = 1
    stable: np.ndarray | None = field(default=None, repr=False)

    def __len__(self):
        return int(np.size(self.omega))

    def amplitudes(self):
        """Amplitudes of harmonics k = 0..H, shape (M, H + 1), points first like
        :meth:`qvsym.hb.curve.Curve.amplitudes`: |O0| and sqrt(Oc_k^2 + Os_k^2)."""
        c = np.asarray(self.coefficients, dtype=float)
        return np.vstack([np.abs(c[0])[None], np.hypot(c[1::2], c[2::2])]).T

    def phasor(self, k=None):
        """Complex amplitude Oc_k - i Os_k of harmonic k (default v, the exciter frequency),
        shape (M,): O contains Re(phasor exp(i k theta))."""
        k = self.subharmonic if k is None else int(k)
        if not 1 <= k <= self.harmonics:
            raise InputError(f"harmonic {k} is outside 1..{self.harmonics}")
        return self.coefficients[2 * k - 1] - 1j * self.coefficients[2 * k]

    def frequencies(self):
        """Frequency of each harmonic k = 0..H at every point (Hz), shape (H + 1, M)."""
        k = np.arange(self.harmonics + 1)[:, None]
        return k * np.asarray(self.omega)[None, :] / (2 * np.pi * self.subharmonic)

    def rms(self):
        """Root mean square over a period, exact from the harmonics (Parseval), shape (M,)."""
        c = np.asarray(self.coefficients, dtype=float)
        return np.sqrt(c[0] ** 2 + 0.5 * np.sum(c[1:] ** 2, axis=0))

    def max_abs(self, samples=256):
        """max over a period of |O(t)|, shape (M,): the largest of ``samples`` equispaced
        values, refined by Newton steps on dO/dtheta = 0."""
        layout = Layout((self.name,), self.harmonics, self.subharmonic)
        c = np.asarray(self.coefficients, dtype=float)
        theta = 2 * np.pi * np.arange(samples) / samples
        values = np.abs(layout.basis(theta)[0] @ c)
        best = values.max(axis=0)
        th = theta[np.argmax(values, axis=0)]
        for _ in range(4):
            _, dE, ddE = layout.basis(th)
            d1, d2 = np.einsum("mk,km->m", dE, c), np.einsum("mk,km->m", ddE, c)
            th = np.where(d2 != 0, th - d1 / np.where(d2 != 0, d2, 1.0), th)
        refined = np.abs(np.einsum("mk,km->m", layout.basis(th)[0], c))
        return np.maximum(best, np.where(np.isfinite(refined), refined, 0.0))

    def time_signal(self, index=0, samples=256):
        """(t (s), O(t)) over one period 2 pi v / w at point ``index``, each of shape (samples,)."""
        layout = Layout((self.name,), self.harmonics, self.subharmonic)
        theta = 2 * np.pi * np.arange(samples) / samples
        values = layout.synthesize(self.coefficients[:, index], theta)[0]
        return theta * self.subharmonic / float(self.omega[index]), values

    def to_json(self):
        """Plain data: name, unit, omega, amplitudes (M x (H + 1)), rms, max_abs."""
        return {"name": self.name, "kind": self.kind, "unit": self.unit,
                "omega": np.asarray(self.omega).tolist(), "harmonics": self.amplitudes().tolist(),
                "rms": self.rms().tolist(), "max_abs": self.max_abs().tolist()}


def response_harmonics(model, layout, evaluator, name, Q, omega, params):
    """Harmonics of quantity ``name`` for solutions Q (N, *B) at ``omega``: (kind,
    coefficients of shape (2H + 1, *B)).

    ``evaluator`` provides ``output_harmonics(Q, w, p)``, ``input_harmonics(w, p)`` and the
    names ``OUTPUTS``, ``INPUTS`` (a closed-form module or
    :class:`~qvsym.hb.outputs.AFTResponses`); ``params`` has shape (P,) or (P, *B). ``name``
    is an output, an input or a coordinate of ``model``; anything else is an InputError
    listing them."""
    outputs, inputs = tuple(evaluator.OUTPUTS), tuple(evaluator.INPUTS)
    if name in outputs:
        return "output", evaluator.output_harmonics(Q, omega, params)[outputs.index(name)]
    if name in inputs:
        return "input", evaluator.input_harmonics(omega, params)[inputs.index(name)]
    if name in model.coordinates:
        return "coordinate", layout.blocks(Q)[:, layout.dof(name)]
    known = list(outputs) + list(inputs) + list(model.coordinates)
    raise InputError(f"unknown output {name!r}; the model {model.name!r} has {', '.join(known)}")


def _curve_params(curve):
    """Parameters at every point, shape (P,) or, for a parameter continuation, (P, M)."""
    if curve.parameter is None:
        return np.array(curve.model.parameter_vector(), dtype=float)
    return np.array([curve.params_at(k) for k in range(len(curve))]).T


def curve_response(curve, name, at="points") -> Response:
    """The :class:`Response` of output, input or coordinate ``name`` along ``curve``
    (``at="points"``), or at its located bifurcations (``at="bifurcations"``)."""
    from qvsym.hb.system import harmonic_system

    system = harmonic_system(curve.model, curve.harmonics, curve.subharmonic, curve.method)
    if at == "points":
        omega, Q, params, stable = np.asarray(curve.omega, dtype=float), curve.Q, _curve_params(curve), curve.stable
    elif at == "bifurcations":
        bifs = curve.bifurcations
        omega = np.array([b.omega for b in bifs], dtype=float)
        Q = np.array([b.Q for b in bifs]).reshape(len(bifs), curve.layout.size).T
        params = np.array(curve.model.parameter_vector(), dtype=float)
        if curve.parameter is not None:   # the continued parameter takes the bifurcation's value
            params = np.repeat(params[:, None], len(bifs), axis=1)
            params[curve.model.parameter_names.index(curve.parameter)] = [b.value for b in bifs]
        stable = None
    else:
        raise InputError(f"at={at!r}: use 'points' or 'bifurcations'")
    kind, coef = response_harmonics(curve.model, curve.layout, system.responses(), name, Q, omega, params)
    coef = np.array(np.broadcast_to(coef, (coef.shape[0], omega.size)))
    return Response(name, kind, curve.model.unit_of(name), omega, coef, curve.harmonics, curve.subharmonic,
                    None if stable is None else np.asarray(stable, dtype=bool))


def linear_curve_response(model, name, omega, harmonics=1, subharmonic=1, method="closed-form",
                          samples=None) -> Response:
    """The :class:`Response` of ``name`` for the model linearized at rest (:func:`linear_response`)
    at frequencies ``omega`` (rad/s): the linear FRF to draw beside a nonlinear curve.
    ``method`` and ``samples`` as in :func:`~qvsym.hb.system.harmonic_system` (give the
    curve's: a model without a closed form needs ``"aft"``)."""
    from qvsym.hb.system import harmonic_system

    system = harmonic_system(model, harmonics, subharmonic, method, samples)
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    Q = linear_response(system, omega)
    kind, coef = response_harmonics(system.model, system.layout, system.responses(), name, Q, omega, system.params)
    coef = np.array(np.broadcast_to(coef, (coef.shape[0], omega.size)))
    return Response(name, kind, system.model.unit_of(name), omega, coef, harmonics, subharmonic,
                    np.ones(omega.size, dtype=bool))


def simulation_response(sim, name) -> Response:
    """The :class:`Response` of ``name`` for every trajectory of a Newmark run, from its
    steady-state Fourier coefficients (``sim.coefficients``, the IHBM layout with
    H = ``max_harmonic``): the outputs are evaluated by AFT on the truncated signal, so they
    are exact for polynomial outputs of that signal (post-processing, no new integration)."""
    from qvsym.codegen.loader import time_domain
    from qvsym.hb.outputs import AFTResponses

    coef = np.asarray(sim.coefficients, dtype=float)          # (n, 2H + 1, B)
    H = (coef.shape[1] - 1) // 2
    layout = Layout(tuple(sim.model.coordinates), H, sim.subharmonic)
    Q = np.swapaxes(coef, 0, 1).reshape(layout.size, -1)      # blocks [Q0 (n), Qc1 (n), ...]
    evaluator = AFTResponses(time_domain(sim.model), H, sim.subharmonic)
    kind, c = response_harmonics(sim.model, layout, evaluator, name, Q, sim.omega, sim.params)
    return Response(name, kind, sim.model.unit_of(name), np.asarray(sim.omega, dtype=float),
                    np.array(np.broadcast_to(c, (c.shape[0], sim.omega.size))), H, sim.subharmonic)


def linear_response(system, omega, params=None):
    """The harmonic-balance solution of the model linearized at rest, Q (N, M), at ``omega``.

    R is polynomial in Q, so R(Q) = R(0) + dR/dQ(0) Q + (higher order); one Newton step from
    Q = 0, Q = -dR/dQ(0)^-1 R(0), is the exact solution of the linearized equations, which for
    a linear model is its exact steady state (its frequency response function at every
    harmonic of the forcing)."""
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    Q0 = np.zeros((system.size, omega.size))
    R, J, _ = system.residual_jacobian(Q0, omega, params)
    try:
        dQ = np.linalg.solve(np.moveaxis(J, -1, 0), np.moveaxis(R, -1, 0)[..., None])[..., 0]
    except np.linalg.LinAlgError:
        raise InputError("the linearization at rest is singular at one of the frequencies "
                         "(an undamped resonance or a rigid-body mode): move the frequencies") from None
    return -dQ.T


def transmissibility(output: Response, reference: Response, harmonic=None):
    """Complex ratio of the fundamental amplitudes output / reference at every point, shape (M,).

    ``harmonic`` (default v, the exciter frequency) selects the harmonic of theta; the
    magnitude is the transmissibility (or the FRF gain, in the output's unit per the
    reference's), the angle the phase lag."""
    if len(output) != len(reference):
        raise InputError("output and reference responses have different numbers of points")
    den = reference.phasor(harmonic)
    if np.any(np.abs(den) == 0):
        raise InputError(f"the reference {reference.name!r} has no component at that harmonic")
    return output.phasor(harmonic) / den


def default_reference(model, output=None):
    """The quantity a transmissibility of ``output`` is taken against: the model's first
    input (a road-driven model), or None for a model without inputs (then the FRF of the
    output itself is drawn)."""
    return model.input_names[0] if model.input_names else None
