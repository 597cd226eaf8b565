"""A model on the road: its road-driven variant, where its wheels are, its static equilibrium
and its linearisation there.

**Road-driven variant** (:func:`road_variant`). A model's prescribed inputs ``[inputs]`` are
expressions in t and w (a harmonic road). To drive them by a sampled profile, the variant
declares every input y as three *parameters* ``y``, ``y_dot``, ``y_ddot`` in place of the
input: its energies, forces and outputs are the same text, now reading the input from the
parameter vector. The variant is generated like any model (into the cache on first use, once);
its generated ``force_and_tangents_into(q, qd, t, w, p, f, K, C)`` is the same compiled
Newmark step, and the road kernel writes the input samples into those parameter slots before
each step (:mod:`qvsym.vehicle.road_kernel`). df/dq and df/dq' are unchanged (the inputs are
not states); df/dp of the input slots are the exact input matrices of the linearisation.

**Wheels** (:func:`wheel_layout`). Each input is a wheel on a track at a distance behind the
front axle. Without ``wheels=``: an input whose name ends in ``_r``, ``_right``, ``_fr`` or
``_rr`` (front right, rear right) runs on the right track, every other input on the left one; the first input of each
track is at the front axle, and the others' distances come from the model's own input
expressions: an input that is the first one of its track delayed by tau at every frequency
(``Y*cos(w*t - w*(a + b)/V)``) is tau V behind it, V the model's parameter ``V``. So the half
car's rear wheel follows its front wheel by the wheelbase a + b without the user writing it.

**Static equilibrium** (:func:`static_equilibrium`): Newton on f(q, 0; y = y(0), y' = 0) = 0
from q = 0 with the exact tangent df/dq.

**Linearisation** (:func:`linearize`): M, K = df/dq, C = df/dq' and the input matrices
df/dy, df/dy' from the generated module (exact), the output rows d(output)/d(q, q', y, y', y'')
by central differences with Richardson extrapolation (relative error about 1e-10; the outputs
are polynomials of low degree).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from qvsym.errors import ConvergenceError, InputError, ModelError

__all__ = ["Wheel", "RoadModel", "road_model", "road_variant", "wheel_layout", "static_equilibrium",
           "Linearization", "linearize", "TRACKS"]

TRACKS = ("left", "right")
SUFFIXES = ("", "_dot", "_ddot")


@dataclass(frozen=True)
class Wheel:
    """One model input as a wheel: the input's name, its track and its distance (m) behind
    the front axle."""

    input: str
    track: str
    offset: float

    def to_json(self):
        return {"input": self.input, "track": self.track, "offset": self.offset}


def road_variant(model):
    """The road-driven variant of ``model`` (module docstring): no inputs, three more
    parameters per input (value 0), name ``<name>-road``."""
    if not model.inputs:
        raise ModelError(f"the model {model.name!r} has no road inputs: declare the base motion under the tire in "
                         "[inputs] (for example y = \"Y*cos(w*t)\") and use it in V and D (kt*(zu - y)**2/2)")
    names = set(model.parameter_names)
    extra = []
    for y in model.input_names:
        for suffix in SUFFIXES:
            if y + suffix in names:
                raise ModelError(f"the model {model.name!r} has a parameter {y + suffix!r}, which its road variant "
                                 f"needs for input {y!r}: rename the parameter")
            extra.append((y + suffix, 0.0))
    return replace(model, name=f"{model.name}-road", parameters=tuple(model.parameters) + tuple(extra), inputs=())


def _track_of(name):
    """Right for names ending in _r, _right, _fr or _rr (front/rear right), else left."""
    tail = name.rsplit("_", 1)[1].lower() if "_" in name else ""
    return "right" if tail in ("r", "right", "fr", "rr") else "left"


def _fundamental(tm, p, i, w):
    """Complex amplitude of the fundamental of input i at frequency w (rad/s)."""
    n = 64
    t = 2 * np.pi / w * np.arange(n) / n
    y = np.asarray(tm.input_values(t, w, p[:, None] * np.ones(n)))[i]
    return 2 * np.mean(y * np.exp(-1j * w * t))


def wheel_layout(model, wheels=None):
    """The :class:`Wheel` of every input of ``model`` (module docstring), in input order.

    ``wheels`` maps input names to ``(track, offset)`` (track "left" or "right", offset in m
    behind the front axle) for inputs whose place is not to be inferred."""
    from qvsym.codegen.loader import time_domain

    wheels = dict(wheels or {})
    unknown = [k for k in wheels if k not in model.input_names]
    if unknown:
        raise InputError(f"wheels names {unknown[0]!r}, which is not an input of {model.name!r} "
                         f"({', '.join(model.input_names) or 'none'})")
    out = {}
    for name, spec in wheels.items():
        try:
            track, offset = spec
            offset = float(offset)
        except (TypeError, ValueError):
            raise InputError(f"wheels[{name!r}] must be (track, offset in m), got {spec!r}") from None
        if track not in TRACKS or not (math.isfinite(offset) and offset >= 0):
            raise InputError(f"wheels[{name!r}]: track must be 'left' or 'right' and the offset >= 0 m, got {spec!r}")
        out[name] = Wheel(name, track, offset)
    todo = [y for y in model.input_names if y not in out]
    if todo:
        out.update(_inferred(model, todo, time_domain(model)))
    return tuple(out[y] for y in model.input_names)


def _inferred(model, names, tm):
    """Wheels of ``names`` from their expressions: the delay of each behind its track's first input."""
    p = np.array(model.parameter_vector(), dtype=float)
    speed = model.params.get("V")
    index = {y: i for i, y in enumerate(model.input_names)}
    first = {}
    out = {}
    w1 = 1e-3
    for y in names:
        track = _track_of(y)
        if track not in first:
            first[track] = y
            out[y] = Wheel(y, track, 0.0)
            continue
        ref = first[track]
        a1, r1 = _fundamental(tm, p, index[y], w1), _fundamental(tm, p, index[ref], w1)
        a2, r2 = _fundamental(tm, p, index[y], 2 * w1), _fundamental(tm, p, index[ref], 2 * w1)
        if min(abs(a1), abs(r1), abs(a2), abs(r2)) <= 1e-300:
            raise ModelError(f"cannot tell where input {y!r} runs from its expression; pass wheels={{'{y}': "
                             "('left', offset_m)}")
        tau = -np.angle(a1 / r1) / w1
        tau2 = -np.angle(a2 / r2) / (2 * w1)
        if abs(tau - tau2) > 1e-6 * max(abs(tau), 1e-3):
            raise ModelError(f"input {y!r} is not the input {ref!r} delayed (its phase is not proportional to the "
                             f"frequency); pass wheels={{'{y}': (track, offset_m)}}")
        if abs(tau) <= 1e-9:
            out[y] = Wheel(y, track, 0.0)
            continue
        if speed is None or not speed > 0:
            raise ModelError(f"input {y!r} follows {ref!r} by {tau:.6g} s at the model's parameters, but the model "
                             "has no positive speed parameter V to turn that into a distance; name the speed V or "
                             f"pass wheels={{'{y}': (track, offset_m)}}")
        if tau < 0:
            raise ModelError(f"input {y!r} runs ahead of {ref!r} ({-tau:.6g} s); declare the front wheel first")
        out[y] = Wheel(y, track, float(tau * speed))
    return out


@dataclass(frozen=True)
class RoadModel:
    """A model prepared for the road: the model, its variant's generated time module, the
    wheels, and the parameter slots of each input.

    Attributes
    ----------
    model, variant : Model
    tm : module
        The variant's generated time-domain module.
    wheels : tuple of Wheel
    slots : ndarray of int, shape (NI, 3)
        Index in the variant's parameter vector of y, y_dot, y_ddot of each input.
    """

    model: object
    variant: object
    tm: object
    wheels: tuple
    slots: np.ndarray

    @property
    def n_inputs(self) -> int:
        return len(self.wheels)

    def parameters(self, params=None):
        """The variant's parameter vector (P,) with the model's values and ``params`` overrides."""
        values = dict(self.variant.parameters)
        for name, value in (params or {}).items():
            if name not in values or name in {y + s for y in self.model.input_names for s in SUFFIXES}:
                raise InputError(f"unknown parameter {name!r}; the model has {', '.join(self.model.parameter_names)}")
            v = float(value)
            if not math.isfinite(v):
                raise InputError(f"parameter {name} must be finite, got {value!r}")
            values[name] = v
        return np.array([values[n] for n in self.variant.parameter_names], dtype=float)


def road_model(model, wheels=None) -> RoadModel:
    """The :class:`RoadModel` of ``model`` (a Model, preset name or .toml path)."""
    from qvsym.codegen.loader import time_domain
    from qvsym.model.catalog import load_model

    model = load_model(model)
    variant = road_variant(model)
    layout = wheel_layout(model, wheels)
    tm = time_domain(variant)
    names = list(variant.parameter_names)
    slots = np.array([[names.index(w.input + s) for s in SUFFIXES] for w in layout], dtype=np.int64)
    return RoadModel(model, variant, tm, layout, slots)


def static_equilibrium(rm, p, y0=None, omega=0.0, tol=1e-12, max_iter=50):
    """The static equilibrium q (n,) of ``rm`` at parameters ``p`` (P,) with the inputs at
    ``y0`` (NI,) (default 0) and at rest: Newton on f(q, 0) = 0 from q = 0."""
    tm, n = rm.tm, rm.model.n_dof
    p = np.array(p, dtype=float)
    if y0 is not None:
        p[rm.slots[:, 0]] = np.asarray(y0, dtype=float)
    q, v = np.zeros(n), np.zeros(n)
    scale = 1.0
    for it in range(max_iter):
        f = np.asarray(tm.force(q, v, 0.0, omega, p), dtype=float)
        K = np.asarray(tm.force_tangents(q, v, 0.0, omega, p)[0], dtype=float).reshape(n, n)
        try:
            dq = np.linalg.solve(K, -f)
        except np.linalg.LinAlgError:
            raise ConvergenceError(f"the static stiffness of {rm.model.name!r} is singular at q = {q.tolist()}: "
                                   "the model has no static equilibrium (a free rigid-body motion?)") from None
        q = q + dq
        scale = max(float(np.max(np.abs(q))), 1e-6)
        if float(np.max(np.abs(dq))) <= tol * scale:
            return q
        if not np.all(np.isfinite(q)):
            break
    raise ConvergenceError(f"Newton on the static equations of {rm.model.name!r} did not converge in {max_iter} "
                           f"iterations (last q = {q.tolist()})")


@dataclass(frozen=True)
class Linearization:
    """The linear model about a static equilibrium q0.

    With dq = q - q0 and the inputs y (m)::

        M dq'' + K dq + C dq' + Fy y + Fyd y' = 0
        o = o0 + Dq dq + Dv dq' + Dy y + Dyd y' + Dydd y''

    Attributes
    ----------
    q0 : ndarray (n,)
    M, K, C : ndarray (n, n)
    Fy, Fyd : ndarray (n, NI)
        df/dy and df/dy' of the inputs (exact).
    o0 : ndarray (NO,)
        The outputs at the equilibrium.
    Dq, Dv : ndarray (NO, n); Dy, Dyd, Dydd : ndarray (NO, NI)
    outputs : tuple of str
    """

    q0: np.ndarray
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    Fy: np.ndarray
    Fyd: np.ndarray
    o0: np.ndarray
    Dq: np.ndarray
    Dv: np.ndarray
    Dy: np.ndarray
    Dyd: np.ndarray
    Dydd: np.ndarray
    outputs: tuple

    def state_matrix(self):
        """A of x' = A x + ..., x = [dq, dq'], shape (2n, 2n)."""
        n = self.M.shape[0]
        Minv = np.linalg.inv(self.M)
        return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ self.C]])

    def eigenvalues(self):
        """Eigenvalues of :meth:`state_matrix` (1/s)."""
        return np.linalg.eigvals(self.state_matrix())

    def natural_frequencies(self):
        """Undamped natural frequencies sqrt(eig(M^-1 K)) / (2 pi) (Hz), ascending."""
        lam = np.linalg.eigvals(np.linalg.solve(self.M, self.K)).real
        return np.sort(np.sqrt(np.maximum(lam, 0.0))) / (2 * np.pi)

    def settling_time(self, decay=1e-3):
        """Time (s) for the slowest free transient to fall to ``decay`` of its start:
        ln(1 / decay) / min(-Re s); inf if a mode is undamped or unstable."""
        sigma = float(np.min(-self.eigenvalues().real))
        return math.log(1.0 / decay) / sigma if sigma > 0 else math.inf


def _output_rows(tm, q0, p, slots, omega):
    """d(outputs)/d(q, q', y, y', y'') at (q0, 0, p) by Richardson-extrapolated central differences."""
    n = q0.shape[0]
    NI = slots.shape[0]
    base = [q0.copy(), np.zeros(n), p.copy()]

    def evaluate(kind, index, h):
        q, v, pp = (a.copy() for a in base)
        target = (q, v, pp)[kind]
        target[index] += h
        return np.asarray(tm.output_values(q, v, 0.0, omega, pp), dtype=float)

    def derivative(kind, index, scale):
        h = 1e-4 * scale
        d1 = (evaluate(kind, index, h) - evaluate(kind, index, -h)) / (2 * h)
        d2 = (evaluate(kind, index, h / 2) - evaluate(kind, index, -h / 2)) / h
        return (4 * d2 - d1) / 3

    scale_q = max(float(np.max(np.abs(q0))), 1e-2)
    Dq = np.stack([derivative(0, i, scale_q) for i in range(n)], axis=1)
    Dv = np.stack([derivative(1, i, 1.0) for i in range(n)], axis=1)
    D = [np.stack([derivative(2, int(slots[j, c]), 1e-2 if c == 0 else 1.0) for j in range(NI)], axis=1)
         for c in range(3)]
    return Dq, Dv, D[0], D[1], D[2]


def linearize(rm, p, q0=None, omega=0.0) -> Linearization:
    """The :class:`Linearization` of ``rm`` at parameters ``p`` about ``q0`` (default its static
    equilibrium with the inputs at 0)."""
    tm, n = rm.tm, rm.model.n_dof
    p = np.array(p, dtype=float)
    p[rm.slots.ravel()] = 0.0
    q0 = static_equilibrium(rm, p, omega=omega) if q0 is None else np.asarray(q0, dtype=float)
    v0 = np.zeros(n)
    M = np.asarray(tm.mass(p), dtype=float).reshape(n, n)
    K, C = (np.asarray(a, dtype=float).reshape(n, n) for a in tm.force_tangents(q0, v0, 0.0, omega, p))
    fp = np.asarray(tm.force_params(q0, v0, 0.0, omega, p), dtype=float).reshape(n, -1)
    names = tuple(rm.model.output_names)
    if names:
        o0 = np.asarray(tm.output_values(q0, v0, 0.0, omega, p), dtype=float).reshape(-1)
        Dq, Dv, Dy, Dyd, Dydd = _output_rows(tm, q0, p, rm.slots, omega)
    else:
        NI = rm.n_inputs
        o0, Dq, Dv = np.zeros(0), np.zeros((0, n)), np.zeros((0, n))
        Dy = Dyd = Dydd = np.zeros((0, NI))
    return Linearization(q0=q0, M=M, K=K, C=C, Fy=fp[:, rm.slots[:, 0]], Fyd=fp[:, rm.slots[:, 1]], o0=o0,
                         Dq=Dq, Dv=Dv, Dy=Dy, Dyd=Dyd, Dydd=Dydd, outputs=names)
