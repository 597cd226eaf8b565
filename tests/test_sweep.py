"""The sweep engine: grid and chunks, exact values on a linear oscillator, store integrity,
resuming, refusal of a different sweep, and bit-identity across local backends."""

import json
import math

import numpy as np
import pytest

import qvsym
from qvsym.errors import InputError
from qvsym.sweep.engine import Axis, SweepSpec, compute_chunk, run_sweep

# duffing with k3 = 0 is the linear oscillator x'' + 0.3 x' + x = F cos(w t): exact steady state
LINEAR = dict(m=1.0, c=0.3, k=1.0, k3=0.0)


def linear_spec(quantity="amplitude", chunk_size=4, periods=20, steps_per_period=32, engine="numpy", **kw):
    """A 6 x 4 map (omega x F). The defaults are for engine tests (cheap, values compared bit
    for bit); the accuracy tests ask for more periods and steps."""
    model = qvsym.load_model("duffing").with_params(**LINEAR)
    return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), quantity=quantity,
                     periods=periods, steps_per_period=steps_per_period, chunk_size=chunk_size, engine=engine,
                     **kw)


def exact_amplitude(omega, F):
    m, c, k = LINEAR["m"], LINEAR["c"], LINEAR["k"]
    return F / np.sqrt((k - m * omega**2) ** 2 + (c * omega) ** 2)


def assert_same(a, b):
    assert a.fields.keys() == b.fields.keys()
    for k in a.fields:
        assert a.fields[k].dtype == b.fields[k].dtype
        np.testing.assert_array_equal(a.fields[k], b.fields[k], err_msg=k)  # bit for bit (NaN == NaN)


def test_grid_and_chunks():
    spec = linear_spec(chunk_size=5)
    assert spec.shape == (4, 6) and spec.n_points == 24 and spec.n_chunks == 5
    assert spec.chunk_points(4).tolist() == [20, 21, 22, 23]
    omega, params = spec.point_values([0, 7, 23])
    np.testing.assert_allclose(omega, [0.5, 0.8, 2.0])
    F = params[spec.model.parameter_names.index("F")]
    np.testing.assert_allclose(F, [0.5, 1.0, 2.0])
    assert np.all(params[spec.model.parameter_names.index("c")] == 0.3)


def test_amplitude_map_matches_exact_linear_response():
    result = run_sweep(linear_spec(periods=60, steps_per_period=128, engine="auto"), backend="serial")
    W, F = np.meshgrid(result.spec.x.values, result.spec.y.values)
    exact = exact_amplitude(W, F)
    # Newmark (average acceleration): O(dt^2) error, 3.2e-3 at 64 steps/period next to resonance,
    # so about 8e-4 at 128
    np.testing.assert_allclose(result.fields["a1"], exact, rtol=1.2e-3)
    np.testing.assert_allclose(result.fields["max_abs"], exact, rtol=1.2e-3)
    assert not result.fields["diverged"].any()
    assert result.computed == tuple(range(6)) and result.reused == ()


def test_chunk_function_is_pure_and_independent_of_order():
    spec = linear_spec()
    a = compute_chunk(spec, 3)
    compute_chunk(spec, 0)
    b = compute_chunk(spec, 3)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_process_pool_gives_the_serial_result_bit_for_bit():
    spec = linear_spec(chunk_size=3)
    serial = run_sweep(spec, backend="serial")
    pooled = run_sweep(spec, backend="processes", workers=2)
    assert_same(serial, pooled)


def test_store_reuses_finished_chunks(tmp_path):
    spec = linear_spec()
    first = run_sweep(spec, store=tmp_path / "s", backend="serial", store_format="npz")
    stamps = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "s" / "chunks").iterdir()}
    again = run_sweep(spec, store=tmp_path / "s", backend="serial", store_format="npz")
    assert again.computed == () and again.reused == tuple(range(6))
    assert stamps == {p.name: p.stat().st_mtime_ns for p in (tmp_path / "s" / "chunks").iterdir()}
    assert_same(first, again)
    manifest = json.loads((tmp_path / "s" / "manifest.json").read_text())
    assert manifest["chunks_done"] == 6 and manifest["spec"]["settings"]["periods"] == 20


def test_corrupted_truncated_and_foreign_chunks_are_recomputed(tmp_path):
    spec = linear_spec()
    store = tmp_path / "s"
    clean = run_sweep(spec, store=store, backend="serial", store_format="npz")
    chunks = store / "chunks"
    # 1: truncated as by a crash; 2: one flipped byte; 3: the file of another sweep's chunk 3
    data = (chunks / "chunk-000001.npz").read_bytes()
    (chunks / "chunk-000001.npz").write_bytes(data[: len(data) // 2])
    data = bytearray((chunks / "chunk-000002.npz").read_bytes())
    data[len(data) // 3] ^= 0xFF
    (chunks / "chunk-000002.npz").write_bytes(bytes(data))
    other = run_sweep(linear_spec(periods=21), store=tmp_path / "other", backend="serial", store_format="npz")
    assert not np.array_equal(other.fields["a1"], clean.fields["a1"])
    (chunks / "chunk-000003.npz").write_bytes((tmp_path / "other" / "chunks" / "chunk-000003.npz").read_bytes())
    # 4: listed in the manifest but deleted; 5: valid file whose manifest entry was lost
    (chunks / "chunk-000004.npz").unlink()
    manifest = json.loads((store / "manifest.json").read_text())
    del manifest["chunks"]["5"]
    (store / "manifest.json").write_text(json.dumps(manifest))
    resumed = run_sweep(spec, store=store, backend="serial", store_format="npz")
    assert resumed.computed == (1, 2, 3, 4)
    assert resumed.reused == (0, 5)
    assert len(resumed.messages) == 4
    assert_same(clean, resumed)


def test_store_of_a_different_sweep_is_refused(tmp_path):
    run_sweep(linear_spec(), store=tmp_path / "s", backend="serial")
    with pytest.raises(InputError, match=r"different sweep \(differs in settings.periods\)"):
        run_sweep(linear_spec(periods=21), store=tmp_path / "s", backend="serial")
    model = qvsym.load_model("duffing").with_params(**dict(LINEAR, c=0.31))
    spec = SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), periods=20,
                     steps_per_period=32, chunk_size=4, engine="numpy")
    with pytest.raises(InputError, match=r"differs in model.parameters.c"):
        run_sweep(spec, store=tmp_path / "s", backend="serial")
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("mine")
    with pytest.raises(InputError, match="not a sweep store"):
        run_sweep(linear_spec(), store=tmp_path / "notes", backend="serial")


@pytest.mark.parametrize("kw, message", [
    (dict(x=Axis("zeta", 0, 1, 3)), "neither omega nor a parameter"),
    (dict(x=Axis("k", 0.5, 2, 3)), "neither axis is omega"),
    (dict(x=Axis("omega", 0.5, 2, 3), y=Axis("w", 1, 2, 3)), "both axes"),
    (dict(x=Axis("omega", 0.0, 2, 3)), "positive"),
    (dict(x=Axis("omega", 0.5, 2, 3), quantity="colour"), "unknown quantity"),
    (dict(x=Axis("omega", 0.5, 2, 3), periods=10, transient=10), "transient"),
    (dict(x=Axis("omega", 0.5, 2, 3), x0=(1.0, 2.0)), "x0 needs 1"),
])
def test_bad_specifications_are_refused_with_one_line(kw, message):
    with pytest.raises(InputError, match=message) as info:
        SweepSpec(model=qvsym.load_model("duffing"), **kw)
    assert "\n" not in str(info.value)


def test_axis_over_a_parameter_at_fixed_omega():
    model = qvsym.load_model("duffing").with_params(**LINEAR)
    spec = SweepSpec(model=model, x=Axis("F", 0.5, 2.0, 4), omega=1.3, periods=60, steps_per_period=128,
                     chunk_size=4)
    result = run_sweep(spec, backend="serial")
    np.testing.assert_allclose(result.fields["a1"], exact_amplitude(1.3, spec.x.values), rtol=1.2e-3)
    assert math.isclose(result.to_json()["spec"]["settings"]["omega"], 1.3)


def test_a_worker_of_another_qvsym_version_refuses_the_chunk(tmp_path):
    from dataclasses import replace

    old = replace(linear_spec(), qvsym_version="0.0.1")
    with pytest.raises(InputError, match="install the same version on every Dask worker"):
        compute_chunk(old, 0)
    run_sweep(linear_spec(), store=tmp_path / "s", backend="serial")
    with pytest.raises(InputError, match="differs in qvsym_version"):
        run_sweep(old, store=tmp_path / "s", backend="serial")
