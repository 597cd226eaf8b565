"""Map quantities (motion via qvsym.dynamics.classify, largest Lyapunov exponent), the figure and the
`qvsym map` command line, checked against exact values and the design's reference cases."""

import json

import numpy as np
import pytest

import qvsym
from qvsym.cli import main
from qvsym.sweep.engine import Axis, SweepSpec, run_sweep

LINEAR = dict(m=1.0, c=0.3, k=1.0, k3=0.0)
# twin-well Duffing x'' + 0.2 x' - x + x^3 = F cos t: chaotic at F = 0.3 (largest exponent
# 0.159 +- 0.01 1/s, the reference case of the dynamics tests), period-1 in one well at small F
TWIN_WELL = dict(k=-1.0, c=0.2, k3=1.0)


def test_lyapunov_map_of_linear_oscillator_is_minus_c_over_2m():
    spec = SweepSpec(model=qvsym.load_model("duffing").with_params(**LINEAR), x=Axis("omega", 0.8, 1.6, 3),
                     quantity="lyapunov", periods=80, transient=10, steps_per_period=64, chunk_size=2)
    result = run_sweep(spec, backend="serial")
    # both exponents of an underdamped linear oscillator are -c/(2m) = -0.15 1/s
    np.testing.assert_allclose(result.values, -0.15, atol=3e-3)


def test_twin_well_duffing_motion_and_exponent_over_forcing():
    model = qvsym.load_model("duffing").with_params(**TWIN_WELL)
    common = dict(model=model, x=Axis("F", 0.05, 0.30, 2), omega=1.0, transient=100, steps_per_period=64,
                  chunk_size=1)
    motion = run_sweep(SweepSpec(quantity="motion", periods=300, **common), backend="serial")
    assert motion.fields["motion"].tolist() == [1, -1]  # period-1, chaotic
    assert motion.to_json()["motion"] == ["period-1", "chaotic"]
    assert motion.fields["zero_one_K"][1] > 0.8
    lyap = run_sweep(SweepSpec(quantity="lyapunov", periods=500, **common), backend="serial")
    assert abs(lyap.values[1] - 0.159) < 0.015
    # a period-1 orbit of x'' + c x' + ...: the two exponents sum to -c/m = -0.2 (Liouville)
    # and are equal (complex multipliers), so the largest is -c/(2m)
    assert abs(lyap.values[0] + 0.1) < 2e-3


def test_quarter_vehicle_period_two_window():
    # docs/design.md section 1: period-2 motion near w / w_n = 2.1-2.35 (w_n = 7.0 rad/s) at the
    # default damping, period-1 below and above
    spec = SweepSpec(model=qvsym.load_model("quarter-vehicle"), x=Axis("omega", 10.0, 20.0, 3),
                     quantity="motion", periods=150, transient=50, steps_per_period=64, chunk_size=3)
    result = run_sweep(spec, backend="serial")
    assert result.fields["motion"].tolist() == [1, 2, 1]
    assert result.fields["period"].tolist() == [1, 2, 1]


def test_motion_map_of_linear_oscillator_is_period_one_everywhere():
    model = qvsym.load_model("duffing").with_params(**LINEAR)
    spec = SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), quantity="motion",
                     periods=130, transient=30, steps_per_period=32, chunk_size=8)
    result = run_sweep(spec, backend="serial")
    assert np.all(result.fields["motion"] == 1)
    data = result.to_json()
    assert data["motion_counts"] == {"period-1": 24}
    json.dumps(data, allow_nan=False)


def test_motion_settings_too_short_for_classification_are_refused():
    with pytest.raises(qvsym.InputError, match="at least 100 periods after the transient"):
        SweepSpec(model=qvsym.load_model("duffing"), x=Axis("omega", 0.5, 2.0, 3), quantity="motion",
                  periods=60, steps_per_period=32)


def test_cli_map_writes_json_and_figure_and_resumes(tmp_path, capsys):
    args = ["map", "duffing", "--set", "k3=0", "--set", "c=0.3", "--x", "w=0.5:2:6", "--y", "F=0.5:2:4",
            "--quantity", "amplitude", "--periods", "60", "--steps-per-period", "128", "--chunk-size", "5",
            "--workers", "1", "--quiet", "--store", str(tmp_path / "s")]
    assert main(args + ["--json", str(tmp_path / "m.json"), "--plot", str(tmp_path / "m.png")]) == 0
    data = json.loads((tmp_path / "m.json").read_text())
    assert data["shape"] == [4, 6] and data["x"]["name"] == "omega" and data["y"]["name"] == "F"
    assert data["x"]["label"] == "exciter frequency ω (rad/s)" and data["y"]["label"] == "F (N)"
    a1 = np.array(data["fields"]["a1"])
    W, F = np.meshgrid(data["x"]["values"], data["y"]["values"])
    np.testing.assert_allclose(a1, F / np.sqrt((1 - W**2) ** 2 + (0.3 * W) ** 2), rtol=1.2e-3)
    assert data["chunks"] == {"total": 5, "computed": 5, "reused": 0}
    assert (tmp_path / "m.png").stat().st_size > 10_000
    # the same command again: nothing recomputed, identical JSON
    assert main(args + ["--json", str(tmp_path / "m2.json")]) == 0
    again = json.loads((tmp_path / "m2.json").read_text())
    assert again["chunks"] == {"total": 5, "computed": 0, "reused": 5}
    assert again["fields"] == data["fields"]
    # a different sweep into the same store: exit 2 with one line
    capsys.readouterr()
    assert main([a if a != "60" else "61" for a in args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "different sweep (differs in settings.periods)" in err


@pytest.mark.parametrize("bad, message", [
    (["--x", "w=2:1:5"], "upper bound"),
    (["--x", "zeta=0:1:5"], "neither omega nor a parameter"),
    (["--x", "w0.5:2:5"], "NAME=LO:HI:N"),
    (["--x", "k=0.5:2:5"], "--omega"),
])
def test_cli_bad_input_exits_2_with_one_line(bad, message, capsys):
    assert main(["map", "duffing", "--quantity", "amplitude", "--quiet", *bad]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0


def test_figures_categorical_legend_and_colorbar():
    import matplotlib

    matplotlib.use("Agg")
    model = qvsym.load_model("quarter-vehicle")
    spec = SweepSpec(model=model, x=Axis("omega", 10.0, 20.0, 3), y=Axis("me", 5.0, 6.0, 2), quantity="motion",
                     periods=150, transient=50, steps_per_period=64, chunk_size=6)
    result = run_sweep(spec, backend="serial")
    ax = result.plot()                      # one panel: the Axes (its colour bar or legend belongs to it)
    fig = ax.figure
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    expected = sorted({int(c) for c in result.fields["motion"].ravel()})
    assert labels == [f"period-{c}" for c in expected] and "period-2" in labels
    assert ax.get_xlabel() == "exciter frequency ω (rad/s)" and ax.get_ylabel() == "me (kg m)"
    spec = SweepSpec(model=model, x=Axis("omega", 10.0, 20.0, 3), y=Axis("me", 5.0, 6.0, 2), periods=40,
                     steps_per_period=32, chunk_size=6)
    fig = run_sweep(spec, backend="serial").plot().figure
    assert fig.axes[1].get_ylabel() == "steady-state max |x| (m)"  # the colorbar


def test_poincare_sweep_is_a_fresh_start_bifurcation_diagram(tmp_path):
    spec = SweepSpec(model=qvsym.load_model("quarter-vehicle"), x=Axis("omega", 10.0, 20.0, 3),
                     quantity="poincare", periods=260, transient=200, steps_per_period=64, chunk_size=2)
    result = run_sweep(spec, store=tmp_path / "s", backend="serial")
    P = result.fields["poincare"]
    assert P.shape == (3, 2, 61)
    x = P[:, 0, :]
    spread = lambda row: (row.max() - row.min()) / np.abs(row).max()  # noqa: E731
    # period-1, period-2 (two alternating points, the window of docs/design.md section 1.4), period-1
    assert spread(x[0]) < 1e-6 and spread(x[2]) < 1e-6
    assert spread(x[1]) > 1e-2
    np.testing.assert_allclose(x[1, 2::2], x[1, 0:-2:2], rtol=1e-6)
    again = run_sweep(spec, store=tmp_path / "s", backend="serial")
    assert again.computed == () and np.array_equal(again.fields["poincare"], P)
    fig = result.plot(tmp_path / "bif.png").figure
    assert fig.axes[0].get_ylabel() == "x(kT) (m)" and (tmp_path / "bif.png").stat().st_size > 5000


def test_quasi_periodic_window_between_the_neimark_sacker_points():
    # helper A's continuation (Hill's method) finds Neimark-Sacker points of quarter-car-2dof at
    # w = 75.47 and 77.77 rad/s: a 1-D motion sweep must show a torus between them only
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as ns

    model = qvsym.load_model(ns["model"]).with_params(**ns["params"])
    spec = SweepSpec(model=model, x=Axis("omega", 74.0, 79.0, 6), quantity="motion", periods=400, transient=200,
                     steps_per_period=64, chunk_size=3)
    result = run_sweep(spec, backend="serial")
    inside = (spec.x.values > ns["neimark_sacker"][0]) & (spec.x.values < ns["neimark_sacker"][1])
    assert inside.tolist() == [False, False, True, True, False, False]
    assert result.to_json()["motion"] == ["quasi-periodic" if i else "period-1" for i in inside]
