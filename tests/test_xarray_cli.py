"""The command line writes maps, bifurcation diagrams and road grids as labelled arrays:
``--out PATH.zarr`` / ``--out PATH.nc`` / ``--nc PATH.nc``. The files are compared with the
``--json`` output of the same run (the JSON writer is the reference, tests/test_map.py checks it)."""

import json

import numpy as np
import pytest

from qvsym.cli import main
from qvsym.labelled import load_dataset
from qvsym.sweep.engine import SweepResult

pytest.importorskip("xarray")
pytest.importorskip("zarr")

MAP = ["map", "duffing", "--set", "k3=0", "--x", "w=0.5:2:6", "--y", "F=0.5:2:4", "--quantity", "amplitude",
       "--periods", "20", "--steps-per-period", "32", "--chunk-size", "5", "--workers", "1", "--quiet"]


def test_map_out_zarr_and_nc_match_the_json(tmp_path):
    assert main(MAP + ["--json", str(tmp_path / "m.json"), "--out", str(tmp_path / "m.zarr"),
                       "--nc", str(tmp_path / "m.nc")]) == 0
    data = json.loads((tmp_path / "m.json").read_text())
    for name in ("m.zarr", "m.nc"):
        ds = load_dataset(tmp_path / name)
        assert ds["a1"].dims == ("F", "omega") and ds["omega"].attrs["units"] == "rad/s"
        np.testing.assert_array_equal(ds["a1"].values, np.array(data["fields"]["a1"]))
        np.testing.assert_array_equal(ds["F"].values, data["y"]["values"])
        back = SweepResult.load(tmp_path / name)
        assert back.spec.to_json() == data["spec"]


def test_bifurcation_and_road_grid_out(tmp_path):
    assert main(["bifurcation", "quarter-vehicle", "--range", "10:20:3", "--transient", "50", "--samples", "8",
                 "--quiet", "--json", str(tmp_path / "b.json"), "--out", str(tmp_path / "b.nc")]) == 0
    data = json.loads((tmp_path / "b.json").read_text())
    ds = load_dataset(tmp_path / "b.nc")
    np.testing.assert_array_equal(ds["omega"].values, data["values"])
    np.testing.assert_array_equal(ds["poincare"].values, np.array(data["poincare"], dtype=float))
    assert main(["road", "quarter-car-2dof", "--grid", "--class", "BC", "--speed", "15,25", "--seed", "0,1",
                 "--duration", "10", "--workers", "1", "--quiet", "--json", str(tmp_path / "g.json"),
                 "--out", str(tmp_path / "g.zarr")]) == 0
    grid = json.loads((tmp_path / "g.json").read_text())
    ds = load_dataset(tmp_path / "g.zarr")
    np.testing.assert_array_equal(ds["aw"].values, np.array(grid["fields"]["aw"]))
    assert list(ds["road_class"].values) == ["B", "C"] and ds["aw"].attrs["units"] == "m/s^2"


@pytest.mark.parametrize("extra, message", [
    (["--out", "m.h5"], "must end in .zarr (Zarr folder) or .nc"),
    (["--nc", "m.zarr"], "--nc m.zarr: the file name must end in .nc"),
])
def test_bad_output_names_exit_2_with_one_line(extra, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(MAP + extra) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0


def test_an_existing_output_needs_force(tmp_path, capsys):
    (tmp_path / "m.zarr").mkdir()
    assert main(MAP + ["--out", str(tmp_path / "m.zarr")]) == 2
    assert "pass --force" in capsys.readouterr().err
    assert main(MAP + ["--out", str(tmp_path / "m.zarr"), "--force"]) == 0
    assert load_dataset(tmp_path / "m.zarr")["a1"].shape == (4, 6)
