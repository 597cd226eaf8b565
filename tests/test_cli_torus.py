"""`qvsym torus` (qvsym/cli/torus.py)."""

import json

import pytest

from qvsym.cli import main
from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS


def test_torus_command_refuses_bad_input(capsys):
    assert main(["torus", "quarter-car-2dof-exciter", "--omega", "74:78", "--from-ns", "0"]) == 2
    assert "--from-ns 0" in capsys.readouterr().err
    assert main(["torus", "quarter-car-2dof-exciter", "--omega", "78:74"]) == 2


@pytest.mark.slow
def test_torus_command_with_a_simulation_check(tmp_path, capsys):
    out, fig = tmp_path / "torus.json", tmp_path / "torus.png"
    code = main(["torus", NS["model"], "--set", "cs=200", "--set", "me=2", "--omega", "74:78", "--from-ns", "1",
                 "--simulate", "75.8", "--periods", "1500", "--json", str(out), "--plot", str(fig), "--quiet"])
    assert code == 0 and fig.stat().st_size > 0
    data = json.loads(out.read_text())
    assert data["start"]["omega"] == pytest.approx(NS["neimark_sacker"][0], abs=1e-5)
    check = data["check"]
    assert abs(check["rotation_number_hb"] - check["rotation_number_simulation"]) < 1e-3
    assert check["max_section_distance"] < 1e-2
    assert data["torus"]["success"] and data["torus"]["omega"][-1] >= 78.0
