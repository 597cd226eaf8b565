"""Bench group "sweep": chunk throughput on 1 and 2 local workers, and per-chunk overhead of
the process pool and the Dask backend.

- throughput: an amplitude map of quarter-vehicle (numba engine when installed), timed
  in this process (1 worker, baseline) and on a warm pool of 2 spawned processes; the ratio
  is the parallel speed-up (target >= 1.7 on a 2-core machine). Pool start-up and the
  per-process kernel compilation are reported separately (``extra``), since a long sweep
  pays them once.
- overhead: many trivial chunks (1 point, 1 period) through the pool and through a Dask
  LocalCluster of 2 worker processes on loopback; value = wall time per chunk minus the
  serial compute time per chunk (ms), against the serial time per chunk.
"""

from __future__ import annotations

import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor

from . import Row, burn, timed

GROUP = "sweep"


def _spec(n_omega, n_me, chunk_size, periods, steps_per_period):
    from qvsym.sweep.engine import Axis, SweepSpec

    return SweepSpec(model="quarter-vehicle", x=Axis("omega", 5.0, 40.0, n_omega), y=Axis("me", 2.0, 12.0, n_me),
                     quantity="amplitude", periods=periods, steps_per_period=steps_per_period, chunk_size=chunk_size)


def _warm(seconds):
    """Compile the kernels in a worker, then hold it so the other worker gets a warm-up too."""
    from qvsym.sweep.engine import compute_chunk

    compute_chunk(_spec(2, 1, 2, 2, 32), 0)
    time.sleep(seconds)
    return True


def _engine():
    """"numba" if the Newmark kernel of quarter-vehicle is available in this process, else "numpy"."""
    from qvsym.codegen.loader import time_domain
    from qvsym.model.catalog import load_model
    from qvsym.time import kernel as newmark_kernel

    model = load_model("quarter-vehicle")
    kernel, _ = newmark_kernel.get_kernel(model, time_domain(model))
    return "numba" if kernel is not None else "numpy"


def run(quick: bool):
    from qvsym.sweep.engine import compute_chunk, run_sweep

    rows = []
    engine = _engine()
    # ---- throughput: 1 worker (this process) vs a warm pool of 2 (about 1 s / 10 s of work)
    if engine == "numba":
        n_omega, n_me, chunk, spp = (32, 8, 16, 128) if quick else (64, 16, 64, 256)
    else:  # the numpy engine is ~100x slower per step: a smaller map of the same shape
        n_omega, n_me, chunk, spp = (16, 4, 8, 32) if quick else (32, 4, 16, 64)
    spec = _spec(n_omega, n_me, chunk, 300, spp)
    compute_chunk(_spec(2, 1, 2, 2, 32), 0)  # compile here first
    t1, serial = timed(lambda: run_sweep(spec, backend="serial"))
    ctx = multiprocessing.get_context("spawn")
    t_start, pool = timed(lambda: ProcessPoolExecutor(max_workers=2, mp_context=ctx))
    try:
        t_warm, _ = timed(lambda: [f.result() for f in [pool.submit(_warm, 1.0) for _ in range(2)]])
        t2, pooled = timed(lambda: run_sweep(spec, backend="processes", executor=pool))
        # control: how much parallelism does the machine give right now (other load)?
        w1 = burn(1.0)
        w2 = sum(f.result() for f in [pool.submit(burn, 1.0) for _ in range(2)])
        rows.append(Row(GROUP, "control: CPU-bound pure Python, 2 processes vs 1 (machine capacity)", w2 / w1,
                        "x", extra={"note": "about 2 on an idle 2-core machine; below, other load shares the cores"}))
        same = all((serial.fields[k] == pooled.fields[k]).all() for k in serial.fields if k != "diverged")
        steps = spec.n_points * spec.periods * spec.steps_per_period
        rows.append(Row(GROUP, f"amplitude map {n_omega}x{n_me}, {spec.n_chunks} chunks: 2 workers vs 1",
                        t2, "s", baseline=t1, baseline_name="1 worker (in process)", ratio=t1 / t2,
                        extra={"chunks_per_s_1": spec.n_chunks / t1, "chunks_per_s_2": spec.n_chunks / t2,
                               "steps_per_s_2": steps / t2, "pool_start_s": t_start,
                               "warm_up_s (spawn + compile, per worker in parallel)": t_warm,
                               "bit_identical": bool(same), "engine": engine}))
        # ---- per-chunk overhead, process pool
        tiny = _spec(40 if quick else 100, 1, 1, 1, 32)
        ts, _ = timed(lambda: run_sweep(tiny, backend="serial"))
        tp, _ = timed(lambda: run_sweep(tiny, backend="processes", executor=pool))
    finally:
        pool.shutdown()
    per = ts / tiny.n_chunks
    rows.append(Row(GROUP, f"process-pool overhead per chunk ({tiny.n_chunks} trivial chunks, 2 workers)",
                    1e3 * (tp / tiny.n_chunks - per / 2), "ms", baseline=1e3 * per,
                    baseline_name="serial compute per chunk"))
    # ---- per-chunk overhead, Dask LocalCluster
    try:
        import distributed
    except ImportError:  # pragma: no cover  # fallback: a row says distributed is not installed
        rows.append(Row(GROUP, "Dask overhead per chunk", float("nan"), "ms",
                        extra={"note": "distributed not installed: pip install -e '.[dask]' to measure"}))
        return rows
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=40) as cluster:
        with distributed.Client(cluster, set_as_default=False) as client:
            client.run(_warm, 0.0)
            td, _ = timed(lambda: run_sweep(tiny, scheduler=client))
            t8, dk = timed(lambda: run_sweep(spec, scheduler=client))
    rows.append(Row(GROUP, f"Dask overhead per chunk ({tiny.n_chunks} trivial chunks, LocalCluster 2 workers)",
                    1e3 * (td / tiny.n_chunks - per / 2), "ms", baseline=1e3 * per,
                    baseline_name="serial compute per chunk"))
    same = all((serial.fields[k] == dk.fields[k]).all() for k in serial.fields if k != "diverged")
    rows.append(Row(GROUP, f"amplitude map {n_omega}x{n_me} on Dask (2 workers) vs 1 worker", t8, "s",
                    baseline=t1, baseline_name="1 worker (in process)", ratio=t1 / t8,
                    extra={"bit_identical": bool(same)}))
    return rows
