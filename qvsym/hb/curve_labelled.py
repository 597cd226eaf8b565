"""A :class:`~qvsym.hb.curve.Curve` as an ``xarray.Dataset`` and back (``Curve.to_xarray``,
``Curve.save("frc.nc")`` / ``("frc.zarr")``, ``Curve.load``).

Dimensions: ``point`` (M), ``harmonic`` (0..H), ``unknown`` (the N coefficient names of the
layout), ``multiplier`` (2n). Variables: ``omega`` (rad/s) and the continued parameter (its
unit) as coordinates along ``point``; ``stable``; ``<q>_max_abs`` and ``<q>_amplitude``
(point, harmonic) of every coordinate q in its unit (m or rad); ``coefficients`` (point,
unknown); ``multipliers_real`` / ``multipliers_imag`` (netCDF has no complex numbers). The
attributes hold the model's parameters (``param_<name>``), H, v, method, status and message,
and under ``qvsym_curve`` the rest of :meth:`Curve.to_json` (the model's TOML, bifurcations,
peaks) as JSON, so :func:`curve_from_dataset` rebuilds an equal Curve.
"""

from __future__ import annotations

import json

import numpy as np

from qvsym.results import dumps

__all__ = ["curve_dataset", "curve_from_dataset", "model_attrs"]

#: the arrays of Curve.to_json kept as variables, not in the JSON attribute
_ARRAYS = ("coefficients", "values", "omega", "multipliers", "stable", "harmonics", "max_abs")


def model_attrs(model) -> dict:
    """The model's name and parameter values as flat attributes ``param_<name>`` (SI units)."""
    return {"model": model.name, **{f"param_{k}": float(v) for k, v in model.parameters}}


def curve_dataset(curve):
    """The ``xarray.Dataset`` of ``curve`` (module docstring). Needs ``qvsym[xarray]``."""
    from qvsym.labelled import require_xarray

    xr = require_xarray()
    model, layout = curve.model, curve.layout
    coords = {"omega": ("point", np.asarray(curve.omega, dtype=float), {"units": "rad/s",
                                                                        "long_name": "exciter frequency"}),
              "harmonic": ("harmonic", np.arange(curve.harmonics + 1)),
              "unknown": ("unknown", np.asarray(layout.names, dtype=object))}
    if curve.parameter is not None:
        coords[curve.parameter] = ("point", np.asarray(curve.values, dtype=float),
                                   {"units": model.unit_of(curve.parameter)})
    data = {"stable": ("point", np.asarray(curve.stable, dtype=bool)),
            "coefficients": (("point", "unknown"), curve.coefficients, {"long_name": "harmonic coefficients"}),
            "multipliers_real": (("point", "multiplier"), np.real(curve.multipliers)),
            "multipliers_imag": (("point", "multiplier"), np.imag(curve.multipliers))}
    for i, q in enumerate(layout.coordinates):
        unit = model.coordinate_unit(q)
        data[f"{q}_max_abs"] = ("point", curve.max_abs(i), {"units": unit, "long_name": f"max |{q}(t)|"})
        data[f"{q}_amplitude"] = (("point", "harmonic"), curve.amplitudes(i),
                                  {"units": unit, "long_name": f"harmonic amplitudes of {q}"})
    rest = {k: v for k, v in curve.to_json().items() if k not in _ARRAYS}
    attrs = {"qvsym_kind": "curve", **model_attrs(model), "harmonics": int(curve.harmonics),
             "subharmonic": int(curve.subharmonic), "method": curve.method, "status": int(curve.status),
             "message": str(curve.message), "continued": curve.parameter or "omega",
             "qvsym_curve": dumps(rest, indent=None).strip()}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def curve_from_dataset(ds, cls, source="<dataset>"):
    """The curve (of class ``cls``, :class:`~qvsym.hb.curve.Curve`) of a Dataset made by
    :func:`curve_dataset` (read from .nc or .zarr)."""
    from qvsym.errors import InputError

    if ds.attrs.get("qvsym_kind") != "curve" or "qvsym_curve" not in ds.attrs:
        raise InputError(f"{source} holds no qvsym curve (kind {ds.attrs.get('qvsym_kind')!r}): "
                         "give a file written by Curve.save")
    data = json.loads(ds.attrs["qvsym_curve"])
    omega = np.asarray(ds["omega"].values, dtype=float)
    values = omega if data["parameter"] is None else np.asarray(ds[data["parameter"]].values, dtype=float)
    data.update(coefficients=np.asarray(ds["coefficients"].values, dtype=float), values=values, omega=omega)
    multipliers = ds["multipliers_real"].values + 1j * ds["multipliers_imag"].values
    return cls.from_json(data, source=source, stable=np.asarray(ds["stable"].values, dtype=bool),
                           multipliers=multipliers)
