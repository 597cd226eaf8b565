"""Datasets to netCDF (``.nc``) or Zarr (``.zarr``) by the file name, and back.

netCDF is written with h5netcdf (netCDF-4) when h5netcdf and h5py are installed, else with
scipy (netCDF-3, always installed with qvsym); the engine used is kept in the file's attribute
``qvsym_netcdf_engine``. Attributes are made netCDF-safe on the way out (None -> "", bool ->
0/1, dict/list -> JSON text, which :func:`load_dataset` reads back into dicts and lists).
"""

from __future__ import annotations

import json
from pathlib import Path

from qvsym.errors import InputError

__all__ = ["require_xarray", "save_dataset", "load_dataset", "netcdf_engine", "SUFFIXES"]

SUFFIXES = (".nc", ".zarr")
INSTALL = 'pip install "qvsym[xarray]"'
_JSON = "json:"


def require_xarray():
    """The xarray module, or one clear :class:`~qvsym.errors.InputError` naming the extra."""
    try:
        import xarray
    except ImportError:
        raise InputError(f"labelled arrays need xarray, which is not installed: {INSTALL}") from None
    return xarray


def netcdf_engine() -> str:
    """``"h5netcdf"`` when h5netcdf and h5py import, else ``"scipy"`` (netCDF-3)."""
    try:
        import h5netcdf  # noqa: F401
        import h5py  # noqa: F401
    except ImportError:   # fallback: scipy writes netCDF-3, the engine is recorded in the file
        return "scipy"
    return "h5netcdf"


def _safe(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, (dict, list, tuple)):
        return _JSON + json.dumps(value, sort_keys=True)
    return value


def _unsafe(value):
    if isinstance(value, str) and value.startswith(_JSON):
        return json.loads(value[len(_JSON):])
    return value


def _suffix(path):
    suffix = Path(path).suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"{path}: give a file name ending in .nc (netCDF) or .zarr (Zarr folder)")
    return suffix


def save_dataset(ds, path) -> str:
    """Write ``ds`` to ``path``: ``.nc`` netCDF, ``.zarr`` a Zarr folder (replaced if it exists).
    Returns the path."""
    require_xarray()
    suffix = _suffix(path)
    ds = ds.copy()
    ds.attrs = {k: _safe(v) for k, v in ds.attrs.items()}
    for name in ds.variables:
        ds[name].attrs = {k: _safe(v) for k, v in ds[name].attrs.items()}
    path = str(path)
    if suffix == ".zarr":
        try:
            import zarr  # noqa: F401
        except ImportError:
            raise InputError(f"{path}: writing Zarr needs zarr, which is not installed: {INSTALL}") from None
        import warnings

        with warnings.catch_warnings():   # zarr warns that consolidated metadata is not in the v3 spec yet
            warnings.simplefilter("ignore")
            ds.to_zarr(path, mode="w", consolidated=True)
        return path
    engine = netcdf_engine()
    ds.attrs["qvsym_netcdf_engine"] = engine
    ds.to_netcdf(path, engine=engine)
    return path


def load_dataset(path):
    """The Dataset of a ``.nc`` or ``.zarr`` written by :func:`save_dataset`, loaded into memory,
    with its JSON attributes read back into dicts and lists."""
    xr = require_xarray()
    suffix = _suffix(path)
    if not Path(path).exists():
        raise InputError(f"{path} does not exist")
    if suffix == ".zarr":
        with xr.open_zarr(str(path)) as ds:
            ds = ds.load()
    else:
        with xr.open_dataset(str(path)) as ds:   # the engine is guessed from the file (netCDF-3 or -4)
            ds = ds.load()
    ds.attrs = {k: _unsafe(v) for k, v in ds.attrs.items()}
    for name in ds.variables:
        ds[name].attrs = {k: _unsafe(v) for k, v in ds[name].attrs.items()}
    return ds
