"""The command line: every subcommand's JSON fields, exit codes, and one-line bad-input errors."""

import json
import os
import subprocess
import sys

import pytest

from qvsym.cli import COMMANDS, main


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_help_lists_every_subcommand(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        assert "usage: qvsym " + name in capsys.readouterr().out


def test_frc_json_fields(tmp_path, capsys):
    path = tmp_path / "frc.json"
    code, _, _ = run(["frc", "duffing", "--harmonics", "3", "--omega", "0.5:2.5", "--json", str(path), "--quiet"],
                     capsys)
    assert code == 0
    data = json.loads(path.read_text())
    n = len(data["omega"])
    assert n > 10 and len(data["harmonics"]) == n and len(data["harmonics"][0]) == 4
    assert len(data["max_abs"]) == n and len(data["stable"]) == n and len(data["multipliers"]) == n
    folds = [b for b in data["bifurcations"] if b["type"] == "fold"]
    # pyHarm tutorial case (duffing defaults): the folds of docs/references.md, H = 3 here
    assert len(folds) == 2 and abs(max(b["omega"] for b in folds) - 1.863) < 0.01


def test_simulate_json_fields(tmp_path, capsys):
    path = tmp_path / "sim.json"
    code, _, _ = run(["simulate", "quarter-vehicle", "--omega", "15.5", "--periods", "300",
                      "--steps-per-period", "128", "--json", str(path), "--quiet"], capsys)
    assert code == 0
    data = json.loads(path.read_text())
    assert {"poincare", "harmonics", "motion"} <= set(data)
    assert "period-2" in json.dumps(data["motion"])


def test_classify_json_fields(tmp_path, capsys):
    path = tmp_path / "cls.json"
    code, _, _ = run(["classify", "quarter-vehicle", "--omega", "5", "--json", str(path), "--quiet"], capsys)
    assert code == 0
    data = json.loads(path.read_text())
    assert data["motion"] == "period-1" and data["period"] == 1
    # Liouville: the exponents sum to -c1/m
    assert abs(sum(data["lyapunov"]) + 250.0 / 365.0) < 1e-6
    assert abs(data["zero_one_K"]) < 0.2


def test_bifurcation_json_fields(tmp_path, capsys):
    path = tmp_path / "bif.json"
    code, _, _ = run(["bifurcation", "quarter-vehicle", "--param", "omega", "--range", "14:17:4", "--transient", "100",
                      "--samples", "16", "--json", str(path), "--quiet"], capsys)
    assert code == 0
    data = json.loads(path.read_text())
    assert len(data["values"]) == 4 and len(data["poincare"]) == 4 and data["direction"] == "forward"


def test_study_json_and_figure(tmp_path, capsys):
    path, fig = tmp_path / "study.json", tmp_path / "study.png"
    code, out, _ = run(["study", "quarter-vehicle", "--set", "me=1.5", "--vary", "c1=250,800", "--harmonics", "3",
                        "--json", str(path), "--plot", str(fig)], capsys)
    assert code == 0 and fig.stat().st_size > 10000
    data = json.loads(path.read_text())
    assert data["parameter"] == "c1" and data["values"] == [250.0, 800.0] and len(data["members"]) == 2
    folds = [[b for b in m["bifurcations"] if b["type"] == "fold"] for m in data["members"]]
    assert len(folds[0]) == 2 and len(folds[1]) == 0   # more damping removes the jumps


def test_generate_check_passes(capsys):
    code, out, _ = run(["generate", "--check"], capsys)
    assert code == 0 and "up to date" in out


@pytest.mark.parametrize("argv,fragment", [
    (["frc", "duffing", "--omega", "2:1"], "upper bound must exceed"),
    (["frc", "duffing", "--omega", "a:b"], "is not a number"),
    (["frc", "duffing", "--omega", "0:1"], "must be positive"),
    (["frc", "duffing", "--omega", "0.5:2", "--harmonics", "0"], "at least 1"),
    (["frc", "duffing", "--omega", "0.5:2", "--set", "kk=1"], "unknown parameter 'kk'"),
    (["frc", "duffing", "--omega", "0.5:2", "--set", "c"], "NAME=VALUE"),
    (["frc", "duffing", "--omega", "0.5:2", "--set", "F=0"], "forcing"),
    (["frc", "no-such-model", "--omega", "0.5:2"], "unknown model"),
    (["bifurcation", "duffing", "--range", "0:1:0"], "at least 1"),
    (["simulate", "duffing", "--omega", "-1"], "positive"),
    (["study", "duffing", "--vary", "c"], "NAME=V1,V2"),
    (["frc", "duffing", "--omega", "0.5:2", "--json", "/nonexistent-dir/x.json"], "does not exist"),
])
def test_bad_input_is_one_line_and_exit_2(argv, fragment, capsys):
    code, _, err = run(argv, capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0], err


def test_existing_output_is_not_overwritten_without_force(tmp_path, capsys):
    path = tmp_path / "out.json"
    path.write_text("previous")
    code, _, err = run(["frc", "duffing", "--harmonics", "1", "--omega", "0.5:2", "--json", str(path)], capsys)
    assert code == 2 and "--force" in err and path.read_text() == "previous"


@pytest.mark.parametrize("argv", [
    ["frc", "quarter-vehicle", "--set", "me=1.5", "--harmonics", "3", "--omega", "1:20"],
    ["simulate", "quarter-vehicle", "--omega", "15.5", "--periods", "100", "--steps-per-period", "64"],
], ids=["frc", "simulate"])
def test_same_command_gives_byte_identical_json_across_hash_seeds(tmp_path, argv):
    outs = []
    for seed in ("1", "999"):
        path = tmp_path / f"out{seed}.json"
        env = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-m", "qvsym", *argv, "--json", str(path), "--quiet"], check=True, env=env,
                       timeout=300)
        outs.append(path.read_bytes())
    assert outs[0] == outs[1] and len(outs[0]) > 1000
