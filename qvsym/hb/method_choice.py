"""Which harmonic-balance method a model gets: the exact closed form for polynomial models,
the exact piecewise projection for switched-polynomial ones, AFT for the rest.

:func:`choose_method` decides without SymPy when the generated modules exist (the time
module records whether the force is polynomial; the switched-force module whether it is in
the switched class); :func:`system_for` builds the :class:`~qvsym.hb.system.HarmonicSystem`
of the chosen (or requested) method.
"""

from __future__ import annotations

import numpy as np

from qvsym.codegen.loader import load_module
from qvsym.codegen.switched_module import load_switched
from qvsym.errors import InputError
from qvsym.hb.layout import Layout
from qvsym.hb.piecewise import PiecewiseModule
from qvsym.hb.piecewise_compiled import compiled_piecewise
from qvsym.hb.system import HarmonicSystem, harmonic_system

__all__ = ["choose_method", "system_for", "METHODS"]

#: the methods a caller may ask for; "auto" chooses
METHODS = ("auto", "closed-form", "piecewise", "aft")


def choose_method(model):
    """(method, reason): "closed-form" when the force is polynomial, "piecewise" when it is a
    polynomial switched by Max/Min/Heaviside/Abs/sign of polynomial switching functions,
    else "aft" (the reason names the term that needs it)."""
    from qvsym.model.catalog import load_model

    model = load_model(model)
    time = load_module(model)
    if getattr(time, "STATE_DEGREE", None) is not None:
        return "closed-form", "the force is polynomial in the state"
    switched = load_switched(model)
    if not switched.SWITCHED:
        return "aft", f"the force is not a switched polynomial: {switched.REASON}"
    return "piecewise", "the force is a polynomial switched by polynomial switching functions"


def system_for(model, harmonics, subharmonic=1, method="auto", samples=None):
    """The HarmonicSystem of ``model`` by ``method`` (one of :data:`METHODS`)."""
    from qvsym.model.catalog import load_model

    model = load_model(model)
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    if method == "auto":
        method = choose_method(model)[0]
    if method != "piecewise":
        return harmonic_system(model, harmonics, subharmonic, method, samples)
    base = harmonic_system(model, harmonics, subharmonic, "aft", samples)   # checks H, v and the mass
    switched = load_switched(model)
    if not switched.SWITCHED:
        raise InputError(f"model {model.name!r} has no exact piecewise projection ({switched.REASON}); "
                         "use method='aft' (or 'auto')")
    module = PiecewiseModule(base.time, switched, harmonics, subharmonic)
    return HarmonicSystem(model, int(harmonics), int(subharmonic), "piecewise", module, base.time,
                          Layout(tuple(model.coordinates), int(harmonics), int(subharmonic)),
                          np.array(model.parameter_vector(), dtype=float), compiled_piecewise(module))
