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
    "Model": "qvsym.model.core",
    "load_model": "qvsym.model.catalog",
    "model_from_toml": "qvsym.model.toml_format",
    "model_to_toml": "qvsym.model.toml_format",
    "PRESETS": "qvsym.model.presets",
    "Element": "qvsym.model.elements",
    "bump_stop": "qvsym.model.elements",
    "rebound_stop": "qvsym.model.elements",
    "assistant_spring": "qvsym.model.elements",
    "asymmetric_damper": "qvsym.model.elements",
    "blow_off_damper": "qvsym.model.elements",
    "tyre": "qvsym.model.elements",
    "with_elements": "qvsym.model.elements",
    "derive_equations": "qvsym.model.eom",
    "nondimensionalize": "qvsym.model.nondimensional",
    "generate": "qvsym.codegen.writer",
    "time_domain": "qvsym.codegen.loader",
    "harmonic_system": "qvsym.hb.system",
    "HarmonicSystem": "qvsym.hb.system",
    "Layout": "qvsym.hb.layout",
    "frc": "qvsym.steady_states.complete",   # hb.frc.frc, and complete_frc with complete=True
    "continue_parameter": "qvsym.steady_states.complete",   # hb.frc.continue_parameter, complete_parameter with complete=True
    "Curve": "qvsym.hb.curve",
    "Bifurcation": "qvsym.hb.curve",
    "switch_to_period_doubled": "qvsym.hb.switching",
    "loci": "qvsym.locus.loci",
    "tori": "qvsym.quasiperiodic.neimark_sacker",
    "two_tone_response": "qvsym.quasiperiodic.forced",
    "Torus": "qvsym.quasiperiodic.solution",
    "solutions": "qvsym.steady_states.states",
    "SteadyStates": "qvsym.steady_states.states",
    "complete_frc": "qvsym.steady_states.complete",
    "complete_parameter": "qvsym.steady_states.complete",
    "CompleteResponse": "qvsym.steady_states.complete",
    "simulate": "qvsym.time.newmark",
    "integrate": "qvsym.time.newmark",
    "Simulation": "qvsym.time.newmark",
    "classify": "qvsym.dynamics.classify",
    "Classification": "qvsym.dynamics.classify",
    "ClassifySettings": "qvsym.dynamics.classify",
    "lyapunov_spectrum": "qvsym.dynamics.lyapunov",
    "bifurcation_diagram": "qvsym.dynamics.diagram",
    "BifurcationDiagram": "qvsym.dynamics.diagram",
    "basins_of_attraction": "qvsym.dynamics.basins",
    "verify": "qvsym.studies.verify",
    "verify_torus": "qvsym.studies.verify_torus",
    "frc_family": "qvsym.studies.family",
    "reproduce": "qvsym.studies.reproduce",
    "modes": "qvsym.modal.linear",
    "backbone": "qvsym.modal.backbone",
    "nonlinear_mode": "qvsym.modal.nonlinear",
    "RoadProfile": "qvsym.road.profile",
    "RoadPSD": "qvsym.road.iso8608",
    "road_response": "qvsym.vehicle.road_response",
    "RoadResponse": "qvsym.vehicle.road_response",
    "road_spectral": "qvsym.vehicle.road_spectral",
    "RoadSpectrum": "qvsym.vehicle.road_spectral",
    "road_grid": "qvsym.vehicle.road_study",
    "hump_train_model": "qvsym.vehicle.hump_train",
    "full_car_7dof": "qvsym.vehicle.full_car",
    "RoadGrid": "qvsym.vehicle.road_study",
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
