"""Benchmark harness behind ``qvsym bench``.

Each group is a module ``qvsym.bench.<group>`` exposing ``run(quick: bool) -> list[Row]``.
Speed is always reported as a ratio against a baseline measured in the same run (closed
form against AFT, batched against scalar, qvsym against a peer package), never as an
absolute target checked in tests.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import asdict, dataclass, field

__all__ = ["Row", "GROUPS", "run_groups", "timeit", "timed", "burn"]

GROUPS = ["codegen", "frc", "family", "piecewise", "newmark", "dynamics", "sweep", "loci", "torus"]
GROUPS.append("road")
GROUPS.append("steady_states")
GROUPS.append("store")
GROUPS.append("monodromy")


@dataclass
class Row:
    """One measurement. ``ratio`` = baseline / value for times (> 1: we are faster)."""

    group: str
    case: str
    value: float
    unit: str
    baseline: float | None = None
    baseline_name: str = ""
    ratio: float | None = None
    extra: dict = field(default_factory=dict)

    def as_dict(self):
        return asdict(self)


def timed(fn):
    """(seconds, result) of one call ``fn()``."""
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def burn(seconds):
    """CPU-bound pure Python for about ``seconds``: the control of a parallel speed-up (run in
    one process, then in each worker of a pool, it shows what the machine gives two workers)."""
    t0 = time.perf_counter()
    n = 0
    while time.perf_counter() - t0 < seconds:
        for i in range(10000):
            n += i * i
    return n


def timeit(fn, min_time=0.2, repeat=3):
    """Best-of-``repeat`` mean seconds per call of ``fn()``, each run at least ``min_time``."""
    fn()
    best = float("inf")
    for _ in range(repeat):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        best = min(best, dt / n)
    return best


def run_groups(groups=None, quick=False, progress=None):
    """Run the named groups (all available by default); return the rows."""
    rows = []
    for g in groups or GROUPS:
        try:
            mod = importlib.import_module(f"{__name__}.{g}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{__name__}.{g}" and groups is None:
                continue
            raise
        rows += mod.run(quick)
        if progress:
            progress(g)
    return rows
