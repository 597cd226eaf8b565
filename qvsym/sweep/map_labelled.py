"""A finished sweep (:class:`~qvsym.sweep.engine.SweepResult`) as an ``xarray.Dataset`` and back
(``result.to_xarray()``, ``result.save("map.nc")`` / ``("map.zarr")``, ``SweepResult.load``),
and the fields and layout of a sweep's store.

Dimensions: the swept axes, ``y`` first (``(F, omega)`` for a map of F over omega), with their
values as coordinates and units (rad/s for omega, the model's declared unit of a parameter);
``state`` and ``sample`` for the Poincare samples. Every field of the quantity is a variable
with its unit; ``motion`` carries CF ``flag_values`` / ``flag_meanings`` for its codes. The
attributes hold the model's parameters (``param_<name>``), the quantity, status and message,
and under ``qvsym_spec`` / ``model_toml`` what :func:`map_from_dataset` needs to rebuild the
result. This is the grid; the store of a running sweep (:mod:`qvsym.sweep.zarr_store`) holds
the same fields over the flat ``point`` dimension.
"""

from __future__ import annotations

import json

import numpy as np

from qvsym.results import dumps

__all__ = ["map_dataset", "map_parts", "store_fields", "store_layout"]


def map_dataset(result):
    """The ``xarray.Dataset`` of a :class:`~qvsym.sweep.engine.SweepResult` (module docstring)."""
    from qvsym.labelled import require_xarray
    from qvsym.model.toml_format import model_to_toml
    from qvsym.sweep.quantities import MOTION_LABELS, motion_label

    xr = require_xarray()
    spec = result.spec
    dims = tuple(ax.name for ax in spec.axes[::-1])
    layout = store_layout(spec)
    coords = {ax.name: (ax.name, ax.values, layout.coords[ax.name][1]) for ax in spec.axes}
    data = {}
    for name, info in store_fields(spec).items():
        attrs = {"units": info["unit"]}
        if name == "motion":
            codes = sorted(set(MOTION_LABELS) | set(range(1, spec.max_period + 1)))
            attrs.update(flag_values=np.array(codes, dtype=np.int16),
                         flag_meanings=" ".join(motion_label(c).replace(" ", "_") for c in codes))
        data[name] = (dims + tuple(info.get("dims", ())), np.asarray(result.fields[name]), attrs)
    attrs = {"qvsym_kind": "map", **layout.attrs, "status": int(result.status), "message": result.message,
             "computed": len(result.computed), "reused": len(result.reused),
             "qvsym_spec": dumps(spec.to_json(), indent=None).strip(), "model_toml": model_to_toml(spec.model)}
    attrs.pop("dims_of_point", None)
    return xr.Dataset(data, coords=coords, attrs=attrs)


def map_parts(ds, source="<dataset>"):
    """(model, specification JSON, fields) of a Dataset made by :func:`map_dataset`;
    :meth:`SweepResult.load <qvsym.sweep.engine.SweepResult.load>` builds the result from them."""
    from qvsym.errors import InputError
    from qvsym.model.toml_format import model_from_toml
    from qvsym.sweep.quantities import quantity_fields

    if ds.attrs.get("qvsym_kind") != "map" or "qvsym_spec" not in ds.attrs:
        raise InputError(f"{source} holds no qvsym map (kind {ds.attrs.get('qvsym_kind')!r}): "
                         "give a file written by SweepResult.save or qvsym map --out")
    js = json.loads(ds.attrs["qvsym_spec"])
    fields = {k: np.asarray(ds[k].values).astype(v["dtype"]) for k, v in quantity_fields(js["quantity"]).items()}
    return model_from_toml(ds.attrs["model_toml"], source=source), js, fields


def store_fields(spec) -> dict:
    """The fields of a sweep's store: name -> {"dtype", "unit", "shape", "dims"} (per point)."""
    from qvsym.sweep.quantities import quantity_fields

    fields = quantity_fields(spec.quantity)
    coordinate_unit = spec.model.coordinate_unit(spec.model.coordinates[spec.dof])
    for info in fields.values():
        if info["unit"] == "SI (m or rad)":
            info["unit"] = coordinate_unit
    if "poincare" in fields:
        fields["poincare"].update(shape=(2 * spec.model.n_dof, spec.periods - spec.transient + 1),
                                  dims=("state", "sample"))
    return fields


def store_layout(spec):
    """The :class:`~qvsym.sweep.store.StoreLayout` of a sweep: flat points, one chunk per sweep chunk,
    the swept values (and the fixed omega) at every point."""
    from qvsym.sweep.store import StoreLayout

    points = np.arange(spec.n_points)
    omega, params = spec.point_values(points)
    names = list(spec.model.parameter_names)
    coords = {}
    for ax in spec.axes:
        values = omega if ax.name == "omega" else params[names.index(ax.name)]
        unit = "rad/s" if ax.name == "omega" else spec.model.unit_of(ax.name)
        coords[ax.name] = (values, {"units": unit, "long_name": ax.name})
    attrs = {"quantity": spec.quantity, "model": spec.model.name, "dims_of_point": [ax.name for ax in spec.axes[::-1]],
             **{f"param_{k}": float(v) for k, v in spec.model.parameters}}
    if spec.omega is not None:
        attrs["omega"] = float(spec.omega)
    return StoreLayout(n_points=spec.n_points, chunk_len=spec.chunk_size, coords=coords, attrs=attrs)
