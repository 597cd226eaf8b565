"""Model files: TOML text to a :class:`~qvsym.model.core.Model` and back.

The format is described in docs/design.md section 11. Reading checks the
table layout and types here, without SymPy; the symbolic checks of the expressions
(:func:`qvsym.model.parse.check_model`) run on request and import SymPy.
"""

from __future__ import annotations

import json

import tomllib

from qvsym.errors import ModelError
from qvsym.model.core import Model
from qvsym.model.elements import ELEMENT_KINDS, element_from_table, with_elements

__all__ = ["model_from_toml", "model_to_toml"]


_MODEL_KEYS = {"name", "coordinates", "description", "frequency_ratios"}
_ENERGY_KEYS = {"kinetic", "potential", "dissipation"}


def model_from_toml(text: str, source: str = "<string>", check: bool = True) -> Model:
    """Build a model from TOML text (format in docs/design.md section 11).

    With ``check`` (default) the expressions are also checked symbolically
    (:func:`qvsym.model.parse.check_model`), which imports SymPy.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{source}: not valid TOML ({exc}); see the model file format in README") from None
    known_tables = {"model", "parameters", "energy", "forces", "inputs", "outputs", "units", "elements"}
    for key in data:
        if key not in known_tables:
            raise ModelError(
                f"{source}: unknown table or key [{key}]; expected [model], [parameters], [energy], [forces], "
                "[inputs], [outputs], [units], [elements.<name>]"
            )
    for table in ("model", "energy"):
        if table not in data:
            raise ModelError(f"{source}: missing table [{table}]")
        if not isinstance(data[table], dict):
            raise ModelError(f"{source}: {table} must be a table [{table}], not a value")
    mt = data["model"]
    coords, ratios = _model_table(mt, source)
    et = data["energy"]
    for key in et:
        if key not in _ENERGY_KEYS:
            raise ModelError(f"{source}: unknown key {key!r} in [energy]; expected kinetic, potential, dissipation")
    if "kinetic" not in et:
        raise ModelError(f"{source}: missing key 'kinetic' in [energy]")
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise ModelError(f"{source}: parameters must be a table [parameters]")
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ModelError(f"{source}: parameter {k!r} = {v!r} is not a number")
    forces = data.get("forces", {})
    if not isinstance(forces, dict):
        raise ModelError(f"{source}: forces must be a table [forces]")
    named = {}
    for table in ("inputs", "outputs"):
        entries = data.get(table, {})
        if not isinstance(entries, dict):
            raise ModelError(f"{source}: {table} must be a table [{table}] of name = \"expression\" lines")
        for k, v in entries.items():
            if not isinstance(v, (str, int, float)) or isinstance(v, bool):
                raise ModelError(f"{source}: [{table}] {k} must be an expression string, for example "
                                 + ('y = "Y*cos(w*t)"' if table == "inputs" else 'travel = "zs - zu"'))
        named[table] = tuple(entries.items())
    units = data.get("units", {})
    if not isinstance(units, dict) or not all(isinstance(u, str) for u in units.values()):
        raise ModelError(f"{source}: [units] must map parameter, input and output names to unit strings")
    for name, value in (("kinetic", et.get("kinetic")), ("potential", et.get("potential", "0")),
                        ("dissipation", et.get("dissipation", "0"))):
        if not isinstance(value, (str, int, float)) or isinstance(value, bool):
            raise ModelError(f"{source}: [energy] {name} must be an expression string")
    model = Model(
        name=mt["name"],
        coordinates=tuple(coords),
        parameters=tuple(params.items()),
        kinetic=et["kinetic"],
        potential=et.get("potential", "0"),
        dissipation=et.get("dissipation", "0"),
        forces=tuple(forces.items()),
        description=str(mt.get("description", "")),
        units=tuple(units.items()),
        inputs=named["inputs"],
        outputs=named["outputs"],
        frequency_ratios=tuple(ratios),
    )
    built = _elements(data.get("elements", {}), source)
    if built:
        model = with_elements(model, *built)
    if check:
        from qvsym.model.parse import check_model

        check_model(model)
    return model


def _model_table(mt, source):
    """The checked coordinates and frequency ratios of a [model] table, as lists of names."""
    for key in mt:
        if key not in _MODEL_KEYS:
            raise ModelError(f"{source}: unknown key {key!r} in [model]; expected name, coordinates, description, "
                             "frequency_ratios")
    for key in ("name", "coordinates"):
        if key not in mt:
            raise ModelError(f"{source}: missing key {key!r} in [model]")
    if not isinstance(mt["name"], str):
        raise ModelError(f"{source}: [model] name must be a string")
    coords = mt["coordinates"]
    if isinstance(coords, str):
        coords = [coords]
    if not isinstance(coords, list) or not all(isinstance(c, str) for c in coords):
        raise ModelError(f"{source}: [model] coordinates must be a list of names, for example [\"x\"]")
    ratios = mt.get("frequency_ratios", [])
    if isinstance(ratios, str):
        ratios = [ratios]
    if not isinstance(ratios, list) or not all(isinstance(r, str) for r in ratios):
        raise ModelError(f"{source}: [model] frequency_ratios must be a list of parameter names, for example [\"r\"]")
    return coords, ratios


def _elements(elements, source):
    """The suspension elements of the [elements.<name>] tables, in file order."""
    if not isinstance(elements, dict) or not all(isinstance(t, dict) for t in elements.values()):
        raise ModelError(f"{source}: elements are tables [elements.<name>] with a kind, for example "
                         "[elements.bump] kind = \"bump_stop\"")
    built = []
    for name, table in elements.items():
        settings = dict(table)
        if "kind" not in settings:
            raise ModelError(f"{source}: [elements.{name}] has no kind; give kind = one of {', '.join(ELEMENT_KINDS)}")
        kind = settings.pop("kind")
        built.append(element_from_table(kind, settings, where=f"{source}: [elements.{name}]"))
    return built


def model_to_toml(model: Model) -> str:
    """Write a model as TOML text that :func:`model_from_toml` reads back to an equal model.

    Elements read from ``[elements.<name>]`` tables are written out as the energy terms they
    added (the model holds only its energies), which read back to the same model.
    """

    def q(s):
        return json.dumps(s)

    lines = ["[model]", f"name = {q(model.name)}",
             "coordinates = [" + ", ".join(q(c) for c in model.coordinates) + "]"]
    if model.description:
        lines.append(f"description = {q(model.description)}")
    if model.frequency_ratios:
        lines.append("frequency_ratios = [" + ", ".join(q(r) for r in model.frequency_ratios) + "]")
    lines += ["", "[parameters]"]
    lines += [f"{n} = {v!r}" for n, v in model.parameters]
    lines += ["", "[energy]", f"kinetic = {q(model.kinetic)}", f"potential = {q(model.potential)}",
              f"dissipation = {q(model.dissipation)}", "", "[forces]"]
    lines += [f"{c} = {q(e)}" for c, e in model.forces]
    for table, entries in (("inputs", model.inputs), ("outputs", model.outputs)):
        if entries:
            lines += ["", f"[{table}]"] + [f"{n} = {q(e)}" for n, e in entries]
    if model.units:
        lines += ["", "[units]"] + [f"{n} = {q(u)}" for n, u in model.units]
    return "\n".join(lines) + "\n"
