"""A family (:class:`~qvsym.studies.family.Study`) as an ``xarray.Dataset``: its members'
Datasets (:meth:`Curve.to_xarray <qvsym.hb.curve.Curve.to_xarray>` or a bifurcation diagram's)
stacked along a new dimension named after the varied parameter, with its values and unit as
the coordinate. Members of different lengths are padded at the end (NaN, False, -1; the length
of each in ``n_points``); each member's status and message are variables along that dimension.
"""

from __future__ import annotations

import numpy as np

__all__ = ["family_dataset"]


def family_dataset(study):
    """The Dataset of ``study`` (module docstring). Needs ``qvsym[xarray]``."""
    from qvsym.labelled import stack_datasets

    members = [it.to_xarray() for it in study.items]
    name = study.parameter
    ds = stack_datasets(members, name, np.asarray(study.values, dtype=float),
                        {"units": study.model.unit_of(name), "long_name": f"varied {name}"})
    ds["n_points"] = (name, np.asarray([m.sizes.get("point", 0) for m in members], dtype=np.int64))
    ds["member_status"] = (name, np.asarray([int(getattr(it, "status", 0)) for it in study.items], dtype=np.int64))
    ds["member_message"] = (name, np.asarray([str(getattr(it, "message", "")) for it in study.items], dtype=object))
    ds.attrs = {"qvsym_kind": f"{study.kind}-family", "model": study.model.name,
                **{f"param_{k}": float(v) for k, v in study.model.parameters}, "varied": name,
                "status": int(study.status), "message": study.message}
    return ds
