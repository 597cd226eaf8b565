"""A finished sweep (:class:`~qvsym.sweep.engine.SweepResult`) as an ``xarray.Dataset`` and back
(``result.to_xarray()``, ``result.save("map.nc")`` / ``("map.zarr")``, ``SweepResult.load``).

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

__all__ = ["map_dataset", "map_from_dataset"]


def map_dataset(result):
    """The ``xarray.Dataset`` of a :class:`~qvsym.sweep.engine.SweepResult` (module docstring)."""
    from qvsym.labelled import require_xarray
    from qvsym.model.toml_format import model_to_toml
    from qvsym.sweep.engine import store_fields, store_layout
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


def map_from_dataset(ds, source="<dataset>"):
    """The :class:`~qvsym.sweep.engine.SweepResult` of a Dataset made by :func:`map_dataset`."""
    from qvsym.errors import InputError
    from qvsym.model.toml_format import model_from_toml
    from qvsym.sweep.engine import Axis, SweepResult, SweepSpec
    from qvsym.sweep.quantities import quantity_fields

    if ds.attrs.get("qvsym_kind") != "map" or "qvsym_spec" not in ds.attrs:
        raise InputError(f"{source} holds no qvsym map (kind {ds.attrs.get('qvsym_kind')!r}): "
                         "give a file written by SweepResult.save or qvsym map --out")
    js = json.loads(ds.attrs["qvsym_spec"])
    s = dict(js["settings"])
    spec = SweepSpec(model=model_from_toml(ds.attrs["model_toml"], source=source), x=Axis(**js["x"]),
                     y=None if js["y"] is None else Axis(**js["y"]), quantity=js["quantity"], omega=s["omega"],
                     periods=s["periods"], transient=s["transient"], steps_per_period=s["steps_per_period"],
                     x0=s["x0"], v0=s["v0"], dof=s["dof"], max_period=s["max_period"], chunk_size=js["chunk_size"],
                     engine=s["engine"], qvsym_version=js["qvsym_version"])
    fields = {k: np.asarray(ds[k].values).astype(v["dtype"]) for k, v in quantity_fields(spec.quantity).items()}
    return SweepResult(spec=spec, fields=fields, store=None, messages=(f"read from {source}",))
