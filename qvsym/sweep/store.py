"""Durable storage of a sweep: which store a folder is, and the npz store (format 1).

:func:`open_store` opens or makes the store of a sweep. A new store is a Zarr store
(:mod:`qvsym.sweep.zarr_store`, format 2: one Zarr chunk per sweep chunk, readable by
``xarray.open_zarr`` while the sweep runs) when zarr 3 is installed (the ``qvsym[xarray]``
extra); without zarr (the result's messages then say so), or when asked for with
``store_format="npz"``, it is the npz store below. An existing store keeps its format: an npz
store made by an earlier qvsym is read and resumed as it is.

The npz store is a folder::

    DIR/manifest.json          the sweep's full specification, its digest, the chunks done
    DIR/chunks/chunk-000012.npz  the arrays of chunk 12 (written atomically)

Every chunk file is written through a temporary file and a rename
(:mod:`qvsym.atomic`), so a crash leaves either the whole file or none. Each file also
carries, inside it, the digest of the specification, its chunk index and a SHA-256 of its
arrays, and the manifest records the SHA-256 and size of the file. On reopening, a chunk is
trusted only if its file matches the manifest (or, for a file written after the last
manifest update, if its embedded checksums match); anything truncated, corrupted or written
by another sweep is reported and recomputed, never read as data.

A store whose recorded specification differs from the sweep being run is refused with
:class:`~qvsym.errors.InputError`: results of two different sweeps are never mixed.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from qvsym.atomic import write_bytes_atomic, write_text_atomic
from qvsym.errors import InputError
from qvsym.sweep.checksums import canonical_json, first_difference, payload_checksum, spec_digest

__all__ = ["SweepStore", "NpzStore", "StoreLayout", "open_store", "spec_digest", "first_difference",
           "payload_checksum", "STORE_FORMATS"]

log = logging.getLogger(__name__)
MANIFEST = "manifest.json"
STORE_FORMAT = 1
STORE_FORMATS = ("zarr", "npz")


@dataclass(frozen=True)
class StoreLayout:
    """Where the chunks of a sweep lie among its points (what the Zarr store needs to know).

    Attributes
    ----------
    n_points : int
        Points of the sweep, in the order of the chunks.
    chunk_len : int
        Points per chunk; chunk k holds points ``k*chunk_len .. (k+1)*chunk_len - 1`` (the last
        may be shorter).
    coords : dict
        name -> (values (n_points,), attrs): the swept values at every point, with their units.
    attrs : dict
        Attributes of the store (the model's parameters, what was swept).
    """

    n_points: int
    chunk_len: int
    coords: dict = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)


def open_store(path, spec_json, n_chunks, fields, layout, store_format=None):
    """The store of a sweep at ``path``: an existing one in its own format, else a new one.

    Parameters
    ----------
    path : str or Path
    spec_json : dict
        The sweep's specification (a store of another one is refused).
    n_chunks : int
    fields : dict
        name -> {"dtype", "unit", optional "shape" and "dims" of each point's value}.
    layout : StoreLayout
    store_format : {None, "zarr", "npz"}
        Format of a new store; None: Zarr when zarr 3 is installed, else npz (noted in the
        store's ``notes``). An existing store of the other format is refused.

    Returns
    -------
    ZarrStore or NpzStore
        Both have ``done``, ``rejected``, ``notes``, ``load``, ``write``, ``write_manifest``.
    """
    from qvsym.sweep.zarr_store import ZarrStore, is_zarr_store, zarr_missing

    if store_format not in (None, *STORE_FORMATS):
        raise InputError(f"unknown store format {store_format!r}: use 'zarr' or 'npz'")
    path = Path(path)
    npz = (path / MANIFEST).exists() or (path / "chunks").is_dir()
    existing = "zarr" if is_zarr_store(path) else "npz" if npz else None
    if existing and store_format and existing != store_format:
        raise InputError(f"store {path} is a {existing} store, not {store_format}: use a new folder for a "
                         f"{store_format} store")
    chosen = existing or store_format
    notes = []
    if chosen is None:
        missing = zarr_missing()
        chosen = "npz" if missing else "zarr"
        if missing:
            notes.append(f"store {path} written as npz chunks (format 1) because {missing}; "
                         "xarray cannot open it while it runs")
    if chosen == "npz" and path.suffix == ".zarr" and existing is None:
        raise InputError(f"store {path} is named .zarr but would be written as npz chunks: "
                         f"{zarr_missing() or 'give a folder name without .zarr for an npz store'}")
    if chosen == "zarr":
        return ZarrStore(path, spec_json, n_chunks, fields, layout)
    store = NpzStore(path, spec_json, n_chunks, {k: v["dtype"] for k, v in fields.items()})
    store.notes += notes
    return store


class NpzStore:
    """The npz folder of one sweep's results (format 1, see the module docstring).

    Parameters
    ----------
    path : str or Path
        The store folder; created if missing.
    spec_json : dict
        The sweep's specification as JSON-ready data (``SweepSpec.to_json()``).
    n_chunks : int
        Number of chunks of the sweep.
    fields : dict
        Expected chunk arrays: name -> dtype string; a chunk missing one is invalid.
    """

    def __init__(self, path, spec_json, n_chunks, fields):
        self.path = Path(path)
        self.spec_json = spec_json
        self.digest = spec_digest(spec_json)
        self.n_chunks = int(n_chunks)
        self.fields = dict(fields)
        self.done = {}  # index -> {"sha256", "bytes"}
        self.notes = []
        self.rejected = []  # (index, reason) found while opening
        self._verified = {}  # index -> arrays decoded and verified while opening
        self._last_manifest = 0.0
        self._open()

    # ------------------------------------------------------------------ opening
    def _open(self):
        if self.path.exists() and not self.path.is_dir():
            raise InputError(f"store {self.path} is a file, not a folder: give a folder for --store")
        mpath = self.path / MANIFEST
        if self.path.is_dir() and not mpath.exists() and not (self.path / "chunks").is_dir() \
                and any(self.path.iterdir()):
            raise InputError(f"{self.path} is not empty and is not a sweep store: give a new or empty folder "
                             "for --store")
        (self.path / "chunks").mkdir(parents=True, exist_ok=True)
        if mpath.exists():
            try:
                manifest = json.loads(mpath.read_text())
                stored_spec = manifest["spec"]
                entries = manifest.get("chunks", {})
            except (ValueError, KeyError, TypeError):
                raise InputError(
                    f"store {self.path} has an unreadable manifest.json: delete the folder or use a new --store"
                ) from None
            if spec_digest(stored_spec) != self.digest:
                where = first_difference(stored_spec, self.spec_json) or "specification"
                raise InputError(
                    f"store {self.path} holds a different sweep (differs in {where}): "
                    "use a new --store folder, or delete this one to start over"
                )
            for key, entry in entries.items():
                self._check_listed(int(key), entry)
        self._adopt_unlisted()
        self.write_manifest(force=True)

    def chunk_path(self, index) -> Path:
        return self.path / "chunks" / f"chunk-{int(index):06d}.npz"

    def _check_listed(self, index, entry):
        p = self.chunk_path(index)
        try:
            data = p.read_bytes()
        except OSError:
            self.rejected.append((index, "file missing"))
            return
        if len(data) != entry.get("bytes") or hashlib.sha256(data).hexdigest() != entry.get("sha256"):
            self.rejected.append((index, "checksum or size mismatch"))
            return
        arrays = self._decode(index, data)
        if arrays is None:
            return
        self.done[index] = dict(entry)
        self._verified[index] = arrays

    def _adopt_unlisted(self):
        # A chunk whose file was written but whose manifest update was lost (crash in between,
        # or throttled manifest writes) is adopted if its embedded checksums hold.
        for p in sorted((self.path / "chunks").glob("chunk-*.npz")):
            try:
                index = int(p.stem.split("-")[1])
            except (IndexError, ValueError):  # fallback: a file not named chunk-<n> is no chunk of this store
                continue
            if index in self.done or any(i == index for i, _ in self.rejected) or index >= self.n_chunks:
                continue
            data = p.read_bytes()
            arrays = self._decode(index, data)
            if arrays is not None:
                self.done[index] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
                self._verified[index] = arrays
        for index, reason in self.rejected:
            log.warning("store %s: chunk %d is invalid (%s); it will be recomputed", self.path, index, reason)

    def _decode(self, index, data):
        """Arrays of a chunk file, or None (and a note in ``rejected``) if it is not valid."""
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            self.rejected.append((index, f"unreadable: {type(exc).__name__}"))
            return None
        try:
            meta = json.loads(str(arrays.pop("_meta")))
        except (KeyError, ValueError):
            self.rejected.append((index, "no metadata"))
            return None
        if meta.get("spec_digest") != self.digest or meta.get("index") != index:
            self.rejected.append((index, "written by another sweep or for another chunk"))
            return None
        if set(arrays) != set(self.fields) or payload_checksum(arrays) != meta.get("payload_sha256"):
            self.rejected.append((index, "payload checksum mismatch"))
            return None
        return arrays

    # ------------------------------------------------------------------ use
    def load(self, index):
        """Arrays of a finished chunk (dict), or None if its file no longer verifies."""
        entry = self.done.get(index)
        if entry is None:
            return None
        if index in self._verified:  # read and verified moments ago, when the store was opened
            return self._verified.pop(index)
        try:
            data = self.chunk_path(index).read_bytes()
        except OSError:  # fallback: an unreadable file fails the checksum below and is recorded as rejected
            data = b""
        if len(data) != entry["bytes"] or hashlib.sha256(data).hexdigest() != entry["sha256"]:
            self.rejected.append((index, "changed on disk"))
            del self.done[index]
            return None
        arrays = self._decode(index, data)
        if arrays is None:
            del self.done[index]
        return arrays

    def write(self, index, arrays):
        """Store the arrays of a finished chunk atomically and record it in the manifest."""
        arrays = {k: np.asarray(v) for k, v in arrays.items()}
        meta = {"index": int(index), "spec_digest": self.digest, "payload_sha256": payload_checksum(arrays)}
        buf = io.BytesIO()
        np.savez(buf, _meta=np.array(canonical_json(meta)), **arrays)
        data = buf.getvalue()
        write_bytes_atomic(self.chunk_path(index), data)
        self.done[int(index)] = {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
        self.write_manifest()

    def write_manifest(self, force=False, min_interval=0.5):
        """Rewrite manifest.json (atomically); throttled to one write per ``min_interval`` s.

        Throttling loses nothing: chunk files verify themselves and are adopted on reopening.
        """
        now = time.monotonic()
        if not force and now - self._last_manifest < min_interval:
            return
        from qvsym import __version__

        manifest = {
            "format": STORE_FORMAT,
            "qvsym_version": __version__,
            "spec_digest": self.digest,
            "spec": self.spec_json,
            "n_chunks": self.n_chunks,
            "chunks_done": len(self.done),
            "chunks": {str(i): self.done[i] for i in sorted(self.done)},
        }
        write_text_atomic(self.path / MANIFEST, json.dumps(manifest, sort_keys=True, indent=1) + "\n")
        self._last_manifest = now

    format = "npz"

    def missing(self):
        return [i for i in range(self.n_chunks) if i not in self.done]

    def __repr__(self):
        return f"NpzStore({os.fspath(self.path)!r}, {len(self.done)}/{self.n_chunks} chunks done)"


#: The npz store's former name.
SweepStore = NpzStore
