"""qvsym road: the statistics table, --json/--csv/--plot, --linear, --hump, --profile, --grid
and one-line bad input (exit 2)."""

import csv
import json

import pytest

from qvsym.cli import main
from qvsym.road.profile import RoadProfile
from qvsym.vehicle.road_response import road_response

LINEAR = ["--set", "ks2=0", "--set", "ks3=0", "--set", "cs2=0"]


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_random_road_table_json_csv_and_linear_column(tmp_path, capsys):
    j, c = tmp_path / "r.json", tmp_path / "r.csv"
    code, out, err = run(["road", "quarter-car-2dof", "--class", "C", "--speed", "20", "--duration", "60",
                          "--seed", "1", "--linear", "--rattle-space", "0.05", "--json", str(j), "--csv", str(c),
                          *LINEAR], capsys)
    assert code == 0, err
    assert "quarter-car-2dof on class C at 20 m/s, seed 1" in out and "linear rms" in out
    assert "ISO 2631-1 body_acc (Wk): a_w" in out and "beyond +-0.05 m" in out
    data = json.loads(j.read_text())
    assert data["status"] == 0 and data["road_class"] == "C" and data["comfort"][0]["weighting"] == "Wk"
    rows = {r["output"]: r for r in csv.DictReader(c.open())}
    # the same run through the library gives the numbers the CLI wrote
    res = road_response("quarter-car-2dof", "C", 20.0, 60.0, seed=1, params={"ks2": 0, "ks3": 0, "cs2": 0})
    assert float(rows["travel"]["rms"]) == res.rms("travel")
    assert float(rows["body_acc"]["linear_rms"]) == pytest.approx(res.rms("body_acc"), rel=1e-2)


def test_equivalent_column_is_labelled_approximate(tmp_path, capsys):
    c = tmp_path / "e.csv"
    code, out, err = run(["road", "quarter-car-2dof", "--class", "C", "--speed", "20", "--duration", "30",
                          "--equivalent", "--csv", str(c)], capsys)
    assert code == 0, err
    assert "equivalent rms" in out and "approximate" in out
    from qvsym.vehicle.road_spectral import road_spectral

    rows = {r["output"]: r for r in csv.DictReader(c.open())}
    eq = road_spectral("quarter-car-2dof", "C", 20.0, method="equivalent")
    assert float(rows["body_acc"]["equivalent_rms"]) == eq.rms("body_acc")


def test_hump_and_profile(tmp_path, capsys):
    png = tmp_path / "h.png"
    code, out, err = run(["road", "quarter-car-2dof", "--hump", "0.08:3:raised-cosine", "--speed", "8",
                          "--plot", str(png)], capsys)
    assert code == 0, err
    assert "hump (raised-cosine) at 8 m/s" in out and png.stat().st_size > 1000
    path = tmp_path / "p.csv"
    RoadProfile.iso8608("D", 300.0, seed=2).to_csv(path)
    code, out, err = run(["road", "half-car-4dof", "--profile", str(path), "--speed", "15"], capsys)
    assert code == 0, err
    assert "body_acc" in out and "pitch_acc" in out


def test_grid_prints_seed_means(capsys):
    code, out, err = run(["road", "quarter-car-2dof", "--grid", "--class", "BC", "--speed", "10,20", "--seed",
                          "0,1", "--duration", "10", "--workers", "1"], capsys)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert lines[1].split() == ["speed", "(m/s)", "B", "C"] and len(lines) == 4
    b, c = (float(x) for x in lines[3].split()[1:])
    assert c > b > 0     # the rougher class is the less comfortable


@pytest.mark.parametrize("argv, fragment", [
    (["--class", "Z"], "unknown road class 'Z'"),
    (["--speed", "-3"], "speeds must be positive"),
    (["--seed", "1.5"], "seeds are whole numbers"),
    (["--hump", "0.1"], "write H:L or H:L:SHAPE"),
    (["--profile", "missing.csv"], "does not exist"),
    (["--dt", "0.05", "--duration", "5"], "cannot resolve the road band"),
    (["--hump", "0.1:2", "--linear"], "--linear and --equivalent need a random road"),
    (["--grid", "--hump", "0.1:2"], "--grid runs random roads"),
    (["--plot", "figure.jpg"], "must end in .png, .pdf or .svg"),
    (["--workers", "2"], "apply to --grid"),
])
def test_bad_road_input_is_one_line_and_exit_2(argv, fragment, capsys):
    code, out, err = run(["road", "quarter-car-2dof", *argv], capsys)
    assert code == 2, err
    assert fragment in err and err.count("\n") == 1
