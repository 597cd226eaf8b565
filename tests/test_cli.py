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


@pytest.mark.slow  # a full regeneration (about 2 CPU-minutes); test_generated checks the same byte for byte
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


# -- the same solver options everywhere, and JSON that loads back into the same object

SOLVING = ["frc", "verify", "study"]   # the subcommands that solve by harmonic balance


@pytest.mark.parametrize("name", SOLVING)
def test_every_solving_subcommand_accepts_the_shared_solver_options(name):
    from qvsym.cli import build_parser

    extra = {"frc": ["--omega", "1:2"], "verify": ["--omega", "1:2"], "study": ["--vary", "c=0.1,0.2"]}[name]
    args = build_parser().parse_args([name, "duffing", *extra, "--harmonics", "3", "--method", "aft",
                                      "--aft-samples", "64", "--generated", "somewhere"])
    assert (args.harmonics, args.method, args.aft_samples, args.generated) == (3, "aft", 64, "somewhere")


def test_verify_runs_with_method_aft(tmp_path, capsys):
    path, csv = tmp_path / "v.json", tmp_path / "v.csv"
    code, out, _ = run(["verify", "duffing", "--omega", "1.0:1.4", "--harmonics", "7", "--method", "aft",
                        "--aft-samples", "64", "--points", "1", "--no-refine", "--json", str(path),
                        "--csv", str(csv)], capsys)
    data = json.loads(path.read_text())
    assert code == 0 and data["frc"]["method"] == "aft" and data["passed"]
    rows = csv.read_text().splitlines()
    assert len(rows) == len(data["points"]) + 1 and rows[0].startswith("omega,branch,hb_a0")
    assert [float(r.split(",")[0]) for r in rows[1:]] == [p["omega"] for p in data["points"]]


def test_aft_samples_without_aft_names_the_cli_options(capsys):
    code, _, err = run(["verify", "duffing", "--omega", "0.5:1.2", "--aft-samples", "64"], capsys)
    assert code == 2 and "--aft-samples N needs --method aft" in err


def test_frc_json_loads_back_into_the_same_curve(tmp_path, capsys):
    import numpy as np

    from qvsym.hb.curve import Curve

    path, csv = tmp_path / "frc.json", tmp_path / "frc.csv"
    code, out, _ = run(["frc", "quarter-car-2dof-exciter", "--set", "cs=200", "--set", "me=2", "--harmonics", "3",
                        "--omega", "60:90", "--dof", "zu", "--json", str(path), "--csv", str(csv)], capsys)
    assert code == 0
    loaded = Curve.load(path)
    # the same computation in Python (the CLI JSON is byte-reproducible, so this is the same curve)
    import qvsym

    model = qvsym.load_model("quarter-car-2dof-exciter").with_params(cs=200.0, me=2.0)
    ref = qvsym.frc(model, omega=(60.0, 90.0), harmonics=3, dof="zu")
    assert loaded.Q.shape == ref.Q.shape == (2 * 7, len(ref))            # all DOFs
    assert np.array_equal(loaded.Q, ref.Q) and np.array_equal(loaded.omega, ref.omega)
    assert np.array_equal(loaded.stable, ref.stable)
    assert np.array_equal(loaded.multipliers, ref.multipliers, equal_nan=True)
    assert loaded.model == ref.model and loaded.model.params == ref.model.params and loaded.dof == ref.dof == 1
    assert [b.as_dict() for b in loaded.bifurcations] == [b.as_dict() for b in ref.bifurcations]
    assert any(b.kind == "neimark-sacker" for b in loaded.bifurcations)
    for a, b in zip(loaded.bifurcations, ref.bifurcations):
        assert np.array_equal(a.Q, b.Q) and np.array_equal(a.multipliers, b.multipliers)
    assert [(p.omega, p.harmonic) for p in loaded.peaks] == [(p.omega, p.harmonic) for p in ref.peaks]
    assert (loaded.status, loaded.message, loaded.method) == (ref.status, ref.message, ref.method)
    # points first everywhere: JSON harmonics (M, H + 1) is Curve.amplitudes of the same DOF
    data = json.loads(path.read_text())
    assert np.array_equal(np.array(data["harmonics"]), ref.amplitudes("zu"))
    assert np.array(data["coefficients"]).shape == (len(ref), ref.layout.size)
    assert ref.amplitudes().shape == (len(ref), 4)
    # one line of repr, naming model, H, points and bifurcations
    text = repr(loaded)
    assert "\n" not in text and len(text) < 300 and "quarter-car-2dof-exciter" in text and "H=3" in text
    assert f"{len(ref)} points" in text and "neimark-sacker" in text
    # the CSV: one row per point, values exact
    rows = csv.read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) == len(ref) + 1 and "zs_max_abs" in header and "zu__s3" in header
    col = header.index("zu_a1")
    assert [float(r.split(",")[col]) for r in rows[1:]] == ref.amplitudes("zu")[:, 1].tolist()


def test_dataframe_of_a_curve_and_pandas_only_when_asked():
    pd = pytest.importorskip("pandas")
    import numpy as np

    import qvsym

    c = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3)
    df = c.to_dataframe()
    assert isinstance(df, pd.DataFrame) and len(df) == len(c)
    assert np.array_equal(df["x_a1"].to_numpy(), c.amplitudes()[:, 1])
    assert np.array_equal(df["x__c1"].to_numpy(), c.Q[c.layout.index(0, 1, "c")])
    code = ("import sys, qvsym\nc = qvsym.frc('duffing', omega=(0.5, 2.5), harmonics=3)\n"
            "from qvsym.cli import main\n"
            "print('pandas' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.split()[-1] == "False", out.stderr


def test_bifurcations_with_large_truncation_are_marked_unconverged(tmp_path, capsys):
    """Duffing (pyHarm tutorial case): at H = 1 the neglected harmonics are ~30 % of the response
    and the folds are marked unconverged in the summary and the JSON; at H = 7 they are not.
    Independent check of what the mark means: the H = 1 folds move by more than 1e-3 when H is
    raised to 7, the H = 7 folds by less than 1e-5 when it is raised to 10."""
    import qvsym

    path = tmp_path / "h1.json"
    code, out, _ = run(["frc", "duffing", "--harmonics", "1", "--omega", "0.5:2.5", "--json", str(path)], capsys)
    assert code == 0 and out.count("UNCONVERGED") == 2
    h1 = json.loads(path.read_text())["bifurcations"]
    assert [b["converged"] for b in h1] == [False, False] and min(b["truncation"] for b in h1) > 1e-2
    c7 = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=7)
    c10 = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=10)
    assert [b.converged for b in c7.bifurcations] == [True, True]
    w1 = sorted(b["omega"] for b in h1)
    w7 = sorted(b.omega for b in c7.bifurcations)
    w10 = sorted(b.omega for b in c10.bifurcations)
    assert min(abs(a - b) / b for a, b in zip(w1, w7)) > 1e-3
    assert max(abs(a - b) / b for a, b in zip(w7, w10)) < 1e-5
    assert "UNCONVERGED" not in repr(c7) and "?" not in repr(c7)
