"""A :class:`~qvsym.dynamics.diagram.BifurcationDiagram` as an ``xarray.Dataset``.

Dimensions: ``point`` (one per swept value, in sweep order), ``sample`` (the Poincare samples,
NaN-padded when values kept different numbers), ``state`` ([q, q'] of every coordinate, with
names ``x``, ``x_dot``, ...). Variables: the swept parameter (its unit; rad/s for omega) and
``sweep`` ("forward"/"backward") as coordinates along ``point``; ``poincare`` (point, sample,
state) with the unit of each state in ``state_units``; ``period``, ``settled``, ``diverged``.
Attributes: the model's parameters (``param_<name>``), the fixed omega, direction, status.
"""

from __future__ import annotations

import numpy as np

__all__ = ["diagram_dataset", "state_names"]


def state_names(model):
    """(names, units) of the states [q, q']: ``x``, ``x_dot`` in m, m/s (rad, rad/s for angles)."""
    coords = list(model.coordinates)
    units = [model.coordinate_unit(q) for q in coords]
    return coords + [f"{q}_dot" for q in coords], units + [f"{u}/s" for u in units]


def diagram_dataset(diagram):
    """The Dataset of ``diagram`` (module docstring). Needs ``qvsym[xarray]``."""
    from qvsym.labelled import require_xarray

    xr = require_xarray()
    model = diagram.model
    names, units = state_names(model)
    K = max((np.shape(p)[0] for p in diagram.poincare), default=0)
    P = np.full((len(diagram.values), K, len(names)), np.nan)
    for i, p in enumerate(diagram.poincare):
        p = np.asarray(p, dtype=float).reshape(-1, len(names))
        P[i, :p.shape[0]] = p
    unit = "rad/s" if diagram.parameter == "omega" else model.unit_of(diagram.parameter)
    coords = {diagram.parameter: ("point", np.asarray(diagram.values, dtype=float), {"units": unit}),
              "sweep": ("point", np.asarray(diagram.sweep, dtype=object)),
              "state": ("state", np.asarray(names, dtype=object))}
    data = {"poincare": (("point", "sample", "state"), P,
                         {"long_name": "stroboscopic samples [q, q'](kT)", "state_units": " ".join(units)}),
            "period": ("point", np.asarray(diagram.period, dtype=np.int64),
                       {"long_name": "detected period (0 none, -1 diverged)", "units": "forcing periods"}),
            "settled": ("point", np.asarray(diagram.settled, dtype=bool)),
            "diverged": ("point", np.asarray(diagram.diverged, dtype=bool))}
    attrs = {"qvsym_kind": "bifurcation-diagram", "model": model.name,
             **{f"param_{k}": float(v) for k, v in model.parameters}, "swept": diagram.parameter,
             "direction": diagram.direction, "status": int(diagram.status), "message": diagram.message}
    if diagram.omega is not None:
        attrs.update(omega=float(diagram.omega), omega_units="rad/s")
    return xr.Dataset(data, coords=coords, attrs=attrs)
