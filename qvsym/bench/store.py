"""Bench group "store": the sweep store on Zarr (format 2) against the npz store (format 1).

The chunks are real: an amplitude map and a Poincare (bifurcation-diagram) sweep of Duffing's
oscillator are computed once (numpy engine, short runs, not timed), then written chunk by chunk
into each store as :func:`qvsym.sweep.engine.run_sweep` writes them (write), the store reopened
and every chunk read and verified against its checksums as a resumed run does (read), and the
folder's size on disk measured. Ratios are npz / Zarr (> 1: Zarr is faster or smaller); the
time to compute a chunk is given beside them (``extra``), since the store's cost matters only
against it. A last
row times ``xarray.open_zarr(...).load()`` of the Zarr store (what a user reading the running
sweep pays) against qvsym's own verified read.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from . import Row

GROUP = "store"


def _spec(quantity, quick):
    from qvsym.model.catalog import load_model
    from qvsym.sweep.engine import Axis, SweepSpec

    model = load_model("duffing").with_params(k3=0.5)
    if quantity == "amplitude":
        nx, ny = (50, 10) if quick else (200, 40)
        return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, nx), y=Axis("F", 0.5, 2.0, ny), quantity="amplitude",
                         periods=16, steps_per_period=32, chunk_size=64, engine="numpy")
    return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 64 if quick else 256), quantity="poincare",
                     periods=80, transient=16, steps_per_period=32, chunk_size=16, engine="numpy")


def _size(path):
    return sum(p.stat().st_size for p in Path(path).rglob("*") if p.is_file())


def _write_read(spec, chunks, fmt, folder):
    from qvsym.sweep.map_labelled import store_fields, store_layout
    from qvsym.sweep.store import open_store

    path = Path(folder) / fmt
    fields, layout = store_fields(spec), store_layout(spec)
    t0 = time.perf_counter()
    store = open_store(path, spec.to_json(), spec.n_chunks, fields, layout, store_format=fmt)
    for i, arrays in enumerate(chunks):
        store.write(i, arrays)
    store.write_manifest(force=True)
    t_write = time.perf_counter() - t0
    t0 = time.perf_counter()
    store = open_store(path, spec.to_json(), spec.n_chunks, fields, layout)
    got = [store.load(i) for i in range(spec.n_chunks)]
    t_read = time.perf_counter() - t0
    ok = all(g is not None and all((g[k] == c[k]).all() or k == "poincare" for k in c) for g, c in zip(got, chunks))
    return t_write, t_read, _size(path), ok and not store.rejected, path


def run(quick: bool):
    from qvsym.sweep.engine import compute_chunk
    from qvsym.sweep.zarr_store import zarr_missing

    rows = []
    missing = zarr_missing()
    if missing:
        return [Row(GROUP, "Zarr store against npz store", float("nan"), "s", extra={"note": missing})]
    import xarray

    for quantity in ("amplitude", "poincare"):
        spec = _spec(quantity, quick)
        t0 = time.perf_counter()
        chunks = [compute_chunk(spec, i) for i in range(spec.n_chunks)]
        per_chunk = (time.perf_counter() - t0) / spec.n_chunks   # what a chunk costs to compute (context)
        what = f"{quantity} sweep, {spec.n_chunks} chunks of {spec.chunk_size} points"
        folder = tempfile.mkdtemp(prefix="qvsym-bench-store-")
        try:
            zw, zr, zs, zok, zpath = _write_read(spec, chunks, "zarr", folder)
            nw, nr, ns, nok, _ = _write_read(spec, chunks, "npz", folder)
            common = {"verified": bool(zok and nok), "points": spec.n_points,
                      "compute_s_per_chunk (numpy engine, short run)": per_chunk}
            rows.append(Row(GROUP, f"write, {what}: Zarr vs npz", zw, "s", baseline=nw, baseline_name="npz store",
                            ratio=nw / zw, extra=common))
            rows.append(Row(GROUP, f"reopen + verified read, {what}: Zarr vs npz", zr, "s", baseline=nr,
                            baseline_name="npz store", ratio=nr / zr, extra=common))
            rows.append(Row(GROUP, f"size on disk, {what}: Zarr vs npz", zs / 1e3, "kB", baseline=ns / 1e3,
                            baseline_name="npz store", ratio=ns / zs, extra=common))
            if quantity == "amplitude":
                t0 = time.perf_counter()
                with xarray.open_zarr(zpath) as ds:
                    ds.load()
                tx = time.perf_counter() - t0
                rows.append(Row(GROUP, f"xarray.open_zarr + load, {what}", tx, "s", baseline=zr,
                                baseline_name="qvsym verified read (Zarr)", ratio=zr / tx))
        finally:
            shutil.rmtree(folder, ignore_errors=True)
    return rows
