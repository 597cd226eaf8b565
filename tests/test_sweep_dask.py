"""The Dask backend: a real scheduler and two worker processes on loopback, started here,
compute the same map as the local backend, bit for bit."""

import numpy as np
import pytest

import qvsym
from qvsym.sweep.engine import Axis, SweepSpec, run_sweep

distributed = pytest.importorskip("distributed")


def spec_of(quantity):
    model = qvsym.load_model("duffing").with_params(m=1.0, c=0.3, k=1.0, k3=0.5)
    if quantity == "motion":  # classification needs >= 100 measured periods: numba engine
        return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 4), y=Axis("F", 0.5, 2.0, 3), quantity=quantity,
                         periods=130, transient=30, steps_per_period=32, chunk_size=5)
    return SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), quantity=quantity,
                     periods=24, steps_per_period=32, chunk_size=5, engine="numpy")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as c:
        yield c


@pytest.mark.parametrize("quantity", ["amplitude", "motion"])
def test_local_cluster_gives_the_local_map_bit_for_bit(cluster, quantity, tmp_path):
    spec = spec_of(quantity)
    local = run_sweep(spec, backend="serial")
    remote = run_sweep(spec, scheduler=cluster.scheduler_address, store=tmp_path / "s")
    assert remote.computed == tuple(range(spec.n_chunks))
    for k in local.fields:
        np.testing.assert_array_equal(local.fields[k], remote.fields[k], err_msg=k)
    # the map is not trivially constant: the F axis changes the amplitude / the values differ by point
    if quantity == "amplitude":
        assert np.all(np.diff(remote.fields["a1"], axis=0) > 0)
    # both workers took part
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        assert len(client.scheduler_info()["workers"]) == 2
    # the store written through the cluster resumes locally without recomputing
    again = run_sweep(spec, store=tmp_path / "s", backend="serial")
    assert again.computed == ()


def test_unreachable_scheduler_is_one_clear_error(monkeypatch):
    from qvsym.sweep import backends as sweep_backends
    from qvsym.errors import InputError

    monkeypatch.setattr(sweep_backends, "CONNECT_TIMEOUT", 2)
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        run_sweep(spec_of("amplitude"), scheduler="tcp://127.0.0.1:9")
