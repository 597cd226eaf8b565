"""Which harmonic-balance method a model gets: the exact closed form for polynomial models,
the exact piecewise projection for switched-polynomial ones, AFT for the rest.

:func:`choose_method` decides without SymPy when the generated modules exist (the time
module records whether the force is polynomial; the switched-force module whether it is in
the switched class). :func:`~qvsym.hb.system.harmonic_system` calls it for ``method="auto"``,
the default of every front door, so a user never has to name a method.
"""

from __future__ import annotations

from qvsym.codegen.loader import load_module
from qvsym.codegen.switched_module import load_switched
from qvsym.errors import InputError

__all__ = ["choose_method", "normal_method", "METHODS"]

#: the methods a caller may ask for; "auto" chooses
METHODS = ("auto", "closed-form", "piecewise", "aft")
_ALIASES = {"closed_form": "closed-form", "closed": "closed-form", "exact": "closed-form"}


def normal_method(method):
    """``method`` spelled as in :data:`METHODS`; InputError for an unknown one."""
    method = _ALIASES.get(method, method)
    if method not in METHODS:
        raise InputError(f"unknown method {method!r}: use one of {', '.join(map(repr, METHODS))} ('auto' chooses)")
    return method


def choose_method(model, time=None):
    """(method, reason): "closed-form" when the force is polynomial, "piecewise" when it is a
    polynomial switched by Max/Min/Heaviside/Abs/sign of polynomial switching functions,
    else "aft" (the reason names the term that needs it). ``time`` is the model's time
    module when the caller has it already."""
    from qvsym.model.catalog import load_model

    model = load_model(model)
    time = time or load_module(model)
    if getattr(time, "STATE_DEGREE", None) is not None:
        return "closed-form", "the force is polynomial in the state"
    switched = load_switched(model)
    if not switched.SWITCHED:
        return "aft", f"AFT: the force is not a switched polynomial ({switched.REASON})"
    return "piecewise", ("exact piecewise projection: the force is a polynomial switched by polynomial "
                         "switching functions")
