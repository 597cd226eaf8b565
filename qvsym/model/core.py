"""Model declaration: coordinates, parameters, energies and generalized forces.

A :class:`Model` is an immutable, hashable description of a mechanical system

    M q'' + f(q, q', t, w; p) = 0

given by its kinetic energy T (quadratic in the velocities, constant mass matrix), potential
energy V, Rayleigh-type dissipation function D (generalized damping force dD/dq') and
generalized forces Q(q, q', t, w). Expressions are kept as text: this module does not import
SymPy, so a solve-only user who loads a preset pays no SymPy start-up cost. The symbolic
checks live in :mod:`qvsym.model.parse` and run when a model file is loaded and whenever
equations are derived.

Symbols available in expressions: the coordinates, their velocities ``<q>_dot``, the
parameters, time ``t`` (s) and the exciter frequency ``w`` (rad/s). A model may also declare
prescribed inputs (base motions such as a road profile under a tire, known periodic
functions of w t, named ``y`` with rate ``y_dot``) that the potential energy, the
dissipation function and the forces may use, and outputs (response quantities such as a
suspension travel, a tire force or a body acceleration) written in the coordinates,
velocities, accelerations ``<q>_ddot`` and inputs.
"""

from __future__ import annotations

import hashlib
import json
import keyword
import math
import re
from dataclasses import dataclass, field, replace

from qvsym.errors import ModelError

__all__ = ["Model", "RESERVED"]

_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
#: coordinate names taken as angles (rad) in labels; any other coordinate is a length (m)
ANGLE_COORDINATES = ("th", "theta", "phi", "psi", "alpha")
RESERVED = frozenset({"t", "w", "pi", "E", "I", "oo", "nan", "zoo", "numpy", "math", "functools"})


@dataclass(frozen=True)
class Model:
    """A nonlinear vibration model.

    Parameters
    ----------
    name : str
        Model name; also the stem of its generated modules (``-`` becomes ``_``).
    coordinates : tuple of str
        Generalized coordinates q_i (SI units, m or rad). Velocities are ``<q>_dot``.
    parameters : tuple of (str, float)
        Parameter names in argument order, with default values (SI).
    kinetic, potential, dissipation : str
        T (J), V (J) and the Rayleigh function D (W/2 for linear damping); the generalized
        damping force is dD/dq'.
    forces : tuple of (str, str)
        Generalized force on each listed coordinate (N or N m), periodic in w t.
    description : str
        Free text (equation, meaning of parameters, sources). Not part of the fingerprint.
    units : tuple of (str, str)
        Optional unit of each parameter, input or output, for reports and figures. Not part
        of the fingerprint.
    inputs : tuple of (str, str)
        Prescribed inputs (base motions), name and expression in the parameters, ``t`` and
        ``w``, periodic in w t (for example ``("y", "Y*cos(w*t)")``, or a rear wheel delayed
        by the wheelbase ``("yr", "Y*cos(w*t - w*L/V)")``). V, D and the forces may use the
        input ``y`` and its rate ``y_dot``; Lagrange's equations treat them as known
        functions of time (docs/design.md section 15).
    outputs : tuple of (str, str)
        Response quantities, name and expression in the coordinates, velocities,
        accelerations ``<q>_ddot`` (replaced through the equations of motion), inputs (with
        ``<y>_dot``, ``<y>_ddot``), parameters, ``t`` and ``w``: for example
        ``("travel", "zs - zu")``, ``("tire_force", "kt*(y - zu)")``, ``("body_acc", "zs_ddot")``.
    frequency_ratios : tuple of str
        Parameters that are frequency ratios r of a second excitation tone: forces and inputs
        may then use ``cos(r*w*t)`` (any a w t + b r w t with rational a, b, inside cos/sin
        only). Such a model is not periodic in w t: the periodic harmonic balance refuses it
        and :func:`qvsym.two_tone_response` and Newmark ``simulate`` solve it
        (docs/design.md section 17).
    """

    name: str
    coordinates: tuple
    parameters: tuple
    kinetic: str
    potential: str = "0"
    dissipation: str = "0"
    forces: tuple = ()
    description: str = field(default="", compare=False)
    units: tuple = field(default=(), compare=False)
    inputs: tuple = ()
    outputs: tuple = ()
    frequency_ratios: tuple = ()

    def __post_init__(self):
        if not isinstance(self.name, str) or not re.match(r"^[A-Za-z][A-Za-z0-9_\-]*$", self.name):
            raise ModelError(
                f"model name {self.name!r} is invalid: use letters, digits, '-' and '_', starting with a letter"
            )
        coords = tuple(self.coordinates)
        if not coords:
            raise ModelError("the model has no coordinates: list at least one in [model] coordinates")
        seen = set()
        for q in coords:
            _check_identifier(q, "coordinate")
            if q in seen:
                raise ModelError(f"coordinate {q!r} is declared twice: coordinate names must be unique")
            seen.add(q)
        params = []
        pseen = set()
        for item in self.parameters:
            try:
                pname, value = item
            except (TypeError, ValueError):
                raise ModelError(f"parameter entry {item!r} is not a (name, value) pair") from None
            _check_identifier(pname, "parameter")
            if pname in pseen:
                raise ModelError(f"parameter {pname!r} is declared twice")
            if pname in seen or pname.endswith("_dot") and pname[:-4] in seen:
                raise ModelError(f"parameter {pname!r} clashes with a coordinate or velocity name: rename it")
            pseen.add(pname)
            params.append((pname, _check_value(pname, value)))
        forces = []
        for item in self.forces:
            try:
                q, expr = item
            except (TypeError, ValueError):
                raise ModelError(f"force entry {item!r} is not a (coordinate, expression) pair") from None
            if q not in seen:
                raise ModelError(
                    f"force given for {q!r}, which is not a coordinate; coordinates are {', '.join(coords)}"
                )
            forces.append((q, _check_text(expr, f"force on {q}")))
        taken = seen | pseen | {c + "_dot" for c in seen} | {c + "_ddot" for c in seen}
        inputs = _named_expressions(self.inputs, "input", taken)
        for y, _ in inputs:
            for derived in (y + "_dot", y + "_ddot"):
                if derived in taken:
                    raise ModelError(f"input {y!r}: the name {derived!r} clashes with a coordinate, velocity or "
                                     "parameter name: rename the input")
        taken |= {y for y, _ in inputs} | {y + "_dot" for y, _ in inputs} | {y + "_ddot" for y, _ in inputs}
        outputs = _named_expressions(self.outputs, "output", taken)
        ratios = (self.frequency_ratios,) if isinstance(self.frequency_ratios, str) else tuple(self.frequency_ratios)
        for r in ratios:
            if r not in pseen:
                raise ModelError(f"frequency ratio {r!r} is not a parameter: declare it in [parameters] "
                                 "(its value is the second frequency over w)")
        if len(set(ratios)) != len(ratios):
            raise ModelError(f"frequency_ratios {list(ratios)} names a parameter twice")
        object.__setattr__(self, "frequency_ratios", ratios)
        object.__setattr__(self, "coordinates", coords)
        object.__setattr__(self, "parameters", tuple(params))
        object.__setattr__(self, "forces", tuple(forces))
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "outputs", outputs)
        for attr in ("kinetic", "potential", "dissipation"):
            object.__setattr__(self, attr, _check_text(getattr(self, attr), f"{attr} energy"))
        object.__setattr__(self, "units", tuple(tuple(u) for u in self.units))

    # ------------------------------------------------------------------ views
    @property
    def params(self) -> dict:
        """Parameter values by name (a fresh dict)."""
        return dict(self.parameters)

    @property
    def parameter_names(self) -> tuple:
        return tuple(n for n, _ in self.parameters)

    @property
    def n_dof(self) -> int:
        return len(self.coordinates)

    @property
    def velocities(self) -> tuple:
        return tuple(q + "_dot" for q in self.coordinates)

    @property
    def input_names(self) -> tuple:
        """Names of the prescribed inputs, in declaration order."""
        return tuple(n for n, _ in self.inputs)

    @property
    def output_names(self) -> tuple:
        """Names of the declared outputs, in declaration order."""
        return tuple(n for n, _ in self.outputs)

    def unit_of(self, name) -> str:
        """Unit of a parameter, input, output or coordinate for labels ("-" if none is declared);
        a coordinate is in m or rad, an input without a declared unit in m."""
        units = dict(self.units)
        if name in units:
            return units[name]
        if name in self.coordinates:
            return self.coordinate_unit(name)
        if name in self.input_names:
            return "m"
        return "-"

    def dof_index(self, dof) -> int:
        """Index of a coordinate given by name or number (InputError naming the coordinates)."""
        from qvsym.errors import InputError

        if isinstance(dof, str):
            if dof not in self.coordinates:
                raise InputError(f"unknown coordinate {dof!r}; the model has {', '.join(self.coordinates)}")
            return self.coordinates.index(dof)
        if isinstance(dof, bool) or not isinstance(dof, (int,)) and not hasattr(dof, "__index__"):
            raise InputError(f"dof must be a coordinate name or index, got {dof!r}")
        if not 0 <= int(dof) < self.n_dof:
            raise InputError(f"dof {dof} is out of range 0..{self.n_dof - 1}")
        return int(dof)

    @staticmethod
    def coordinate_unit(name) -> str:
        """SI unit of a generalized coordinate, for labels: rad for angles (th, theta, phi,
        psi, alpha), else m."""
        return "rad" if name in ANGLE_COORDINATES else "m"

    @property
    def module_stem(self) -> str:
        """Stem of generated module names, for example ``quarter_vehicle``."""
        return self.name.replace("-", "_").lower()

    def refuse_frequency_ratios(self, what, fix="qvsym.two_tone_response (or simulate)"):
        """Raise ModelError if the model declares frequency ratios: ``what`` (a method that
        needs forcing periodic in w t) cannot solve it; the message names ``fix``."""
        if self.frequency_ratios:
            names = ", ".join(self.frequency_ratios)
            raise ModelError(f"model {self.name!r} is forced at a second frequency {names}*w "
                             f"(frequency_ratios = [{names}]), which {what} cannot represent: use {fix}")

    def parameter_vector(self):
        """Parameter values as a tuple of floats in argument order."""
        return tuple(v for _, v in self.parameters)

    # ------------------------------------------------------------ immutability
    def with_params(self, **values) -> "Model":
        """Return a new model with some parameter values replaced.

        Raises :class:`ModelError` for an unknown parameter name or a non-finite value.
        """
        known = self.params
        unknown = [k for k in values if k not in known]
        if unknown:
            raise ModelError(
                f"unknown parameter {unknown[0]!r} for model {self.name!r}; parameters are "
                + ", ".join(known)
            )
        new = tuple((n, _check_value(n, values.get(n, v))) for n, v in self.parameters)
        return replace(self, parameters=new)

    @property
    def fingerprint(self) -> str:
        """SHA-256 (hex, 16 chars) of everything that determines the generated code.

        Parameter values, description and units do not enter: generated code takes
        parameters as arguments, so ``with_params`` keeps the fingerprint.
        """
        payload = {
            "name": self.name,
            "coordinates": list(self.coordinates),
            "parameters": [n for n, _ in self.parameters],
            "kinetic": self.kinetic,
            "potential": self.potential,
            "dissipation": self.dissipation,
            "forces": [list(f) for f in self.forces],
        }
        # only when declared, so that models without them keep their fingerprints
        if self.inputs:
            payload["inputs"] = [list(i) for i in self.inputs]
        if self.outputs:
            payload["outputs"] = [list(o) for o in self.outputs]
        if self.frequency_ratios:
            payload["frequency_ratios"] = list(self.frequency_ratios)
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def __repr__(self):
        ps = ", ".join(f"{n}={v:g}" for n, v in self.parameters)
        return f"Model({self.name!r}, coordinates={list(self.coordinates)}, {ps})"


def _check_identifier(name, what):
    if not isinstance(name, str) or not _IDENT.match(name):
        raise ModelError(f"{what} name {name!r} is invalid: use letters, digits and '_', starting with a letter")
    if name in RESERVED or keyword.iskeyword(name):
        raise ModelError(f"{what} name {name!r} is reserved (t is time, w the exciter frequency): rename it")
    if "__" in name:
        # generated code names harmonic unknowns <coordinate>__c<k>; keep that space free.
        raise ModelError(f"{what} name {name!r} contains '__', which qvsym reserves: rename it")


def _named_expressions(items, what, taken):
    """Check (name, expression) pairs of inputs or outputs: valid, unique names that clash
    with no other symbol of the model."""
    out, names = [], set()
    for item in items:
        try:
            name, expr = item
        except (TypeError, ValueError):
            raise ModelError(f"{what} entry {item!r} is not a (name, expression) pair") from None
        _check_identifier(name, what)
        if name in names:
            raise ModelError(f"{what} {name!r} is declared twice")
        if name in taken:
            raise ModelError(f"{what} name {name!r} clashes with a coordinate, velocity, parameter or input name: "
                             "rename it")
        names.add(name)
        out.append((name, _check_text(expr, f"{what} {name}")))
    return tuple(out)


def _check_value(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy as np

            if isinstance(value, np.generic) and np.isrealobj(value):
                value = float(value)
            else:
                raise TypeError
        except TypeError:
            raise ModelError(
                f"parameter {name!r} has value {value!r} of type {type(value).__name__}: give a real number"
            ) from None
    value = float(value)
    if not math.isfinite(value):
        raise ModelError(f"parameter {name!r} is {value}: give a finite number")
    return value


def _check_text(expr, what):
    if isinstance(expr, bool):
        raise ModelError(f"{what} must be an expression string, got {expr!r}")
    if isinstance(expr, (int, float)):
        expr = repr(expr)
    if not isinstance(expr, str):
        raise ModelError(f"{what} must be an expression string, got {type(expr).__name__}")
    expr = expr.strip()
    if not expr:
        raise ModelError(f"{what} is empty: write 0 if there is none")
    if len(expr) > 20000:
        raise ModelError(f"{what} is {len(expr)} characters long: expressions are limited to 20000")
    return expr
