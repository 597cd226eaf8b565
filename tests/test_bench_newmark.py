"""The simulate rows of ``qvsym bench --only newmark``: the C baseline integrates the same
scheme as qvsym, and the fresh-process row measures that process, not the bench."""

import shutil
import sys

import numpy as np
import pytest

import qvsym
from qvsym.bench import newmark as bench_newmark
from qvsym.bench.memory import peak_rss_mb
from qvsym.time.newmark import integrate


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")
def test_c_baseline_is_the_same_scheme_as_the_kernel():
    B, periods, S = 5, 10, 64
    c = bench_newmark.c_baseline(B, periods, S)
    sim = integrate(qvsym.load_model("quarter-vehicle"), np.linspace(2.0, 30.0, B), periods=periods,
                    steps_per_period=S)
    # the same Newton iteration: equal iteration counts, and the same final states (the C loop
    # has the parameters as literals, so its products round differently: 1e-10, not bit for bit)
    assert c["newton_per_step"] == sim.newton_iterations / sim.steps
    assert c["sum_final_q"] == pytest.approx(float(sim.final_q.sum()), rel=1e-10)
    assert c["rate"] > 0 and c["cpu_rate"] > 0


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="VmHWM is read from /proc (Linux)")
def test_simulate_row_reports_the_child_not_the_bench_process():
    big = np.ones(400 * 2 ** 20 // 8)  # the bench process is large (touched, then freed)
    parent_peak, _ = peak_rss_mb()
    del big
    fresh = bench_newmark._simulate_in_fresh_process(3, 4, 16)
    assert fresh["steps"] == 3 * 4 * 16 and fresh["peak_source"] == "VmHWM"
    # an interpreter with numpy, scipy and numba: ~100-200 MB, its own, not the 400+ MB parent
    assert fresh["rss_before_mb"] <= fresh["peak_rss_mb"] < parent_peak - 150.0
    assert 0 <= fresh["traced_peak_mb"] < 5.0  # 3 trajectories x 4 periods: a few kB of outputs
    extra = bench_newmark._memory_extra(fresh)
    assert extra["memory_goal_met"] is (fresh["peak_rss_mb"] < 300.0)


@pytest.mark.parametrize("peak,met", [(161.0, True), (555.0, False)])
def test_memory_verdict_says_plainly_whether_the_goal_is_met(peak, met):
    extra = bench_newmark._memory_extra({"peak_rss_mb": peak, "peak_source": "VmHWM", "rss_before_mb": 150.0,
                                         "traced_peak_mb": 3.2})
    assert extra["memory_goal_met"] is met
    assert extra["memory_verdict"].endswith(("met" if met else "NOT met") + " (the call itself allocates 3.2 MB)")
