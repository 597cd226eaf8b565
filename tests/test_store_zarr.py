"""The sweep store on Zarr keeps the npz store's guarantees and is readable by xarray as it grows.

A chunk is trusted only with its receipt (digest, payload and file SHA-256); a truncated,
corrupted or foreign chunk is recomputed and said so; another sweep's store is refused; a sweep
killed with SIGKILL resumes to a store identical byte for byte to an uninterrupted run's; a
half-finished store opened by ``xarray.open_zarr`` gives the finished chunks and NaN elsewhere.
The reference values are the same sweep run without a store (bit for bit, as tests/test_sweep.py).
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.errors import InputError
from qvsym.sweep.engine import Axis, SweepSpec, compute_chunk, run_sweep
from qvsym.sweep.map_labelled import store_fields, store_layout
from qvsym.sweep.store import NpzStore, open_store
from qvsym.sweep.zarr_store import ZarrStore
from sigkill import kill_when

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")

ARGS = ["duffing", "--set", "k3=0.5", "--x", "w=0.5:2:6", "--y", "F=0.5:2:4", "--quantity", "amplitude",
        "--periods", "16", "--steps-per-period", "32", "--chunk-size", "1", "--workers", "1",
        "--engine", "numpy", "--quiet"]


def spec(**kw):
    model = qvsym.load_model("duffing").with_params(k3=0.5)
    args = dict(quantity="amplitude", periods=16, steps_per_period=32, chunk_size=1, engine="numpy")
    args.update(kw)
    return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), **args)


def files(root):
    """relative path -> bytes of every file under a store folder."""
    root = Path(root)
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def assert_same_fields(a, b):
    for k in a.fields:
        np.testing.assert_array_equal(a.fields[k], b.fields[k], err_msg=k)


def test_a_new_store_is_zarr_and_is_reused(tmp_path):
    first = run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial")
    assert (tmp_path / "s" / "zarr.json").is_file() and first.messages == ()
    again = run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial")
    assert again.computed == () and again.reused == tuple(range(5))
    assert_same_fields(first, again)
    ds = xr.open_zarr(tmp_path / "s")
    grid = ds.set_index(point=["F", "omega"]).unstack("point")
    np.testing.assert_array_equal(grid["a1"].transpose("F", "omega").values, first.fields["a1"])
    assert ds["omega"].attrs["units"] == "rad/s" and ds["a1"].attrs["units"] == "m"
    assert ds.attrs["param_k3"] == 0.5 and ds["a1"].encoding["chunks"] == (5,)


def test_truncated_corrupted_foreign_and_unreceipted_chunks_are_recomputed(tmp_path):
    store = tmp_path / "s"
    clean = run_sweep(spec(chunk_size=5), store=store, backend="serial")
    # 1: a chunk file truncated as by a crash; 2: one flipped byte; 3: the receipt of another sweep
    data = (store / "a1" / "c" / "1").read_bytes()
    (store / "a1" / "c" / "1").write_bytes(data[: len(data) // 2])
    data = bytearray((store / "max_abs" / "c" / "2").read_bytes())
    data[len(data) // 2] ^= 0xFF
    (store / "max_abs" / "c" / "2").write_bytes(bytes(data))
    run_sweep(spec(chunk_size=5, periods=17), store=tmp_path / "other", backend="serial")
    (store / "receipts" / "chunk-000003.json").write_bytes((tmp_path / "other" / "receipts" /
                                                            "chunk-000003.json").read_bytes())
    # 4: no receipt (killed between the data and the receipt): not finished, recomputed silently
    (store / "receipts" / "chunk-000004.json").unlink()
    resumed = run_sweep(spec(chunk_size=5), store=store, backend="serial")
    assert resumed.computed == (1, 2, 3, 4) and resumed.reused == (0,)
    assert len(resumed.messages) == 3
    assert "chunk 1" in resumed.messages[0] and "a1/c/1 truncated or changed" in resumed.messages[0]
    assert "another sweep" in resumed.messages[2]
    assert_same_fields(clean, resumed)
    run_sweep(spec(chunk_size=5), store=tmp_path / "reference", backend="serial")
    assert files(store) == files(tmp_path / "reference")   # recomputed chunks written byte for byte again
    again = run_sweep(spec(chunk_size=5), store=store, backend="serial")
    assert again.computed == () and again.messages == ()


def test_another_sweep_and_another_format_are_refused(tmp_path):
    run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial")
    with pytest.raises(InputError, match=r"different sweep \(differs in settings.periods\)"):
        run_sweep(spec(chunk_size=5, periods=17), store=tmp_path / "s", backend="serial")
    with pytest.raises(InputError, match="is a zarr store, not npz"):
        run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial", store_format="npz")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("mine")
    with pytest.raises(InputError, match="not a sweep store"):
        run_sweep(spec(chunk_size=5), store=tmp_path / "notes", backend="serial")


def test_without_zarr_the_store_is_npz_and_says_so(tmp_path, monkeypatch):
    import qvsym.sweep.zarr_store as zs

    monkeypatch.setattr(zs, "zarr_missing", lambda: 'zarr is not installed (pip install "qvsym[xarray]")')
    result = run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial")
    assert (tmp_path / "s" / "manifest.json").is_file() and not (tmp_path / "s" / "zarr.json").exists()
    assert any("written as npz chunks" in m and "qvsym[xarray]" in m for m in result.messages)
    with pytest.raises(InputError, match=r"named \.zarr but would be written as npz.*qvsym\[xarray\]"):
        run_sweep(spec(chunk_size=5), store=tmp_path / "s.zarr", backend="serial")


def test_an_old_npz_store_is_resumed_as_npz(tmp_path):
    sp = spec(chunk_size=5)
    first = run_sweep(sp, store=tmp_path / "old", backend="serial", store_format="npz")
    (tmp_path / "old" / "chunks" / "chunk-000002.npz").unlink()
    resumed = run_sweep(sp, store=tmp_path / "old", backend="serial")   # default format: the store's own
    assert resumed.computed == (2,) and resumed.messages[0].startswith("chunk 2 in the store was invalid")
    assert not (tmp_path / "old" / "zarr.json").exists()
    assert_same_fields(first, resumed)
    store = open_store(tmp_path / "old", sp.to_json(), sp.n_chunks, store_fields(sp), store_layout(sp))
    assert isinstance(store, NpzStore) and len(store.done) == 5


def test_open_zarr_on_a_half_finished_store_gives_finished_chunks_and_nan(tmp_path):
    sp = spec(chunk_size=5)
    store = open_store(tmp_path / "s", sp.to_json(), sp.n_chunks, store_fields(sp), store_layout(sp))
    assert isinstance(store, ZarrStore)
    done = {0: compute_chunk(sp, 0), 3: compute_chunk(sp, 3)}
    for i, arrays in done.items():
        store.write(i, arrays)
    ds = xr.open_zarr(tmp_path / "s").load()
    for name in ("a1", "max_abs", "diverged"):
        values = ds[name].values
        for i in range(sp.n_chunks):
            part = values[i * 5:(i + 1) * 5]
            if i in done:
                np.testing.assert_array_equal(part, done[i][name], err_msg=f"{name} chunk {i}")
            else:
                assert np.all(np.isnan(part)), f"{name} chunk {i} should read as NaN"
    np.testing.assert_array_equal(ds["omega"].values, np.tile(sp.x.values, 4))   # coordinates from the start
    resumed = run_sweep(sp, store=tmp_path / "s", backend="serial")
    assert resumed.reused == (0, 3)
    assert_same_fields(resumed, run_sweep(sp, backend="serial"))


def test_road_grid_store_is_a_labelled_zarr_store(tmp_path):
    kw = dict(classes="BC", seeds=(0, 1), duration=10.0, backend="serial", store=tmp_path / "grid")
    grid = qvsym.road_grid("quarter-car-2dof", [15.0, 25.0], **kw)
    ds = xr.open_zarr(tmp_path / "grid")
    assert list(ds["road_class"].values) == ["B", "B", "C", "C", "B", "B", "C", "C"]
    assert ds["aw"].attrs["units"] == "m/s^2" and ds["speed"].attrs["units"] == "m/s"
    np.testing.assert_array_equal(ds["aw"].values, grid.fields["aw"].ravel())
    again = qvsym.road_grid("quarter-car-2dof", [15.0, 25.0], **kw)
    assert again.computed == () and len(again.reused) == 4


def test_sigkill_then_resume_gives_an_identical_zarr_store(tmp_path):
    store = tmp_path / "store"
    receipts = store / "receipts"
    kill_when([sys.executable, "-m", "qvsym", "map", *ARGS, "--store", str(store)],
              lambda: receipts.is_dir() and len(list(receipts.glob("chunk-*.json"))) >= 4)
    done = sorted(int(p.stem[6:]) for p in receipts.glob("chunk-*.json"))
    assert 4 <= len(done) < 24
    stamps = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for i in done for p in
              [receipts / f"chunk-{i:06d}.json", store / "a1" / "c" / str(i)]}
    half = xr.open_zarr(store).load()
    uninterrupted = run_sweep(spec(), store=tmp_path / "clean", backend="serial")
    for i in done:   # what xarray reads of the killed sweep: the finished chunks, as computed
        assert half["a1"].values[i] == uninterrupted.fields["a1"].ravel()[i]

    resumed = run_sweep(spec(), store=store, backend="serial")
    assert resumed.reused == tuple(done)
    assert resumed.computed == tuple(i for i in range(24) if i not in done)
    for p, stamp in stamps.items():   # finished chunks were not rewritten
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == stamp
    assert_same_fields(resumed, uninterrupted)
    assert files(store) == files(tmp_path / "clean")   # the same store, byte for byte
    assert json.loads((store / "receipts" / "chunk-000000.json").read_text())["index"] == 0


def test_bench_store_rows_read_back_what_they_wrote():
    from qvsym.bench.store import run

    rows = run(quick=True)
    cases = [r.case for r in rows]
    assert len(rows) == 7 and any(c.startswith("write, amplitude") for c in cases)
    for r in rows:
        assert np.isfinite(r.value) and r.value > 0
        if r.baseline_name == "npz store":
            assert r.extra["verified"] is True and r.ratio == pytest.approx(r.baseline / r.value)


def test_temporary_files_of_a_killed_write_are_removed_and_said(tmp_path):
    first = run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial")
    (tmp_path / "s" / "a1" / "c" / "2.0f3a.partial").write_bytes(b"half a chunk")
    (tmp_path / "s" / "receipts" / ".chunk-000002.json.x1.tmp").write_text("{")
    again = run_sweep(spec(chunk_size=5), store=tmp_path / "s", backend="serial")
    assert again.computed == () and again.messages == (f"store {tmp_path / 's'}: removed 2 temporary file(s) of "
                                                      "writes interrupted by a crash",)
    assert not list((tmp_path / "s").rglob("*.partial")) and not list((tmp_path / "s").rglob("*.tmp"))
    assert_same_fields(first, again)
