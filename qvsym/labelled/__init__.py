"""Labelled arrays: results as ``xarray.Dataset`` objects, written to netCDF or Zarr.

A base module, importable from every floor: each result kind builds its own Dataset in its own
package (it knows its units and coordinates) and uses :func:`require_xarray`,
:func:`save_dataset` and :func:`load_dataset` from here. xarray, zarr and h5netcdf are the
optional extra ``qvsym[xarray]``; nothing here imports them before a result is exported.
"""

from qvsym.labelled.files import load_dataset, netcdf_engine, require_xarray, save_dataset
from qvsym.labelled.padding import pad_dataset, stack_datasets

__all__ = ["require_xarray", "save_dataset", "load_dataset", "netcdf_engine", "pad_dataset", "stack_datasets"]
