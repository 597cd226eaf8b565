"""Memory of a benchmarked call, measured in the process that makes it (MB = 2^20 bytes).

``resource.getrusage(RUSAGE_SELF).ru_maxrss`` is not the peak of a child process on Linux: a
child started by ``subprocess`` from a large process inherits the parent's high-water mark
across fork + exec (a simulate run of 161 MB was reported as 555 MB from inside ``qvsym
bench``). The kernel's ``VmHWM`` line of ``/proc/self/status`` belongs to the address space of
the running program and starts afresh at exec, so it is used where ``/proc`` exists;
``ru_maxrss`` is only the fallback (and says so). What the call itself allocates is measured
separately by ``tracemalloc`` (numpy reports its buffers to it), which no inherited number can
disturb.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tracemalloc
from contextlib import contextmanager

__all__ = ["peak_rss_mb", "rss_mb", "traced", "run_child"]

_STATUS = "/proc/self/status"


def _status_mb(key):
    """The ``key`` line of /proc/self/status in MB, or None without /proc."""
    try:
        with open(_STATUS) as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1]) / 1024.0  # kB
    except OSError:  # fallback: no /proc here; the row shows None for the memory figure
        pass
    return None


def peak_rss_mb():
    """(peak resident memory of this process in MB, source): ``VmHWM`` from /proc, else
    ``ru_maxrss`` (which on Linux may include the high-water mark of the parent)."""
    hwm = _status_mb("VmHWM")
    if hwm is not None:
        return hwm, "VmHWM"
    scale = 1024.0 * 1024.0 if sys.platform == "darwin" else 1024.0  # bytes on macOS, kB elsewhere
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / scale, "ru_maxrss"


def rss_mb():
    """Resident memory of this process now, MB (``VmRSS``; None without /proc)."""
    return _status_mb("VmRSS")


@contextmanager
def traced(report):
    """Trace Python and numpy allocations inside the block; on exit ``report["traced_peak_mb"]``
    is the peak of what the block allocated (MB) above what was live when it started."""
    started = tracemalloc.is_tracing()
    if not started:
        tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    try:
        yield report
    finally:
        report["traced_peak_mb"] = (tracemalloc.get_traced_memory()[1] - base) / 2.0 ** 20
        if not started:
            tracemalloc.stop()


def run_child(code, *args, timeout=3600):
    """Run ``code`` in a fresh interpreter with ``args``; the last line of its stdout is a
    JSON object, returned as a dict."""
    out = subprocess.run([sys.executable, "-c", code, *map(str, args)], check=True, capture_output=True,
                         text=True, timeout=timeout).stdout
    return json.loads(out.strip().splitlines()[-1])
