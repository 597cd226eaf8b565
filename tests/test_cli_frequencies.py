"""The command line takes and prints frequencies in Hz (issue 28): ``--omega 0.5:20Hz``, or the
numbers in Hz with ``--hz``, which also prints and draws Hz; JSON stays in rad/s. A negative
frequency is one clear line, however it is written; ``--plot`` solves with ``--method``."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from qvsym.cli import main
from qvsym.cli.common import join_negative_values, parse_frequencies, parse_frequency_range
from qvsym.errors import InputError

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TWO_PI = 2 * math.pi


def test_frequency_ranges_in_hz_and_rad_per_s():
    assert parse_frequency_range("0.5:20Hz") == pytest.approx((0.5 * TWO_PI, 20 * TWO_PI), rel=1e-15)
    assert parse_frequency_range("0.5hz:20 Hz") == pytest.approx((0.5 * TWO_PI, 20 * TWO_PI), rel=1e-15)
    assert parse_frequency_range("0.5:20", hz=True) == parse_frequency_range("0.5:20Hz")
    assert parse_frequency_range("3:125") == (3.0, 125.0)
    assert parse_frequency_range("3:125rad/s", hz=True) == (3.0, 125.0)   # a written unit wins over --hz
    assert parse_frequency_range("1:20Hz:50", count=True) == pytest.approx((TWO_PI, 20 * TWO_PI, 50))
    assert parse_frequencies("2.5Hz,1") == pytest.approx([2.5 * TWO_PI, TWO_PI])   # one unit for all


@pytest.mark.parametrize("text, why", [("-5:125", "must be positive"), ("0:3Hz", "must be positive"),
                                       ("1Hz:20rad/s", "one unit"), ("20Hz:1Hz", "upper bound"),
                                       ("0.5:20Hz:4", "write LO:HI"), ("abc:3Hz", "not a number")])
def test_bad_frequency_ranges_say_what_to_write(text, why):
    with pytest.raises(InputError, match=why) as exc:
        parse_frequency_range(text, "--omega")
    assert repr(text) in str(exc.value) or why == "not a number"


def test_a_negative_value_after_an_option_reaches_the_option():
    assert join_negative_values(["frc", "m", "--omega", "-5:125"]) == ["frc", "m", "--omega=-5:125"]
    assert join_negative_values(["simulate", "m", "--x0", "-0.1,0", "-H", "-3"]) == \
        ["simulate", "m", "--x0=-0.1,0", "-H-3"]
    assert join_negative_values(["frc", "m", "--omega=-5:125", "--quiet"]) == ["frc", "m", "--omega=-5:125", "--quiet"]


@pytest.mark.parametrize("argv, value", [(["frc", "duffing"], "-5:125"), (["verify", "duffing"], "-5:125"),
                                         (["simulate", "duffing"], "-5:125:10"),
                                         (["loci", "duffing", "--param", "F=0.2:0.4"], "-5:125"),
                                         (["classify", "duffing"], "-5"), (["study", "duffing", "--vary", "c=1,2"], "-5:125"),
                                         (["bifurcation", "duffing", "--param", "F", "--range", "0.1:1:5"], "-5"),
                                         (["map", "duffing", "--x", "F=0.1:1:5", "--y", "k=1:2:3"], "-5")])
@pytest.mark.parametrize("joined", [False, True])
def test_a_negative_frequency_is_one_clear_line(argv, value, joined, capsys):
    assert main(argv + ([f"--omega={value}"] if joined else ["--omega", value])) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "expected one argument" not in err
    assert "a frequency must be positive" in err and repr(value) in err


def test_frc_in_hz_is_the_rad_per_s_curve_read_in_hz(tmp_path, capsys):
    """--omega in Hz starts and stops at 2 pi times the bounds; --hz prints the fold at f =
    w / (2 pi) of the JSON's (rad/s) fold; the pyHarm tutorial fold is 1.862976 rad/s
    (docs/references.md), 0.296503 Hz (H = 3 moves it by 6e-6 rad/s)."""
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["frc", "duffing", "-H", "3", "--omega", "0.1:0.4Hz", "--json", str(a), "--no-stability"]) == 0
    capsys.readouterr()
    assert main(["frc", "duffing", "-H", "3", "--omega", "0.1:0.4", "--hz", "--json", str(b)]) == 0
    out = capsys.readouterr().out
    data = json.loads(b.read_text())
    assert data["omega"][0] == pytest.approx(0.1 * TWO_PI, rel=1e-12)
    assert data["omega"][-1] == pytest.approx(0.4 * TWO_PI, rel=1e-12)
    assert json.loads(a.read_text())["omega"] == data["omega"]
    top = max(x["omega"] for x in data["bifurcations"] if x["type"] == "fold")
    assert top / TWO_PI == pytest.approx(1.862976 / TWO_PI, abs=2e-6)
    assert f"fold             f = {top / TWO_PI:.6f} Hz" in out and "rad/s" not in out


def test_frc_plot_solves_with_the_method_given(tmp_path, capsys):
    """issue 28: with --plot, the transmissibility figure's linearized car was built with the
    closed form whatever --method said, and a model without one failed ("use --method aft")."""
    png, js = tmp_path / "ns.png", tmp_path / "ns.json"
    argv = ["frc", str(EXAMPLES / "bump-stop-1dof.toml"), "-H", "3", "--method", "aft", "--omega", "0.5:3Hz",
            "--output", "travel", "--hz", "--plot", str(png), "--json", str(js), "--quiet"]
    assert main(argv) == 0, capsys.readouterr().err
    assert png.stat().st_size > 5000 and json.loads(js.read_text())["method"] == "aft"


def test_simulate_takes_hz_and_prints_them(tmp_path, capsys):
    js = tmp_path / "s.json"
    assert main(["simulate", "duffing", "--omega", "0.3,0.2", "--hz", "--periods", "20", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    np.testing.assert_allclose(json.loads(js.read_text())["omega"], [0.3 * TWO_PI, 0.2 * TWO_PI], rtol=1e-15)
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["0.3"], ["0.2"])]
    assert "f (Hz)" in out and len(rows) == 2


def test_modes_backbone_prints_hz(capsys):
    """The linear frequency of the Duffing backbone is sqrt(k/m) = 1 rad/s = 0.159155 Hz."""
    assert main(["modes", "duffing", "--backbone", "--amplitude", "0.5", "-H", "3", "--hz"]) == 0
    out = capsys.readouterr().out
    assert f"f = {1 / TWO_PI:.6f} Hz (linear)" in out


def test_verify_prints_its_table_in_hz(tmp_path, capsys):
    js = tmp_path / "v.json"
    main(["verify", "duffing", "--omega", "0.2:0.35Hz", "--hz", "-H", "3", "--points", "1", "--no-refine",
          "--json", str(js)])
    out = capsys.readouterr().out
    data = json.loads(js.read_text())
    rows = [line.split() for line in out.splitlines()[2:] if line[:1] == " " and line.split()[-1].isdigit()]
    assert "f (Hz)" in out and rows
    np.testing.assert_allclose([float(r[0]) for r in rows], [p["omega"] / TWO_PI for p in data["points"]], atol=6e-6)
    assert data["frc"]["omega"][0] == pytest.approx(0.2 * TWO_PI, rel=1e-12)   # JSON in rad/s


def test_loci_in_hz(tmp_path, capsys):
    js = tmp_path / "l.json"
    png = tmp_path / "l.png"
    assert main(["loci", "duffing", "--omega", "0.1:0.4Hz", "--hz", "--param", "F=0.2:0.4", "-H", "3",
                 "--json", str(js), "--plot", str(png)]) == 0
    assert png.stat().st_size > 5000   # the chart with its Hz axis on top
    out = capsys.readouterr().out
    data = json.loads(js.read_text())
    cusp = [line for line in out.splitlines() if line.strip().startswith("cusp")]
    assert cusp and "f (Hz) = " in cusp[0]
    f = float(cusp[0].split("f (Hz) = ")[1].split(",")[0])
    assert any(abs(p["omega"] / TWO_PI - f) < 1e-6 for p in data["points"] if p["type"] == "cusp")   # JSON: rad/s


def test_frequency_axes_of_maps_and_diagrams_take_hz():
    from qvsym.cli.map import parse_axis

    axis = parse_axis("w=1:6Hz:10", "--x")
    assert (axis.lo, axis.hi, axis.n) == pytest.approx((TWO_PI, 6 * TWO_PI, 10))
    assert (parse_axis("me=1:6:10", "--y").lo, parse_axis("w=1:6:10", "--y").hi) == (1.0, 6.0)
    with pytest.raises(InputError, match="must be positive"):
        parse_axis("w=-1:6:10", "--x")


def test_the_command_line_passes_method_only_when_given(monkeypatch, tmp_path):
    """Without --method the library's default method applies (the command line does not pin
    its own); with it, the value reaches the solver."""
    import qvsym.hb.frc as frc_module
    from qvsym.errors import ConvergenceError

    seen = []

    def spy(model, **kwargs):
        seen.append(kwargs)
        raise ConvergenceError("stopped by the test")

    monkeypatch.setattr(frc_module, "frc", spy)
    assert main(["frc", "duffing", "--omega", "1:2", "--quiet"]) == 1
    assert main(["frc", "duffing", "--omega", "1:2", "--method", "aft", "--quiet"]) == 1
    assert "method" not in seen[0] and seen[1]["method"] == "aft"


def test_curve_and_backbone_figures_in_hz():
    """--hz draws f = w / (2 pi): the curve's and the backbone's x data, the fold marker, the label."""
    import qvsym
    from qvsym.modal.backbone import backbones_for_curve

    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3)
    ax = curve.plot(hz=True)
    backbones_for_curve(curve)[0].plot(ax=ax, hz=True)
    assert "Hz" in ax.get_xlabel()
    xs = np.concatenate([line.get_xdata() for line in ax.get_lines()])
    assert xs.max() == pytest.approx(2.5 / TWO_PI, rel=1e-12) and xs.min() == pytest.approx(0.5 / TWO_PI, rel=1e-12)
    assert ax.get_lines()[-1].get_xdata()[0] == pytest.approx(1 / TWO_PI, rel=1e-9)   # the backbone at sqrt(k/m)
    top = max(b.omega for b in curve.bifurcations if b.kind == "fold")
    assert np.any(np.abs(xs - top / TWO_PI) < 1e-12)
