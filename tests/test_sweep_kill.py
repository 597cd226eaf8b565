"""A sweep killed with SIGKILL leaves no process behind (issue: pool workers outlived their parent).

The test starts a real ``qvsym map`` with two worker processes, waits until both workers are
computing, kills the parent with SIGKILL and checks that every process the parent had started
(the pool workers and multiprocessing's resource tracker) is gone a few seconds later. Only the
recorded process ids are ever signalled.
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or not Path("/proc/self/stat").exists(),
                                reason="reads the process table from /proc (Linux)")


def _stat(pid):
    """(state, cpu seconds) of a process, None if it does not exist."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text[text.rindex(")") + 2:].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return fields[0], (int(fields[11]) + int(fields[12])) / ticks


def _alive(pid):
    st = _stat(pid)
    return st is not None and st[0] not in ("Z", "X")  # a zombie holds no memory and runs nothing


def _children(pid):
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def _cmdline(pid):
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def test_sigkill_of_a_running_map_leaves_no_worker(tmp_path):
    cmd = [sys.executable, "-m", "qvsym", "map", "quarter-vehicle", "--x", "w=5:40:40", "--y", "me=1:20:8",
           "--workers", "2", "--chunk-size", "4", "--quiet", "--store", str(tmp_path / "store")]
    parent = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    seen = set()
    try:
        deadline = time.monotonic() + 240
        busy = []
        while time.monotonic() < deadline and parent.poll() is None:
            kids = _children(parent.pid)
            seen.update(kids)
            workers = [k for k in kids if "spawn_main" in _cmdline(k)]
            busy = [w for w in workers if (_stat(w) or ("X", 0.0))[1] > 1.0]
            if len(busy) >= 2:
                break
            time.sleep(0.2)
        assert parent.poll() is None, "the map finished before its workers could be observed"
        assert len(busy) >= 2, f"two busy pool workers expected, found {busy} among {sorted(seen)}"
        seen.update(_children(parent.pid))
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=30)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 5 and any(_alive(p) for p in seen):
            time.sleep(0.1)
        left = {p: _cmdline(p) for p in seen if _alive(p)}
        assert not left, f"processes still running {time.monotonic() - t0:.1f} s after SIGKILL of the map: {left}"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait(timeout=30)
        for p in seen:
            if _alive(p):
                os.kill(p, signal.SIGKILL)
