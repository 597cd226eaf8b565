"""Where the chunks of a sweep run: in this process, a local process pool, or a Dask cluster.

Every backend calls the same pure function ``compute_chunk(spec, index)`` and yields
``(index, arrays)`` as chunks finish, in any order. Results never depend on the backend,
the number of workers or the order of completion: each chunk is a function of the
specification and its index alone, so they are bit-for-bit identical everywhere.

- ``"serial"``: one chunk after another in this process (no start-up cost).
- ``"processes"``: a :class:`concurrent.futures.ProcessPoolExecutor` with the ``spawn``
  start method (safe with numpy threads and numba) over ``workers`` processes (default: all
  cores). Every worker runs :func:`worker_initializer`, so it exits when the process that
  started it dies, even by SIGKILL: a killed ``qvsym map`` leaves nothing running. On Linux
  the kernel delivers SIGKILL to the worker at once (``prctl(PR_SET_PDEATHSIG)``; it fires
  when the *thread* that started the worker ends, which for the pool here is the thread
  that submits the chunks); everywhere a watcher thread also checks the parent twice a
  second (the compiled kernels release the GIL, so it runs during long calls too). A pool
  passed in as ``executor`` should be made with :func:`process_pool` (or with
  ``initializer=worker_initializer, initargs=(os.getpid(),)``) to get the same guarantee.
- ``"dask"``: a running ``dask.distributed`` scheduler at ``scheduler`` (for example
  ``tcp://10.0.0.5:8786``), or a ``distributed.Client`` object. The workers need qvsym
  installed (same version); they do not need the store folder, which only this process
  writes.
"""

from __future__ import annotations

import os
import sys
import threading
import time

from qvsym.errors import InputError

__all__ = ["BACKENDS", "run_chunks", "default_workers", "worker_initializer", "process_pool"]

BACKENDS = ("serial", "processes", "dask")
#: seconds to wait for a Dask scheduler to answer
CONNECT_TIMEOUT = 20


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover  # fallback: not Linux: every CPU counts
        return max(1, os.cpu_count() or 1)


#: seconds between two checks of the parent by a worker's watcher thread
WATCH_INTERVAL = 0.5


def _die_with_parent_linux():
    """Ask the kernel to SIGKILL this process when its parent thread ends (Linux only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(1, int(signal.SIGKILL), 0, 0, 0) == 0  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover  # fallback: no libc prctl; the watcher thread remains
        return False


def _watch_parent(parent_pid, interval):
    while True:
        time.sleep(interval)
        if os.getppid() != parent_pid:
            os._exit(1)


def worker_initializer(parent_pid, interval=WATCH_INTERVAL):
    """Initializer of sweep pool workers: exit as soon as the process ``parent_pid`` is gone.

    Sets the Linux parent-death signal, checks at once that the parent still lives (it may
    have died before the signal was set), then starts a daemon thread that polls the parent
    every ``interval`` seconds and ends the worker with ``os._exit`` when it is gone.
    """
    _die_with_parent_linux()
    if os.getppid() != int(parent_pid):
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(int(parent_pid), float(interval)), daemon=True,
                     name="qvsym-parent-watch").start()


def process_pool(workers):
    """A spawn-based process pool whose workers exit when this process dies."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(max_workers=int(workers), mp_context=multiprocessing.get_context("spawn"),
                               initializer=worker_initializer, initargs=(os.getpid(),))


def run_chunks(fn, spec, indices, backend="processes", workers=None, scheduler=None, executor=None):
    """Run ``fn(spec, i)`` for every ``i`` in ``indices``; yield ``(i, result)`` as they finish.

    Parameters
    ----------
    fn : callable
        A picklable top-level function ``(spec, index) -> dict of arrays``.
    spec : picklable
        The sweep specification passed to every call.
    indices : sequence of int
        Chunks to compute.
    backend : {"serial", "processes", "dask"}
    workers : int, optional
        Process count for ``"processes"`` (default: all cores).
    scheduler : str or distributed.Client, optional
        Scheduler address (or client) for ``"dask"``.
    executor : concurrent.futures.Executor, optional
        A running pool to use for ``"processes"`` instead of starting one (its workers stay
        warm between sweeps; ``workers`` is then its size). Make it with :func:`process_pool`
        so that its workers exit with this process.
    """
    indices = [int(i) for i in indices]
    if not indices:
        return
    if backend == "serial":
        for i in indices:
            yield i, fn(spec, i)
    elif backend == "processes":
        yield from _processes(fn, spec, indices, workers, executor)
    elif backend == "dask":
        yield from _dask(fn, spec, indices, scheduler)
    else:
        raise InputError(f"unknown sweep backend {backend!r}: use one of {', '.join(BACKENDS)}")


def _processes(fn, spec, indices, workers, executor=None):
    from concurrent.futures import FIRST_COMPLETED, wait

    workers = int(workers or getattr(executor, "_max_workers", 0) or default_workers())
    if workers < 1:
        raise InputError(f"--workers {workers}: use at least 1")
    workers = min(workers, len(indices))
    if workers == 1 and executor is None:
        for i in indices:
            yield i, fn(spec, i)
        return
    pool = executor or process_pool(workers)
    # Keep a bounded number of chunks in flight, so that a huge sweep does not pickle every
    # task up front and an interrupt loses little queued work.
    pending = {}
    try:
        todo = iter(indices)
        for i in todo:
            pending[pool.submit(fn, spec, i)] = i
            if len(pending) >= 2 * workers:
                break
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                i = pending.pop(fut)
                yield i, fut.result()
                nxt = next(todo, None)
                if nxt is not None:
                    pending[pool.submit(fn, spec, nxt)] = nxt
    finally:
        if executor is None:
            pool.shutdown(wait=True, cancel_futures=True)
        else:
            for fut in pending:
                fut.cancel()


def _dask(fn, spec, indices, scheduler):
    try:
        import distributed
    except ImportError:
        raise InputError(
            "--scheduler needs dask.distributed: pip install 'qvsym[dask]' (or 'dask[distributed]')"
        ) from None
    own = not isinstance(scheduler, distributed.Client)
    if own:
        if not scheduler:
            raise InputError("the dask backend needs a scheduler address, for example --scheduler tcp://host:8786")
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}; is it running?") from None
    else:
        client = scheduler
    try:
        spec_future = client.scatter(spec, broadcast=True, hash=False)
        futures = [client.submit(fn, spec_future, i, pure=False, retries=1) for i in indices]
        index_of = {f.key: i for f, i in zip(futures, indices)}
        for fut in distributed.as_completed(futures, loop=client.loop):
            i = index_of[fut.key]
            yield i, fut.result()
            fut.release()
    finally:
        if own:
            client.close()
