"""The harmonic-balance system R(Q, w; p) = 0 of a model, bound to its parameter values.

``harmonic_system(model, harmonics, subharmonic=1, method="auto")`` loads the model's
generated closed-form module (generating it on first use for a user model), or the exact
piecewise projection of a switched-polynomial force (:mod:`qvsym.piecewise`), or builds the
AFT equivalent; "auto" picks the first that applies (:mod:`qvsym.hb.method_choice`). No
SymPy is imported when fresh generated modules exist.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from qvsym.codegen.loader import load_module
from qvsym.codegen.switched_module import load_switched
from qvsym.errors import GenerationError, InputError
from qvsym.hb.aft import AFTModule
from qvsym.hb.compiled import compiled_module
from qvsym.hb.layout import Layout
from qvsym.hb.method_choice import choose_method, normal_method
from qvsym.hb.outputs import AFTResponses, response_names
from qvsym.piecewise.compiled import compiled_piecewise
from qvsym.piecewise.projection import PiecewiseModule

__all__ = ["HarmonicSystem", "harmonic_system"]


@dataclass(frozen=True)
class HarmonicSystem:
    """R(Q, w) = 0 for one model at fixed parameter values.

    Attributes
    ----------
    model : Model
    harmonics, subharmonic : int
        H and v of the ansatz q(theta), theta = w t / v.
    method : str
        ``"closed-form"`` (generated exact module), ``"piecewise"`` (exact projection of a
        switched polynomial force, :class:`~qvsym.piecewise.projection.PiecewiseModule`)
        or ``"aft"``.
    module : module, PiecewiseModule or AFTModule
        Provides residual, jacobian, residual_jacobian, jacobian_params, velocity_jacobian.
    time : module
        The model's generated time-domain functions (mass, force, tangents).
    layout : Layout
        Maps (DOF, harmonic, cos/sin) to the index of Q.
    params : ndarray, shape (P,)
        Parameter values in the order ``model.parameter_names``.
    compiled : CompiledHarmonic, CompiledPiecewise or None
        Machine code of the closed form (:mod:`qvsym.hb.compiled`) or of the piecewise
        projection (:mod:`qvsym.piecewise.compiled`), used by every method when it
        compiled; None for AFT or where it does not (the numpy module is used).
    method_reason : str
        Why this method (for ``method="auto"``: what the choice saw in the force).

    All methods take Q of shape (N, *B) and omega (rad/s) scalar or of shape (*B); an
    optional ``params`` of shape (P,) or (P, *B) overrides the bound values.
    """

    model: object
    harmonics: int
    subharmonic: int
    method: str
    module: object = field(repr=False)
    time: object = field(repr=False)
    layout: Layout = field(repr=False)
    params: np.ndarray = field(repr=False)
    compiled: object = field(default=None, repr=False, compare=False)
    method_reason: str = field(default="requested", repr=False, compare=False)

    @property
    def size(self) -> int:
        """N = n (2H + 1), the number of unknowns."""
        return self.layout.size

    def _function(self, name):
        c = self.compiled
        if c is not None and c.usable(name):
            return getattr(c, name)
        return getattr(self.module, name)

    def _p(self, params):
        return self.params if params is None else np.asarray(params, dtype=float)

    def residual(self, Q, omega, params=None):
        """R, shape (N, *B)."""
        return self._function("residual")(Q, omega, self._p(params))

    def jacobian(self, Q, omega, params=None):
        """(dR/dQ of shape (N, N, *B), dR/dw of shape (N, *B))."""
        return self._function("jacobian")(Q, omega, self._p(params))

    def residual_jacobian(self, Q, omega, params=None):
        """(R, dR/dQ, dR/dw) in one evaluation."""
        return self._function("residual_jacobian")(Q, omega, self._p(params))

    def jacobian_params(self, Q, omega, params=None):
        """dR/dp, shape (N, P, *B), columns in ``model.parameter_names`` order."""
        return self._function("jacobian_params")(Q, omega, self._p(params))

    def velocity_jacobian(self, Q, omega, params=None):
        """Projection of df/dq' times the basis, shape (N, N, *B) (Hill's method)."""
        return self._function("velocity_jacobian")(Q, omega, self._p(params))

    def mass(self, params=None):
        """Mass matrix, shape (n, n)."""
        return self.time.mass(self._p(params))

    @property
    def output_names(self) -> tuple:
        """Names of the model's outputs (``model.output_names``)."""
        return response_names(self.time)[0]

    @property
    def input_names(self) -> tuple:
        """Names of the model's prescribed inputs (``model.input_names``)."""
        return response_names(self.time)[1]

    def responses(self):
        """The evaluator of output and input harmonics: the closed-form module when it has
        them, else :class:`~qvsym.hb.outputs.AFTResponses` (non-polynomial outputs, AFT)."""
        if hasattr(self.module, "output_harmonics"):
            return self.module
        aft = AFTResponses(self.time, self.harmonics, self.subharmonic)
        more = int(getattr(self.module, "samples", 0) or 0)
        return AFTResponses(self.time, self.harmonics, self.subharmonic, more) if more > aft.samples else aft

    def output_harmonics(self, Q, omega, params=None):
        """Harmonics of every output, shape (n_outputs, 2H + 1, *B), per output in the layout
        [O0, Oc1, Os1, ..., OcH, OsH] of theta = w t / v (units of the output)."""
        return self.responses().output_harmonics(Q, omega, self._p(params))

    def input_harmonics(self, omega, params=None):
        """Harmonics of every prescribed input, shape (n_inputs, 2H + 1, *B)."""
        return self.responses().input_harmonics(omega, self._p(params))

    def with_params(self, **values) -> "HarmonicSystem":
        """The same system with some parameter values replaced (no regeneration)."""
        model = self.model.with_params(**values)
        return replace(self, model=model, params=np.array(model.parameter_vector()))

    def time_signal(self, Q, omega, samples=256, dof=None):
        """q(t) over one period 2 pi v / w at ``samples`` points: (t, q) with q of shape
        (n, samples, *B), or (samples, *B) for one ``dof``."""
        theta = 2 * np.pi * np.arange(samples) / samples
        q = self.layout.synthesize(Q, theta)
        t = theta * self.subharmonic / np.asarray(omega, dtype=float)[..., None] if np.ndim(omega) else \
            theta * self.subharmonic / float(omega)
        if dof is not None:
            q = q[self.layout.dof(dof)]
        return t, q


def _check_harmonics(harmonics, subharmonic):
    if isinstance(harmonics, bool) or not isinstance(harmonics, (int, np.integer)) or harmonics < 1:
        raise InputError(f"harmonics must be an integer of at least 1, got {harmonics!r}")
    if isinstance(subharmonic, bool) or not isinstance(subharmonic, (int, np.integer)) or subharmonic < 1:
        raise InputError(f"subharmonic order must be an integer of at least 1, got {subharmonic!r}")
    if harmonics > 64:
        raise InputError(f"harmonics = {harmonics} is above the supported 64; use fewer harmonics")


def harmonic_system(model, harmonics, subharmonic=1, method="auto", samples=None) -> HarmonicSystem:
    """The harmonic-balance system of ``model`` with H = ``harmonics``, v = ``subharmonic``.

    ``method`` is ``"auto"`` (the default: the first of the next three that applies),
    ``"closed-form"`` (exact generated module; refuses non-polynomial terms with a message
    that points to the other methods), ``"piecewise"`` (exact projection of forces switched
    by Max, Min, Heaviside, Abs, sign of polynomials: stops, clearances, lift-off) or
    ``"aft"`` (FFT-based, any term; ``samples`` phases per period, exact for polynomials by
    default). The system's ``method`` and ``method_reason`` say what was used and why.
    """
    from qvsym.model.catalog import load_model

    model = load_model(model)
    _check_harmonics(harmonics, subharmonic)
    time = load_module(model)
    params = np.array(model.parameter_vector(), dtype=float)
    M = np.atleast_2d(time.mass(params))
    if not np.all(np.isfinite(M)) or np.linalg.eigvalsh((M + M.T) / 2).min() <= 0:
        raise InputError(f"the mass matrix {M.tolist()} is not positive definite: masses must be positive")
    method, reason = normal_method(method), "requested"
    if method == "auto":
        method, reason = choose_method(model, time)
    layout = Layout(tuple(model.coordinates), int(harmonics), int(subharmonic))
    compiled = None
    if method == "closed-form":
        if getattr(time, "STATE_DEGREE", 0) is None:
            raise GenerationError(
                f"model {model.name!r} has non-polynomial terms with no closed-form projection; use method='auto' "
                "(the exact piecewise projection where it applies) or method='aft'"
            )
        module = load_module(model, harmonics, subharmonic)
        compiled = compiled_module(module)
    elif method == "piecewise":
        switched = load_switched(model)
        if not switched.SWITCHED:
            raise InputError(f"model {model.name!r} has no exact piecewise projection ({switched.REASON}); "
                             "use method='auto' or 'aft'")
        module = PiecewiseModule(time, switched, layout)
        compiled = compiled_piecewise(module)
    else:
        module = AFTModule(time, harmonics, subharmonic, samples)
    return HarmonicSystem(model, int(harmonics), int(subharmonic), method, module, time, layout, params, compiled,
                          reason)
