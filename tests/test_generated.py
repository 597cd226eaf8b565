"""generated/ is written only by the generator: regenerating it reproduces it byte for byte."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def test_regeneration_is_byte_identical_under_two_hash_seeds():
    code = ("from qvsym.codegen.writer import check_committed; import sys; "
            f"stale, extra = check_committed({str(REPO / 'generated')!r}); "
            "print('stale', stale, 'extra', extra); sys.exit(1 if stale or extra else 0)")
    procs = []
    for seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=seed)
        procs.append(subprocess.Popen([sys.executable, "-c", code], env=env, cwd=REPO / "tests",
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True))
    for seed, p in zip(("0", "12345"), procs):
        out, _ = p.communicate(timeout=600)
        assert p.returncode == 0, f"PYTHONHASHSEED={seed}: {out}"


def test_check_names_a_stale_file(tmp_path):
    import shutil

    from qvsym.codegen.writer import check_committed

    d = tmp_path / "generated"
    shutil.copytree(REPO / "generated", d, ignore=shutil.ignore_patterns("__pycache__"))
    target = d / "duffing_h3.py"
    target.write_text(target.read_text().replace("k3", "k3 ", 1))
    second = d / "duffing_h1_d2.py"  # a second-order companion (bifurcation loci) is checked the same way
    second.write_text(second.read_text().replace("_u0", "_u0 ", 1))
    (d / "handmade.py").write_text("x = 1\n")
    stale, extra = check_committed(d)
    assert stale == ["duffing_h3.py", "duffing_h1_d2.py"] and extra == ["handmade.py"]


def test_installed_package_carries_generated_modules():
    import qvsym.generated  # the wheel maps generated/ to qvsym.generated

    import qvsym
    from qvsym.codegen.loader import load_module

    mod = load_module(qvsym.load_model("quarter-vehicle"), 7, generate=False)
    assert mod.HARMONICS == 7 and Path(mod.__file__).parent.name == "generated"


def test_console_script_and_module_entry_point():
    for cmd in (["qvsym", "--help"], [sys.executable, "-m", "qvsym", "--help"]):
        if cmd[0] == "qvsym" and not shutil_which("qvsym"):
            pytest.skip("console script not on PATH (package not installed)")
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO / "tests", timeout=120)
        assert out.returncode == 0 and "generate" in out.stdout


def shutil_which(name):
    import shutil

    return shutil.which(name)


def test_every_subpackage_ships_in_the_wheel():
    import tomllib

    declared = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in (REPO / "qvsym").rglob("__init__.py")}
    assert found | {"qvsym.generated"} <= declared, f"add {sorted(found - declared)} to pyproject packages"


def test_solve_only_path_never_imports_sympy():
    """frc, simulate, classify and verify on a preset run from the committed modules alone."""
    code = ("import sys, qvsym\n"
            "qvsym.frc('quarter-vehicle', omega=(0.5, 25.0), harmonics=5)\n"
            "qvsym.simulate('quarter-vehicle', 9.0, periods=20, steps_per_period=64)\n"
            "qvsym.classify('quarter-vehicle', 5.0, periods=100, transient=50)\n"
            "from qvsym.studies.verify import verify\n"
            "print(sorted(m for m in sys.modules if m == 'sympy' or m.startswith('sympy.')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO / "tests",
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
