"""The plan of a Newmark run (what every engine needs besides the batch arrays) and the
raw output arrays an engine fills; shared by the numpy engine and the compiled kernel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["NewmarkPlan", "empty_outputs", "RECORDS"]

#: what :func:`qvsym.time.newmark.simulate` keeps of the time history: nothing but the
#: summaries, every ``decimate``-th step of the whole run, or of the steady state only
RECORDS = ("summary", "all", "steady")


@dataclass(frozen=True)
class NewmarkPlan:
    """Everything an engine needs besides the batch arrays (see :func:`simulate`).

    ``record`` says which steps are stored densely: none ("summary"), every ``decimate``-th
    step from t = 0 ("all") or from the end of the transient ("steady").
    """

    steps_per_period: int
    periods: int
    transient: int
    beta: float
    gamma: float
    bound: float
    tol: float
    max_iter: int
    decimate: int
    record: str
    max_harmonic: int
    subharmonic: int

    @property
    def total_steps(self) -> int:
        return self.periods * self.steps_per_period

    @property
    def store(self) -> bool:
        """True when a dense history is kept."""
        return self.record != "summary"

    @property
    def store_first(self) -> int:
        """First stored step (0, or the end of the transient for record "steady")."""
        return self.transient * self.steps_per_period if self.record == "steady" else 0

    @property
    def n_stored(self) -> int:
        """Stored samples per trajectory: steps store_first, store_first + decimate, ..."""
        if not self.store:
            return 0
        return (self.total_steps - self.store_first) // self.decimate + 1

    @property
    def dft_start(self) -> int:
        """First period of the DFT window: the last whole multiple of v periods."""
        steady = self.periods - self.transient
        return self.periods - (steady // self.subharmonic) * self.subharmonic

    def trig_table(self):
        """cos and sin of k theta at the v S steps of one period of theta, shape (v S, H + 1)."""
        vs = self.subharmonic * self.steps_per_period
        theta = 2 * np.pi * np.arange(vs) / vs
        k = np.arange(self.max_harmonic + 1)
        return np.cos(np.outer(theta, k)), np.sin(np.outer(theta, k))


def empty_outputs(n, B, plan):
    """The raw output arrays an engine fills for B trajectories of n DOF under ``plan``."""
    nan = np.nan
    K = plan.periods - plan.transient + 1
    return {
        "q": np.full((n, B), nan), "qd": np.full((n, B), nan),
        "poincare": np.full((2 * n, K, B), nan),
        "coef": np.zeros((n, 2 * plan.max_harmonic + 1, B)),
        "max_abs": np.zeros((n, B)),
        "dense_q": np.full((n, plan.n_stored, B), nan),
        "dense_qd": np.full((n, plan.n_stored, B), nan),
        "fail_step": np.full(B, -1, dtype=np.int64),
        "failure": np.zeros(B, dtype=np.int64),
        "iterations": 0, "steps": 0,
    }
