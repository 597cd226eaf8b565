"""The memory probes of ``qvsym bench`` measure the process that runs the call, not its parent."""

import sys

import numpy as np
import pytest

from qvsym.bench.memory import peak_rss_mb, rss_mb, run_child

# a child that allocates and touches MB megabytes (2^20 bytes) while traced, then reports
_CHILD = r"""
import json, sys
import numpy as np
from qvsym.bench.memory import peak_rss_mb, rss_mb, traced
mb = int(sys.argv[1])
report = {"rss_before_mb": rss_mb(), "peak_before_mb": peak_rss_mb()[0]}
with traced(report):
    block = np.ones(mb * 2 ** 20 // 8)  # ones, not zeros: every page is touched
    del block
report["peak_rss_mb"], report["source"] = peak_rss_mb()
print(json.dumps(report))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="VmHWM is read from /proc (Linux)")
def test_child_reports_its_own_peak_not_the_parents():
    # make this (parent) process's high-water mark large: 400 MB touched, then freed
    big = np.ones(400 * 2 ** 20 // 8)
    parent_peak, source = peak_rss_mb()
    del big
    assert source == "VmHWM" and parent_peak > 400
    child = run_child(_CHILD, 50)
    assert child["source"] == "VmHWM"
    # the call's own allocation, by tracemalloc (numpy reports its buffers): 50 MB
    assert child["traced_peak_mb"] == pytest.approx(50.0, rel=0.02)
    # the child's peak RSS grew by the ~50 MB it touched, and is its own: far below the
    # parent's 400+ MB (ru_maxrss of such a child reports the parent's high-water mark)
    grown = child["peak_rss_mb"] - child["rss_before_mb"]
    assert 45.0 < grown < 70.0
    assert child["peak_rss_mb"] < parent_peak - 250.0


def test_rss_probes_are_consistent():
    now = rss_mb()
    peak, _ = peak_rss_mb()
    if now is not None:  # /proc present
        assert 0 < now <= peak + 1e-9
    assert peak > 0
