"""`qvsym frc --ratio` and `qvsym simulate --ratio` (qvsym/cli/two_tone.py) on a model file
that declares its second tone: frequency_ratios = ["r"], forces in cos(r*w*t)."""

import json

import numpy as np
import pytest

from qvsym.cli import main

MODEL = """[model]
name = "two-tone-file"
coordinates = ["x1", "x2"]
frequency_ratios = ["r"]

[parameters]
m1 = 1.0
m2 = 0.5
k1 = 4.0
k2 = 2.0
c1 = 1.0
c2 = 0.5
F1 = 1.0
F2 = 0.5
r = 1.4142135623730951

[energy]
kinetic = "m1*x1_dot**2/2 + m2*x2_dot**2/2"
potential = "k1*x1**2/2 + k2*(x2 - x1)**2/2"
dissipation = "c1*x1_dot**2/2 + c2*(x2_dot - x1_dot)**2/2"

[forces]
x1 = "F1*cos(w*t)"
x2 = "F2*cos(r*w*t)"
"""


def exact_x2_of_second_tone(w, r):
    """|X2| of the r w tone: (K - (r w)^2 M + i r w C) X = [0, F2], M, K, C from the energies."""
    M, K = np.diag([1.0, 0.5]), np.array([[6.0, -2.0], [-2.0, 2.0]])
    C = np.array([[1.5, -0.5], [-0.5, 0.5]])
    return np.linalg.solve(K - (r * w) ** 2 * M + 1j * r * w * C, [0.0, 0.5])


@pytest.fixture()
def model_file(tmp_path):
    path = tmp_path / "two-tone.toml"
    path.write_text(MODEL)
    return str(path)


def test_frc_with_ratio_traces_the_two_tone_response(model_file, tmp_path, capsys):
    out, table = tmp_path / "tt.json", tmp_path / "tt.csv"
    code = main(["frc", model_file, "--omega", "0.5:2", "--ratio", "r=0.618034", "--harmonics", "2",
                 "--harmonics2", "2", "--json", str(out), "--csv", str(table)])
    assert code == 0
    text = capsys.readouterr().out
    assert "two-tone response of two-tone-file at w and 0.618034 w" in text
    data = json.loads(out.read_text())
    assert data["kind"] == "two-tone" and data["ratio"] == 0.618034 and data["params"]["r"] == 0.618034
    w = np.array(data["omega"])
    np.testing.assert_allclose(np.array(data["omega2"]), 0.618034 * w, rtol=1e-15)
    assert w[0] == 0.5 and w[-1] >= 2.0
    # the quasi amplitude is the RMS of the k2 != 0 part: |X(r w)| / sqrt(2) summed over the DOFs
    ref = [np.sqrt(np.sum(np.abs(exact_x2_of_second_tone(v, 0.618034)) ** 2) / 2) for v in w]
    np.testing.assert_allclose(data["amplitude"], ref, rtol=1e-9)
    assert table.read_text().splitlines()[0].startswith("omega,omega2,amplitude,spread_x1")


def test_simulate_with_ratio_sets_the_second_tone(model_file, tmp_path):
    out = tmp_path / "sim.json"
    assert main(["simulate", model_file, "--omega", "1.3", "--ratio", "0.618034", "--periods", "120",
                 "--transient", "100", "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["frequency_ratio"] == 0.618034 and data["params"]["r"] == 0.618034
    assert data["motion"] == "not periodic"       # quasi-periodic: no period returns


def test_ratio_options_refuse_in_one_line(model_file, capsys):
    assert main(["frc", "quarter-car-2dof", "--omega", "1:2", "--ratio", "0.6"]) == 2
    assert "declares no frequency ratio" in capsys.readouterr().err
    assert main(["frc", model_file, "--omega", "1:2", "--ratio", "q=0.6"]) == 2
    assert "'q' is not a frequency ratio" in capsys.readouterr().err
    assert main(["frc", model_file, "--omega", "1:2", "--ratio", "0.6", "--backbone"]) == 2
    assert "--backbone is for the periodic response" in capsys.readouterr().err
    # without --ratio the periodic harmonic balance refuses the model, naming the fix
    assert main(["frc", model_file, "--omega", "1:2"]) == 2
    err = capsys.readouterr().err
    assert "two_tone_response" in err and "--ratio" in err and len(err.strip().splitlines()) == 1
