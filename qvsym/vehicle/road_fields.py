"""The fields of the speed x class x seed study: names, dtypes, units, store layout, Dataset.

Units of the fields (ISO 2631-1 and the model's declared output units): ``aw`` and ``mtvv`` in
m/s^2, ``vdv`` in m/s^1.75, ``crest_factor`` 1, ``rms_<output>`` in the output's unit,
``lift_off_*`` and ``rattle_*`` fractions of the time (1).
"""

from __future__ import annotations

import numpy as np

__all__ = ["grid_fields", "road_field_units", "road_store_fields", "road_store_layout", "road_grid_dataset"]


def grid_fields(spec) -> dict:
    """name -> dtype of the arrays of every chunk."""
    names = spec.model.output_names
    out = {k: "float64" for k in ("aw", "vdv", "mtvv", "crest_factor")}
    out.update({f"rms_{n}": "float64" for n in names})
    out.update({f"lift_off_{n}": "float64" for n in names if n.startswith("tire_load_ratio")})
    if spec.rattle_space is not None:
        out.update({f"rattle_{n}": "float64" for n in names if n.startswith("travel")})
    out["diverged"] = "bool"
    return out


def road_field_units(spec) -> dict:
    """name -> unit of every field of a :class:`~qvsym.vehicle.road_study.RoadGridSpec`."""
    fixed = {"aw": "m/s^2", "mtvv": "m/s^2", "vdv": "m/s^1.75", "crest_factor": "1", "diverged": ""}
    out = {}
    for name in grid_fields(spec):
        if name in fixed:
            out[name] = fixed[name]
        elif name.startswith("rms_"):
            out[name] = spec.model.unit_of(name[4:])
        else:   # lift_off_*, rattle_*: fractions of the time
            out[name] = "1"
    return out


def road_store_fields(spec) -> dict:
    """The store fields of a road grid: name -> {"dtype", "unit"}."""
    units = road_field_units(spec)
    return {k: {"dtype": d, "unit": units[k]} for k, d in grid_fields(spec).items()}


def _point_coords(spec):
    n_speed, n_class, n_seed = spec.shape
    speed, cls, seed = np.meshgrid(np.asarray(spec.speeds), np.asarray(spec.classes, dtype=str),
                                   np.asarray(spec.seeds), indexing="ij")
    return {"speed": (speed.ravel(), {"units": "m/s", "long_name": "vehicle speed"}),
            "road_class": (cls.ravel(), {"long_name": "ISO 8608 road class"}),
            "seed": (seed.ravel(), {"long_name": "road seed"})}


def _model_attrs(spec):
    return {"model": spec.model.name, "acceleration": spec.acceleration, "weighting": spec.weighting,
            "duration": float(spec.duration), "duration_units": "s",
            **{f"param_{k}": float(v) for k, v in spec.model.parameters}}


def road_store_layout(spec):
    """Flat points (speed i, class j, seed k) -> (i n_class + j) n_seed + k; one chunk per (speed, class)."""
    from qvsym.sweep.store import StoreLayout

    return StoreLayout(n_points=spec.n_points, chunk_len=len(spec.seeds), coords=_point_coords(spec),
                       attrs={**_model_attrs(spec), "dims_of_point": ["speed", "road_class", "seed"]})


def road_grid_dataset(grid):
    """``xarray.Dataset`` of a :class:`~qvsym.vehicle.road_study.RoadGrid`: dimensions speed (m/s),
    road_class, seed; every field a variable with its unit; the model's parameters as attributes."""
    from qvsym.labelled import require_xarray

    xr = require_xarray()
    spec = grid.spec
    units = road_field_units(spec)
    data = {name: (("speed", "road_class", "seed"), np.asarray(values), {"units": units[name]})
            for name, values in grid.fields.items()}
    coords = {"speed": ("speed", np.asarray(spec.speeds), {"units": "m/s", "long_name": "vehicle speed"}),
              "road_class": ("road_class", np.asarray(spec.classes, dtype=object),
                             {"long_name": "ISO 8608 road class"}),
              "seed": ("seed", np.asarray(spec.seeds), {"long_name": "road seed"})}
    return xr.Dataset(data, coords=coords, attrs={"qvsym_kind": "road-grid", **_model_attrs(spec),
                                                  "status": int(grid.status), "message": grid.message})
