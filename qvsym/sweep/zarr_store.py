"""The sweep store on Zarr: one Zarr chunk per sweep chunk, readable by xarray while it grows.

A store is a Zarr (format 3) group in a folder::

    DIR/zarr.json                 the group: attribute ``qvsym_store`` (layout, digest) and
                                  ``qvsym_spec`` (the sweep's full specification)
    DIR/<field>/c/12[/0/0]        chunk 12 of every field: the points of sweep chunk 12
    DIR/<coordinate>/...          the swept values at every point (written when the store is made)
    DIR/receipts/chunk-000012.json  written (atomically) after chunk 12 of every field

Every field is an array over the flat ``point`` dimension (grid point (iy, ix) of a 2-D map is
point ``iy * nx + ix``) with one Zarr chunk per sweep chunk, so ``xarray.open_zarr(DIR)``
reads a running or interrupted sweep: the finished chunks hold their values and the others
the fill value, which xarray reads as NaN (booleans and integers are stored as int8 / int16
with a ``_FillValue`` for that reason; :meth:`ZarrStore.load` gives back the sweep's dtypes).

zarr 3.1 writes a chunk file through a temporary file and a rename (3.0 wrote in place), so a
reader never meets half a file, but a crash can leave a chunk's fields partly written, and
its temporary files (removed on reopening, said in the notes); the receipt is what makes a
chunk trusted. A receipt carries the digest of the specification, the chunk index, a
SHA-256 of the chunk's arrays (:func:`~qvsym.sweep.checksums.payload_checksum`) and the SHA-256 of
every chunk file; on reopening a chunk is trusted only if its receipt is there, is this sweep's
and matches both the files and the decoded arrays. A chunk without a receipt, truncated,
corrupted or written by another sweep is reported and recomputed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import warnings
from pathlib import Path

import numpy as np

from qvsym.atomic import write_text_atomic
from qvsym.errors import InputError

__all__ = ["ZarrStore", "ZARR_FORMAT", "is_zarr_store", "zarr_missing"]

log = logging.getLogger(__name__)
ZARR_FORMAT = 2       # qvsym store format 2 (format 1: npz chunks, qvsym.sweep.store)
RECEIPTS = "receipts"
#: how a sweep dtype is kept in Zarr so that a missing chunk reads as NaN in xarray
_STORED = {"bool": ("int8", -1), "int16": ("int16", -32768), "int32": ("int32", -2147483648),
           "int64": ("int64", -9223372036854775808)}


def zarr_missing() -> str | None:
    """Why a Zarr store cannot be made here (one line), or None when zarr 3 is importable."""
    try:
        import zarr
    except ImportError:   # fallback: the reason is returned, open_store records it in the notes
        return 'zarr is not installed (pip install "qvsym[xarray]")'
    if int(zarr.__version__.split(".")[0]) < 3:
        return f'zarr {zarr.__version__} is too old, the store needs zarr 3 (pip install "qvsym[xarray]")'
    return None


def is_zarr_store(path) -> bool:
    """True if ``path`` is a folder holding a Zarr group (``zarr.json``)."""
    return (Path(path) / "zarr.json").is_file()


def _stored(dtype):
    dtype = np.dtype(dtype).name
    if dtype in _STORED:
        return _STORED[dtype]
    if dtype.startswith("float"):
        return dtype, np.nan
    raise InputError(f"the Zarr store cannot keep a field of dtype {dtype}: use float, int or bool fields")


class ZarrStore:
    """The Zarr folder of one sweep's results (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The store folder; created if missing.
    spec_json : dict
        The sweep's specification as JSON-ready data.
    n_chunks : int
    fields : dict
        name -> {"dtype", "unit", optional "shape" (per-point shape) and "dims" (their names)}.
    layout : qvsym.sweep.store.StoreLayout
        Points, points per chunk, swept coordinates and attributes.
    """

    format = "zarr"

    def __init__(self, path, spec_json, n_chunks, fields, layout):
        from qvsym.sweep.checksums import spec_digest

        reason = zarr_missing()
        if reason:
            raise InputError(f"store {path} is a Zarr store but {reason}")
        self.path = Path(path)
        self.spec_json = spec_json
        self.digest = spec_digest(spec_json)
        self.n_chunks = int(n_chunks)
        self.fields = {k: dict(v) for k, v in fields.items()}
        self.layout = layout
        self.done = {}       # index -> receipt
        self.rejected = []   # (index, reason) found while opening
        self.notes = []
        self._verified = {}
        self._arrays = None   # name -> zarr.Array, opened once
        if is_zarr_store(self.path):
            self._reopen()
        else:
            self._create()

    # ------------------------------------------------------------------ making
    def _create(self):
        import zarr

        if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
            raise InputError(f"{self.path} is not empty and is not a sweep store: give a new or empty folder "
                             "for --store")
        lay = self.layout
        root = zarr.open_group(self.path, mode="w-", zarr_format=3, attributes={
            "qvsym_store": {"format": ZARR_FORMAT, "spec_digest": self.digest, "n_chunks": self.n_chunks,
                            "n_points": lay.n_points, "chunk_len": lay.chunk_len},
            "qvsym_spec": self.spec_json, **lay.attrs})
        for name, (values, attrs) in lay.coords.items():
            values = np.asarray(values)
            kind = str if values.dtype.kind in "US" else values.dtype
            arr = root.create_array(name, shape=values.shape, chunks=values.shape, dtype=kind,
                                    dimension_names=["point"], attributes=dict(attrs))
            arr[...] = values
        for name, info in self.fields.items():
            dtype, fill = _stored(info["dtype"])
            extra = tuple(info.get("shape", ()))
            dims = ["point", *info.get("dims", [f"{name}_{i}" for i in range(len(extra))])]
            attrs = {"units": info.get("unit", ""), "qvsym_dtype": np.dtype(info["dtype"]).name,
                     "coordinates": " ".join(lay.coords) or None,   # CF: xarray reads them as coordinates
                     "_FillValue": None if isinstance(fill, float) else int(fill)}
            attrs = {k: v for k, v in attrs.items() if v is not None}
            root.create_array(name, shape=(lay.n_points, *extra), chunks=(lay.chunk_len, *extra), dtype=dtype,
                              fill_value=fill, dimension_names=dims, attributes=attrs,
                              config={"write_empty_chunks": True})
        with warnings.catch_warnings():   # zarr warns that consolidated metadata is not in the v3 spec yet
            warnings.simplefilter("ignore")
            zarr.consolidate_metadata(self.path)   # the metadata never changes after this: readers open fast
        (self.path / RECEIPTS).mkdir()

    def _reopen(self):
        import zarr

        from qvsym.sweep.checksums import first_difference, spec_digest

        try:
            root = zarr.open_group(self.path, mode="r")
            head = dict(root.attrs["qvsym_store"])
            stored_spec = root.attrs["qvsym_spec"]
        except (KeyError, ValueError, TypeError, OSError):
            raise InputError(f"{self.path} is a Zarr group but not a qvsym sweep store: give a new folder "
                             "for --store") from None
        if spec_digest(stored_spec) != self.digest:
            where = first_difference(stored_spec, self.spec_json) or "specification"
            raise InputError(f"store {self.path} holds a different sweep (differs in {where}): "
                             "use a new --store folder, or delete this one to start over")
        if head.get("chunk_len") != self.layout.chunk_len or head.get("n_points") != self.layout.n_points:
            raise InputError(f"store {self.path} lays its chunks out differently (made by another qvsym "
                             "version?): use a new --store folder")
        (self.path / RECEIPTS).mkdir(exist_ok=True)
        self._remove_leftovers()
        for p in sorted((self.path / RECEIPTS).glob("chunk-*.json")):
            try:
                index = int(p.stem.split("-")[1])
            except (IndexError, ValueError):  # fallback: a file not named chunk-<n> is no receipt of this store
                continue
            if 0 <= index < self.n_chunks:
                self._check(index, p)
        for index, reason in self.rejected:
            log.warning("store %s: chunk %d is invalid (%s); it will be recomputed", self.path, index, reason)

    def _remove_leftovers(self):
        """Delete the temporary files of writes cut short by a kill (zarr's ``*.partial``, the
        receipts' ``.*.tmp``); they are no data, but a store must hold only its own files."""
        stray = [p for name in self.fields for p in (self.path / name).rglob("*.partial")]
        stray += list((self.path / RECEIPTS).glob(".*.tmp"))
        for p in stray:
            p.unlink()
        if stray:
            self.notes.append(f"store {self.path}: removed {len(stray)} temporary file(s) of writes "
                              "interrupted by a crash")

    # ------------------------------------------------------------------ chunks
    def receipt_path(self, index) -> Path:
        return self.path / RECEIPTS / f"chunk-{int(index):06d}.json"

    def chunk_files(self, index) -> dict:
        """Relative path -> Path of the Zarr chunk file of every field for sweep chunk ``index``."""
        out = {}
        for name, info in self.fields.items():
            rel = "/".join([name, "c", str(int(index))] + ["0"] * len(info.get("shape", ())))
            out[rel] = self.path / rel
        return out

    def _span(self, index):
        lo = int(index) * self.layout.chunk_len
        return lo, min(lo + self.layout.chunk_len, self.layout.n_points)

    def _check(self, index, receipt_path):
        from qvsym.sweep.checksums import payload_checksum

        try:
            receipt = json.loads(receipt_path.read_text())
            files, payload = receipt["files"], receipt["payload_sha256"]
        except (OSError, ValueError, KeyError, TypeError):
            self.rejected.append((index, "unreadable receipt"))
            return
        if receipt.get("spec_digest") != self.digest or receipt.get("index") != index:
            self.rejected.append((index, "receipt of another sweep or another chunk"))
            return
        for rel, path in self.chunk_files(index).items():
            try:
                data = path.read_bytes()
            except OSError:
                self.rejected.append((index, f"file {rel} missing"))
                return
            if hashlib.sha256(data).hexdigest() != files.get(rel):
                self.rejected.append((index, f"file {rel} truncated or changed (checksum mismatch)"))
                return
        arrays = self._read(index)
        if arrays is None:   # unreadable: _read has said why
            return
        if payload_checksum(arrays) != payload:
            self.rejected.append((index, "payload checksum mismatch"))
            return
        self.done[index] = receipt
        self._verified[index] = arrays

    def _field_arrays(self):
        """The Zarr arrays of the fields, opened once (their metadata never changes)."""
        if self._arrays is None:
            import zarr

            root = zarr.open_group(self.path, mode="r+")
            self._arrays = {name: root[name] for name in self.fields}
        return self._arrays

    def _read(self, index):
        lo, hi = self._span(index)
        try:
            arrays = self._field_arrays()
            return {name: np.asarray(arrays[name][lo:hi]).astype(info["dtype"]) for name, info in self.fields.items()}
        except Exception as exc:  # noqa: BLE001 (a codec error of a damaged file has no common type)
            self.rejected.append((index, f"unreadable: {type(exc).__name__}"))
            return None

    def load(self, index):
        """Arrays of a finished chunk (dict), or None if it no longer verifies."""
        if index not in self.done:
            return None
        if index in self._verified:
            return self._verified.pop(index)
        del self.done[index]
        before = len(self.rejected)
        self._check(index, self.receipt_path(index))
        if len(self.rejected) > before:
            return None
        return self._verified.pop(index, None)

    def write(self, index, arrays):
        """Write chunk ``index`` of every field, then its receipt (atomically)."""
        from qvsym.sweep.checksums import payload_checksum

        index = int(index)
        arrays = {k: np.asarray(v, dtype=self.fields[k]["dtype"]) for k, v in arrays.items()}
        lo, hi = self._span(index)
        stores = self._field_arrays()
        receipt_path = self.receipt_path(index)
        if receipt_path.exists():
            receipt_path.unlink()   # a chunk being rewritten is not trusted until its new receipt
        for name, info in self.fields.items():
            stored = _stored(info["dtype"])[0]
            stores[name][lo:hi] = arrays[name].astype(stored)
        receipt = {"index": index, "spec_digest": self.digest, "payload_sha256": payload_checksum(arrays),
                   "files": {rel: hashlib.sha256(p.read_bytes()).hexdigest()
                             for rel, p in self.chunk_files(index).items()}}
        write_text_atomic(receipt_path, json.dumps(receipt, sort_keys=True, indent=1) + "\n")
        self.done[index] = receipt

    def write_manifest(self, force=False):
        """Nothing to do: every chunk's receipt is written with it (kept for the npz store's interface)."""

    def missing(self):
        return [i for i in range(self.n_chunks) if i not in self.done]

    def __repr__(self):
        return f"ZarrStore({os.fspath(self.path)!r}, {len(self.done)}/{self.n_chunks} chunks done)"
