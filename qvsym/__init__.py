"""qvsym: nonlinear vibration of vehicle suspensions, symbolic to numeric.

Declare a model once (:func:`load_model`, :class:`Model`); SymPy derives its equations of
motion and the exact closed-form IHBM residuals and Jacobians, written as numpy modules
into ``generated/``; the solvers use them::

    import qvsym
    model = qvsym.load_model("quarter-vehicle").with_params(c1=400.0)
    hs = qvsym.harmonic_system(model, harmonics=5)
    R = hs.residual(Q, omega); J_Q, J_w = hs.jacobian(Q, omega)

Public names are imported lazily, so ``import qvsym`` is cheap and the solve-only path never
imports SymPy.
"""

__version__ = "0.1.0"

_EXPORTS = {
    "Model": "qvsym.model",
    "load_model": "qvsym.model",
    "model_from_toml": "qvsym.model",
    "model_to_toml": "qvsym.model",
    "PRESETS": "qvsym.presets",
    "derive_equations": "qvsym.eom",
    "harmonic_system": "qvsym.harmonic",
    "HarmonicSystem": "qvsym.harmonic",
    "time_domain": "qvsym.harmonic",
    "Layout": "qvsym.layout",
    "generate": "qvsym.codegen",
    "nondimensionalize": "qvsym.nondimensional",
    "frc": "qvsym.continuation",
    "Curve": "qvsym.curve",
    "simulate": "qvsym.newmark",
    "Simulation": "qvsym.newmark",
    "classify": "qvsym.classify",
    "bifurcation_diagram": "qvsym.bifurcation",
    "QvsymError": "qvsym.errors",
    "InputError": "qvsym.errors",
    "ModelError": "qvsym.errors",
    "GenerationError": "qvsym.errors",
    "ConvergenceError": "qvsym.errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name):
    mod = _EXPORTS.get(name)
    if mod is None:
        raise AttributeError(f"module 'qvsym' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
