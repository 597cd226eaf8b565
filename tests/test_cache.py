"""The generated-module cache under concurrency and corruption."""

import os
import subprocess
import sys

import numpy as np

import qvsym

SCRIPT = r"""
import numpy as np, qvsym
m = qvsym.Model("race-test", ("x",), (("m", 1.0), ("c", 0.1), ("k", 1.0), ("k5", 0.3), ("F", 1.0)),
                kinetic="m*x_dot**2/2", potential="k*x**2/2 + k5*x**6/6", dissipation="c*x_dot**2/2",
                forces=(("x", "F*cos(w*t)"),))
hs = qvsym.harmonic_system(m, 4)
print(repr(float(hs.residual(np.full(hs.size, 0.1), 1.3)[1])))
"""


def test_concurrent_generation_of_the_same_model_does_not_corrupt_the_cache(tmp_path):
    env = dict(os.environ, QVSYM_CACHE_DIR=str(tmp_path))
    procs = [subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [e for _, e in outs]
    values = {o.strip() for o, _ in outs}
    assert len(values) == 1
    files = sorted(os.listdir(tmp_path))
    assert not [f for f in files if f.endswith(".tmp")]
    assert len([f for f in files if f.startswith("race_test_h4_")]) == 1
    # and the entry is complete and valid in this process too
    os.environ["QVSYM_CACHE_DIR"] = str(tmp_path)
    m = qvsym.Model("race-test", ("x",), (("m", 1.0), ("c", 0.1), ("k", 1.0), ("k5", 0.3), ("F", 1.0)),
                    kinetic="m*x_dot**2/2", potential="k*x**2/2 + k5*x**6/6", dissipation="c*x_dot**2/2",
                    forces=(("x", "F*cos(w*t)"),))
    hs = qvsym.harmonic_system(m, 4)
    assert repr(float(hs.residual(np.full(hs.size, 0.1), 1.3)[1])) == values.pop()


def test_truncated_cache_entry_is_detected_and_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path))
    m = qvsym.Model("trunc-test", ("x",), (("m", 1.0), ("k", 2.0), ("F", 1.0)), kinetic="m*x_dot**2/2",
                    potential="k*x**2/2", forces=(("x", "F*cos(w*t)"),))
    hs = qvsym.harmonic_system(m, 2)
    path = hs.module.__file__
    text = open(path).read()
    with open(path, "w") as fh:           # a crash mid-write of an older, non-atomic writer
        fh.write(text[: len(text) // 2])
    hs2 = qvsym.harmonic_system(m, 2)
    assert open(hs2.module.__file__).read() == text
    assert np.allclose(hs2.residual(np.zeros(5), 1.0), [0, -1, 0, 0, 0])
