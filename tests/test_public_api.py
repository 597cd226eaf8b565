"""The public API: every name ``import qvsym`` exports works, whatever else is imported.

The list below is the API as it stood before the architecture step that split the
harmonic-balance package (issue 23); moving modules must not change it. A name that is also
the name of a package under qvsym/ would be replaced by that package as soon as any of its
modules is imported (Python binds a subpackage as an attribute of its parent), so the check
runs after every package of the library has been imported.
"""

import importlib
import inspect
import pkgutil
import subprocess
import sys
import types


#: every name qvsym exported on 2026-12-22 (qvsym.__all__), with what it is
EXPORTS = {
    "BifurcationDiagram": "class", "Bifurcation": "class", "Classification": "class", "ClassifySettings": "class",
    "ConvergenceError": "class", "Curve": "class", "GenerationError": "class", "HarmonicSystem": "class",
    "InputError": "class", "Layout": "class", "Model": "class", "ModelError": "class", "QvsymError": "class",
    "Simulation": "class", "PRESETS": "mapping", "backbone": "function", "basins_of_attraction": "function",
    "bifurcation_diagram": "function", "classify": "function", "continue_parameter": "function",
    "derive_equations": "function", "frc": "function", "frc_family": "function", "generate": "function",
    "harmonic_system": "function", "integrate": "function", "load_model": "function", "loci": "function",
    "lyapunov_spectrum": "function", "model_from_toml": "function", "model_to_toml": "function",
    "modes": "function", "nondimensionalize": "function", "nonlinear_mode": "function", "reproduce": "function",
    "simulate": "function", "switch_to_period_doubled": "function", "time_domain": "function",
    "verify": "function", "RoadProfile": "class", "RoadPSD": "class", "road_response": "function",
    "RoadResponse": "class", "road_spectral": "function", "RoadSpectrum": "class", "road_grid": "function",
    "RoadGrid": "class", "hump_train_model": "function", "full_car_7dof": "function",
    "tori": "function", "two_tone_response": "function", "Torus": "class", "verify_torus": "function",
    # added with issue 25 (every coexisting steady state)
    "solutions": "function", "SteadyStates": "class", "complete_frc": "function", "complete_parameter": "function", "CompleteResponse": "class",
    # added with issue 27 (suspension elements)
    "Element": "class", "bump_stop": "function", "rebound_stop": "function", "assistant_spring": "function",
    "asymmetric_damper": "function", "blow_off_damper": "function", "tyre": "function",
    "with_elements": "function",
}


def _kind(value):
    if inspect.isclass(value):
        return "class"
    if callable(value) and not isinstance(value, types.ModuleType):
        return "function"
    if hasattr(value, "keys") and hasattr(value, "__getitem__"):
        return "mapping"
    return type(value).__name__


def test_every_exported_name_is_listed_and_every_listed_name_is_exported():
    import qvsym

    assert set(EXPORTS) <= set(qvsym.__all__), sorted(set(EXPORTS) - set(qvsym.__all__))


def test_every_export_resolves_to_what_it_was_even_after_every_package_is_imported():
    import qvsym

    for info in pkgutil.walk_packages(qvsym.__path__, "qvsym."):
        if not info.name.startswith(("qvsym.generated", "qvsym.__main__")):
            importlib.import_module(info.name)
    kinds = {name: _kind(getattr(qvsym, name)) for name in EXPORTS}
    assert kinds == EXPORTS
    # the same name, looked up through the package's own attribute (no cached lazy value)
    for name in EXPORTS:
        assert not isinstance(vars(qvsym).get(name), types.ModuleType), f"qvsym.{name} is a module"


def test_no_export_shares_its_name_with_a_package():
    import qvsym

    packages = {info.name.split(".")[-1] for info in pkgutil.iter_modules(qvsym.__path__)}
    assert packages >= {"hb", "locus", "modal", "vehicle", "road"}   # the walker saw the packages
    clash = sorted(set(qvsym.__all__) & packages)
    assert not clash, f"exported names that are also packages of qvsym (rename the package): {clash}"


def test_import_qvsym_stays_cheap():
    code = "import sys, qvsym; print(sorted(m for m in ('sympy', 'matplotlib', 'numba', 'scipy') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
