"""Stacking results of different lengths: pad every variable to common sizes, then concatenate."""

from __future__ import annotations

import numpy as np

from qvsym.labelled.files import require_xarray

__all__ = ["fill_for", "pad_dataset", "stack_datasets"]


def fill_for(dtype):
    """The padding value of a dtype: NaN for floats, False for bools, -1 for integers, "" for text."""
    kind = np.dtype(dtype).kind
    return {"f": np.nan, "c": np.nan, "b": False, "i": -1, "u": 0}.get(kind, "")


def pad_dataset(ds, sizes):
    """A copy of ``ds`` with every dimension named in ``sizes`` padded at its end to that size
    (:func:`fill_for` values); dimensions with an index keep theirs only if already that size."""
    xr = require_xarray()
    data, coords = {}, {}
    for name, var in ds.variables.items():
        shape = tuple(sizes.get(d, n) for d, n in zip(var.dims, var.shape))
        values = np.asarray(var.values)
        if shape != values.shape:
            out = np.full(shape, fill_for(values.dtype), dtype=values.dtype if values.dtype.kind != "U" else object)
            out[tuple(slice(0, n) for n in values.shape)] = values
            values = out
        target = coords if name in ds.coords else data
        target[name] = (var.dims, values, dict(var.attrs))
    return xr.Dataset(data, coords=coords, attrs=dict(ds.attrs))


def stack_datasets(datasets, dim, values, attrs=None):
    """Concatenate ``datasets`` along a new dimension ``dim`` (coordinate ``values``, ``attrs``),
    padding the dimensions whose sizes differ; the members' own attributes are dropped."""
    xr = require_xarray()
    sizes = {}
    for ds in datasets:
        for d, n in ds.sizes.items():
            sizes[d] = max(sizes.get(d, 0), n)
    padded = [pad_dataset(ds, sizes) for ds in datasets]
    for ds in padded:
        ds.attrs = {}
    out = xr.concat(padded, dim=dim, coords="different", compat="equals", join="override")
    return out.assign_coords({dim: (dim, np.asarray(values), dict(attrs or {}))})
