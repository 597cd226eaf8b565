"""A :class:`~qvsym.locus.loci.LociResult` as an ``xarray.Dataset``.

Dimensions: ``locus`` (L), ``point`` (the longest locus; shorter ones NaN-padded, their length
in ``n_points``) and ``special`` (the special points). Variables along (locus, point): the two
parameters a and b under their own names (units: rad/s for omega, else the model's), ``max_abs``
of the reported DOF, ``kappa`` (rad/s, Neimark-Sacker loci), ``truncation`` and ``valid``; along
``locus``: ``kind``, ``closed``, ``locus_status``, ``n_points``; along ``special``:
``special_kind``, ``special_<a>``, ``special_<b>``, ``special_locus``, ``special_amplitude``.
Attributes: the model's parameters (``param_<name>``), harmonics, the box, status and message.
"""

from __future__ import annotations

import numpy as np

__all__ = ["loci_dataset"]


def _padded(rows, M, dtype=float, fill=np.nan):
    out = np.full((len(rows), M), fill, dtype=dtype)
    for i, r in enumerate(rows):
        if r is not None:
            out[i, :len(r)] = r
    return out


def loci_dataset(result):
    """The Dataset of a loci result (module docstring). Needs ``qvsym[xarray]``."""
    from qvsym.labelled import require_xarray

    xr = require_xarray()
    model = result.model
    a, b = result.parameters
    unit = {n: "rad/s" if n == "omega" else model.unit_of(n) for n in (a, b)}
    M = max((len(c) for c in result.loci), default=0)
    amp_unit = model.coordinate_unit(model.coordinates[result.dof])
    dims = ("locus", "point")
    data = {
        a: (dims, _padded([c.a for c in result.loci], M), {"units": unit[a]}),
        b: (dims, _padded([c.b for c in result.loci], M), {"units": unit[b]}),
        "max_abs": (dims, _padded([c.amplitude for c in result.loci], M),
                    {"units": amp_unit, "long_name": f"max |{model.coordinates[result.dof]}(t)|"}),
        "kappa": (dims, _padded([c.kappa for c in result.loci], M), {"units": "rad/s"}),
        "truncation": (dims, _padded([c.truncation for c in result.loci], M), {"units": "1"}),
        "valid": (dims, _padded([c.valid for c in result.loci], M, dtype=bool, fill=False)),
        "kind": ("locus", np.asarray([c.kind for c in result.loci], dtype=object)),
        "closed": ("locus", np.asarray([bool(c.closed) for c in result.loci], dtype=bool)),
        "locus_status": ("locus", np.asarray([int(c.status) for c in result.loci], dtype=np.int64)),
        "n_points": ("locus", np.asarray([len(c) for c in result.loci], dtype=np.int64)),
        "special_kind": ("special", np.asarray([p.kind for p in result.points], dtype=object)),
        f"special_{a}": ("special", np.asarray([p.a for p in result.points], dtype=float), {"units": unit[a]}),
        f"special_{b}": ("special", np.asarray([p.b for p in result.points], dtype=float), {"units": unit[b]}),
        "special_locus": ("special", np.asarray([p.locus for p in result.points], dtype=np.int64)),
        "special_amplitude": ("special", np.asarray([p.amplitude for p in result.points], dtype=float),
                              {"units": amp_unit}),
    }
    attrs = {"qvsym_kind": "loci", "model": model.name, **{f"param_{k}": float(v) for k, v in model.parameters},
             "harmonics": int(result.harmonics), "parameters": [a, b],
             f"range_{a}": [float(v) for v in result.ranges[0]], f"range_{b}": [float(v) for v in result.ranges[1]],
             "kinds": list(result.kinds), "status": int(result.status), "message": result.message}
    if result.omega is not None:
        attrs.update(omega=float(result.omega), omega_units="rad/s")
    return xr.Dataset(data, attrs=attrs)
