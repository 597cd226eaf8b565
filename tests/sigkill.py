"""Start a command, SIGKILL it once ``ready()`` holds (the kill-and-resume tests of the stores)."""

import os
import signal
import subprocess
import time


def kill_when(cmd, ready, timeout=120.0):
    """Run ``cmd``; as soon as ``ready()`` is true, SIGKILL it (only this process id). Fails if the
    command ends first or is not killed by the signal."""
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if ready():
                break
            time.sleep(0.01)
        assert proc.poll() is None, f"the command ended before it could be killed: {proc.stderr.read()[-500:]}"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
