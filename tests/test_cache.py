"""The generated-module cache under concurrency and corruption."""

import os
import subprocess
import sys

import numpy as np
import pytest

import qvsym

SCRIPT = r"""
import numpy as np, qvsym
m = qvsym.Model("race-test", ("x",), (("m", 1.0), ("c", 0.1), ("k", 1.0), ("k5", 0.3), ("F", 1.0)),
                kinetic="m*x_dot**2/2", potential="k*x**2/2 + k5*x**6/6", dissipation="c*x_dot**2/2",
                forces=(("x", "F*cos(w*t)"),))
hs = qvsym.harmonic_system(m, 4)
print(repr(float(hs.residual(np.full(hs.size, 0.1), 1.3)[1])))
"""


# Two processes started together race for the same entry (one per core of a 2-core CI machine);
# four, twice the CPU, is the slow twin.
@pytest.mark.parametrize("n", [2, pytest.param(4, marks=pytest.mark.slow)])
def test_concurrent_generation_of_the_same_model_does_not_corrupt_the_cache(tmp_path, n):
    env = dict(os.environ, QVSYM_CACHE_DIR=str(tmp_path))
    procs = [subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(n)]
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


# -- one rule for where generated code goes (user modules in the user folder, never in the package)

MODEL_TOML = """
[model]
name = "my-oscillator"
coordinates = ["x"]
[parameters]
m = 1.0
c = 0.1
k = 1.0
k3 = 0.2
F = 0.1
[energy]
kinetic = "m*x_dot**2/2"
potential = "k*x**2/2 + k3*x**4/4"
dissipation = "c*x_dot**2/2"
[forces]
x = "F*cos(w*t)"
"""


def _qvsym(args, env, **kw):
    return subprocess.run([sys.executable, "-m", "qvsym", *args], env=env, capture_output=True, text=True,
                          timeout=300, **kw)


def _snapshot(folder):
    """The generated modules and model files in ``folder`` (compiled object code and numba
    caches that solvers add beside them are not generated modules)."""
    if not folder.exists():
        return {}
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*")) if p.is_file() and p.suffix in (".py", ".toml")}


def _header_command(text):
    import re
    import shlex

    cmd = re.search(r"Regenerate with\s+``([^`]+)``", text).group(1)
    argv = shlex.split(cmd)
    assert argv[:2] == ["qvsym", "generate"]
    return argv[1:]


@pytest.mark.parametrize("named", [False, True], ids=["cache", "generated-dir"])
def test_generate_then_frc_in_a_new_process_uses_exactly_that_module(tmp_path, named):
    from pathlib import Path

    model_file = tmp_path / "my.toml"
    model_file.write_text(MODEL_TOML)
    cache, folder = tmp_path / "cache", tmp_path / "mine"
    env = dict(os.environ, QVSYM_CACHE_DIR=str(cache))
    env.pop("QVSYM_GENERATED", None)
    extra = ["--generated", str(folder)] if named else []
    out = _qvsym(["generate", str(model_file), "--harmonics", "3", *extra], env)
    assert out.returncode == 0, out.stderr
    written = [Path(line) for line in out.stdout.split()]
    target = folder if named else cache
    assert [p.parent for p in written] == [target, target] and all(p.is_file() for p in written)
    assert {p.name for p in written} == {f for f in _snapshot(target) if f.endswith(".py")}
    before = _snapshot(target)
    code = ("import sys, qvsym\n"
            f"hs = qvsym.harmonic_system(qvsym.load_model({str(model_file)!r}), 3)\n"
            "print(hs.module.__file__)\n")
    env2 = dict(env, QVSYM_GENERATED=str(folder)) if named else env
    run = subprocess.run([sys.executable, "-c", code], env=env2, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert Path(run.stdout.strip()) == written[1]            # the module generate wrote, no other
    frc = _qvsym(["frc", str(model_file), "--harmonics", "3", "--omega", "0.5:2", "--quiet", *extra], env)
    assert frc.returncode == 0, frc.stderr
    assert "generating" not in frc.stderr and "generating" not in run.stderr
    assert _snapshot(target) == before                        # nothing rewritten, no second copy
    if named:
        assert not cache.exists() or not [f for f in _snapshot(cache) if f.endswith(".py")]
    import qvsym.generated

    for d in (Path(__file__).resolve().parent.parent / "generated", Path(qvsym.generated.__file__).parent):
        assert not list(d.glob("my_oscillator*"))             # never into the package


def test_header_regeneration_command_of_a_user_module_runs_as_written(tmp_path):
    model_file = tmp_path / "my.toml"
    model_file.write_text(MODEL_TOML)
    env = dict(os.environ, QVSYM_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("QVSYM_GENERATED", None)
    out = _qvsym(["generate", str(model_file), "--harmonics", "2", "--subharmonic", "2"], env)
    assert out.returncode == 0, out.stderr
    from pathlib import Path

    for path in map(Path, out.stdout.split()):
        text = path.read_bytes()
        path.unlink()
        again = _qvsym(_header_command(text.decode()), dict(env, QVSYM_CACHE_DIR=str(tmp_path / "elsewhere")))
        assert again.returncode == 0, again.stderr
        assert path.read_bytes() == text


def test_header_regeneration_command_of_a_committed_module_runs_as_written(tmp_path):
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "generated" / "duffing_h1.py"
    text = path.read_bytes()
    argv = _header_command(path.read_text())
    assert argv == ["generate", "duffing", "--harmonics", "1"]
    out = _qvsym(argv, dict(os.environ, QVSYM_CACHE_DIR=str(tmp_path)))
    assert out.returncode == 0, out.stderr
    # in a checkout it rewrites generated/duffing_h1.py; in an installed qvsym it names the
    # committed module of the package: either way that module, unchanged, and no other copy
    written = Path(out.stdout.split()[-1])
    assert written.name == "duffing_h1.py" and written.parent.name == "generated"
    assert written.read_bytes() == text and path.read_bytes() == text
    assert not list(tmp_path.iterdir())


def test_a_model_that_cannot_be_generated_leaves_no_file(tmp_path):
    model_file = tmp_path / "abs.toml"
    model_file.write_text(MODEL_TOML.replace('k3*x**4/4', 'k3*abs(x)**3'))
    env = dict(os.environ, QVSYM_CACHE_DIR=str(tmp_path / "cache"))
    out = _qvsym(["generate", str(model_file), "--harmonics", "3"], env)
    assert out.returncode == 2
    assert "--method aft" in out.stderr and "method='aft'" not in out.stderr   # the CLI's own option
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").iterdir())


def test_another_sympy_version_solves_presets_from_committed_modules(tmp_path):
    """The SymPy version in a module header is provenance: a user on another SymPy solves a
    preset from the committed module, without importing SymPy and without writing to the cache."""
    code = ("import importlib.metadata as md, logging, sys\n"
            "real = md.version\n"
            "md.version = lambda name: '1.15.0' if name.lower() == 'sympy' else real(name)\n"
            "logging.basicConfig(level=logging.WARNING)\n"
            "import qvsym\n"
            "c = qvsym.frc('quarter-vehicle', omega=(0.5, 25.0), harmonics=5)\n"
            "print(qvsym.harmonic_system('quarter-vehicle', 5).module.__file__)\n"
            "print(sorted(m for m in sys.modules if m == 'sympy' or m.startswith('sympy.')))\n")
    cache = tmp_path / "cache"
    out = subprocess.run([sys.executable, "-c", code], env=dict(os.environ, QVSYM_CACHE_DIR=str(cache)),
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    module, sympy_modules = out.stdout.strip().splitlines()[-2:]
    assert module.endswith("quarter_vehicle_h5.py") and os.path.basename(os.path.dirname(module)) == "generated"
    assert sympy_modules == "[]"
    assert "generating" not in out.stderr and "stale" not in out.stderr
    assert not cache.exists() or not [p for p in cache.rglob("*.py")]
