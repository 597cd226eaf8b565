"""Kill and resume: a sweep killed by SIGKILL mid-way resumes from its store, recomputes only
the missing chunks and gives the uninterrupted result bit for bit (the npz store, format 1; the
Zarr store's kill test is tests/test_store_zarr.py)."""

import sys

import numpy as np

import qvsym
from qvsym.sweep.engine import Axis, SweepSpec, run_sweep
from qvsym.sweep.map_labelled import store_fields, store_layout
from qvsym.sweep.store import open_store
from sigkill import kill_when

ARGS = ["duffing", "--set", "k3=0.5", "--x", "w=0.5:2:6", "--y", "F=0.5:2:4", "--quantity", "amplitude",
        "--periods", "16", "--steps-per-period", "32", "--chunk-size", "1", "--workers", "1",
        "--engine", "numpy", "--quiet"]


def spec():
    model = qvsym.load_model("duffing").with_params(k3=0.5)
    return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), quantity="amplitude",
                     periods=16, steps_per_period=32, chunk_size=1, engine="numpy")


def test_sigkill_then_resume_equals_uninterrupted_run(tmp_path):
    store = tmp_path / "store"
    chunks = store / "chunks"
    open_store(store, spec().to_json(), 24, store_fields(spec()), store_layout(spec()), store_format="npz")
    kill_when([sys.executable, "-m", "qvsym", "map", *ARGS, "--store", str(store)],
              lambda: chunks.is_dir() and len(list(chunks.glob("chunk-*.npz"))) >= 4)
    finished = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in chunks.glob("chunk-*.npz")}
    done = sorted(int(name[6:12]) for name in finished)
    assert 4 <= len(done) < 24

    resumed = run_sweep(spec(), store=store, backend="serial")
    assert resumed.reused == tuple(done)
    assert resumed.computed == tuple(i for i in range(24) if i not in done)
    for name, stamp in finished.items():  # finished chunks were not rewritten
        p = chunks / name
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == stamp

    uninterrupted = run_sweep(spec(), backend="serial")
    for k in uninterrupted.fields:
        np.testing.assert_array_equal(resumed.fields[k], uninterrupted.fields[k], err_msg=k)
    assert np.all(np.isfinite(resumed.fields["max_abs"]))
