"""Labelled arrays: every result kind's ``to_xarray`` keeps values, coordinates and units, and
``save``/``load`` through netCDF (.nc) and Zarr (.zarr) give them back unchanged.

References: the linear Duffing oscillator's closed-form amplitude F / sqrt((k - m w^2)^2 + (c w)^2)
(the map is read through its labelled coordinates, so a swapped or shifted axis fails); every
other check compares the Dataset with the qvsym object it came from, value by value.
"""

import subprocess
import sys

import numpy as np
import pytest

import qvsym
from qvsym.errors import InputError
from qvsym.hb.curve import Curve
from qvsym.labelled import load_dataset
from qvsym.sweep.engine import Axis, SweepResult, SweepSpec, run_sweep

xr = pytest.importorskip("xarray")
pytest.importorskip("zarr")

SUFFIXES = [".nc", ".zarr"]


@pytest.fixture(scope="module")
def curve():
    return qvsym.frc(qvsym.load_model("duffing"), omega=(0.5, 2.0), harmonics=5)


@pytest.fixture(scope="module")
def linear_map():
    model = qvsym.load_model("duffing").with_params(k3=0.0, c=0.3)
    spec = SweepSpec(model=model, x=Axis("omega", 0.5, 2.0, 6), y=Axis("F", 0.5, 2.0, 4), quantity="amplitude",
                     periods=60, steps_per_period=128, chunk_size=5, engine="numpy")
    return run_sweep(spec, backend="serial")


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_curve_round_trip(curve, tmp_path, suffix):
    ds = curve.to_xarray()
    assert ds["omega"].attrs["units"] == "rad/s" and ds["x_max_abs"].attrs["units"] == "m"
    assert ds.attrs["param_k3"] == 1.0 and ds.attrs["harmonics"] == 5
    np.testing.assert_array_equal(ds["x_amplitude"].values, curve.amplitudes(0))
    np.testing.assert_array_equal(ds["coefficients"].sel(unknown="x__c1").values, curve.Q[1])
    path = curve.save(tmp_path / f"frc{suffix}")
    back = Curve.load(path)
    np.testing.assert_array_equal(back.Q, curve.Q)
    np.testing.assert_array_equal(back.omega, curve.omega)
    np.testing.assert_array_equal(back.stable, curve.stable)
    np.testing.assert_array_equal(back.multipliers, curve.multipliers)
    assert [(b.kind, b.value) for b in back.bifurcations] == [(b.kind, b.value) for b in curve.bifurcations]
    assert back.model.parameters == curve.model.parameters and back.message == curve.message
    disk = load_dataset(path)
    assert disk["omega"].attrs["units"] == "rad/s" and disk["x_amplitude"].attrs["units"] == "m"


def test_map_coordinates_are_the_swept_values(linear_map):
    ds = linear_map.to_xarray()
    assert ds["a1"].dims == ("F", "omega")
    assert ds["omega"].attrs["units"] == "rad/s" and ds["F"].attrs["units"] == "N" and ds["a1"].attrs["units"] == "m"
    a1 = ds["a1"].sel(F=1.5, omega=1.1).item()
    assert a1 == pytest.approx(1.5 / np.sqrt((1 - 1.1**2) ** 2 + (0.3 * 1.1) ** 2), rel=1.2e-3)
    assert ds.attrs["param_c"] == 0.3 and ds.attrs["quantity"] == "amplitude"


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_map_round_trip(linear_map, tmp_path, suffix):
    path = linear_map.save(tmp_path / f"map{suffix}")
    back = SweepResult.load(path)
    assert back.spec == linear_map.spec
    for k, v in linear_map.fields.items():
        assert back.fields[k].dtype == v.dtype
        np.testing.assert_array_equal(back.fields[k], v, err_msg=k)
    disk = load_dataset(path)
    np.testing.assert_array_equal(disk["omega"].values, linear_map.spec.x.values)
    assert disk["F"].attrs["units"] == "N" and disk["max_abs"].attrs["units"] == "m"


def test_motion_map_carries_its_codes_as_cf_flags(tmp_path):
    spec = SweepSpec(model=qvsym.load_model("quarter-vehicle"), x=Axis("omega", 10.0, 20.0, 3),
                     y=Axis("me", 5.0, 6.0, 2), quantity="motion", periods=150, transient=50, steps_per_period=64,
                     chunk_size=6)
    result = run_sweep(spec, backend="serial")
    ds = SweepResult.load(result.save(tmp_path / "motion.nc")).to_xarray()
    motion = ds["motion"]
    meanings = dict(zip(motion.attrs["flag_values"].tolist(), motion.attrs["flag_meanings"].split()))
    assert meanings[2] == "period-2" and meanings[-1] == "chaotic"
    assert motion.sel(me=5.0, omega=15.0).item() == 2 and ds["me"].attrs["units"] == "kg m"


def test_poincare_map_keeps_state_and_sample_dimensions(tmp_path):
    spec = SweepSpec(model=qvsym.load_model("quarter-vehicle"), x=Axis("omega", 10.0, 20.0, 3), quantity="poincare",
                     periods=60, transient=50, steps_per_period=64, chunk_size=2)
    result = run_sweep(spec, backend="serial")
    ds = result.to_xarray()
    assert ds["poincare"].dims == ("omega", "state", "sample") and ds["poincare"].shape == (3, 2, 11)
    back = SweepResult.load(result.save(tmp_path / "p.zarr"))
    np.testing.assert_array_equal(back.fields["poincare"], result.fields["poincare"])


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_bifurcation_diagram_round_trip(tmp_path, suffix):
    model = qvsym.load_model("quarter-vehicle")
    diagram = qvsym.bifurcation_diagram(model, "omega", np.linspace(10.0, 20.0, 3), carry=False, transient=50,
                                        samples=8)
    ds = load_dataset(diagram.save(tmp_path / f"bif{suffix}"))
    assert ds["omega"].attrs["units"] == "rad/s" and ds["poincare"].attrs["state_units"] == "m m/s"
    np.testing.assert_array_equal(ds["omega"].values, diagram.values)
    for i, p in enumerate(diagram.poincare):
        np.testing.assert_array_equal(ds["poincare"].values[i], p)
    np.testing.assert_array_equal(ds["period"].values, diagram.period)
    assert list(ds["state"].values) == ["x", "x_dot"] and ds.attrs["param_me"] == 5.5


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_frc_family_round_trip(tmp_path, suffix):
    study = qvsym.frc_family("duffing", "c", [0.2, 0.3], omega=(0.5, 2.0), harmonics=3)
    ds = load_dataset(study.save(tmp_path / f"family{suffix}"))
    assert ds["c"].attrs["units"] == qvsym.load_model("duffing").unit_of("c")
    np.testing.assert_array_equal(ds["c"].values, [0.2, 0.3])
    for j, member in enumerate(study.items):
        n = int(ds["n_points"].values[j])
        assert n == len(member)
        np.testing.assert_array_equal(ds["omega"].values[j, :n], member.omega)
        np.testing.assert_array_equal(ds["x_max_abs"].values[j, :n], member.max_abs())
        assert np.all(np.isnan(ds["omega"].values[j, n:]))   # padding of the shorter member
    assert ds["x_max_abs"].attrs["units"] == "m"


def _loci_result():
    from qvsym.locus.loci import LociResult, Locus, SpecialPoint

    model = qvsym.load_model("quarter-vehicle")
    N = model.n_dof * 11
    first = Locus("fold", ("omega", "me"), np.array([8.0, 9.0, 10.0]), np.array([1.0, 1.5, 2.0]), np.zeros((N, 3)),
                  np.array([0.01, 0.02, 0.03]), truncation=np.array([1e-4, 2e-4, 3e-4]),
                  valid=np.array([True, True, False]))
    second = Locus("neimark-sacker", ("omega", "me"), np.array([60.0, 61.0]), np.array([3.0, 3.5]), np.zeros((N, 2)),
                   np.array([0.1, 0.2]), kappa=np.array([5.0, 5.5]), closed=True)
    point = SpecialPoint("cusp", 7.5863, 0.8346, 0, 0, 0.004, np.zeros(N))
    return LociResult(model, 5, ("omega", "me"), ((5.0, 80.0), (0.5, 10.0)), None, ("fold", "neimark-sacker"),
                      [first, second], [point])


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_loci_round_trip(tmp_path, suffix):
    result = _loci_result()
    ds = load_dataset(result.save(tmp_path / f"loci{suffix}"))
    assert ds["omega"].attrs["units"] == "rad/s" and ds["me"].attrs["units"] == "kg m"
    np.testing.assert_array_equal(ds["me"].values[0], [1.0, 1.5, 2.0])
    np.testing.assert_array_equal(ds["omega"].values[1, :2], [60.0, 61.0])
    assert np.isnan(ds["omega"].values[1, 2]) and list(ds["n_points"].values) == [3, 2]
    np.testing.assert_array_equal(ds["kappa"].values[1, :2], [5.0, 5.5])
    assert list(ds["kind"].values) == ["fold", "neimark-sacker"] and list(ds["closed"].values) == [False, True]
    assert list(ds["valid"].values[0]) == [True, True, False]
    assert ds["special_omega"].values[0] == 7.5863 and ds["special_kind"].values[0] == "cusp"
    assert ds.attrs["range_me"] == [0.5, 10.0] and ds.attrs["param_k3"] == 7.2e6


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_road_grid_round_trip(tmp_path, suffix):
    grid = qvsym.road_grid("quarter-car-2dof", [15.0, 25.0], classes="BC", seeds=(0, 1), duration=10.0,
                           backend="serial")
    ds = load_dataset(grid.save(tmp_path / f"grid{suffix}"))
    assert ds["aw"].dims == ("speed", "road_class", "seed")
    assert ds["speed"].attrs["units"] == "m/s" and ds["aw"].attrs["units"] == "m/s^2"
    assert ds["rms_travel"].attrs["units"] == "m" and ds["rms_tire_force"].attrs["units"] == "N"
    assert ds["aw"].sel(speed=25.0, road_class="C", seed=1).item() == grid.fields["aw"][1, 1, 1]
    for k, v in grid.fields.items():
        np.testing.assert_array_equal(ds[k].values, v, err_msg=k)
    assert ds.attrs["duration"] == 10.0 and ds.attrs["param_kt"] == grid.spec.model.params["kt"]


def test_a_bad_suffix_and_a_foreign_file_are_refused_in_one_line(curve, linear_map, tmp_path):
    with pytest.raises(InputError, match=r"ending in \.nc .* or \.zarr"):
        linear_map.save(tmp_path / "map.h5")
    path = curve.save(tmp_path / "frc.nc")
    with pytest.raises(InputError, match="holds no qvsym map"):
        SweepResult.load(path)


def test_without_xarray_the_error_names_the_extra(curve, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)   # import xarray now raises ImportError
    with pytest.raises(InputError, match=r'pip install "qvsym\[xarray\]"'):
        curve.to_xarray()


def test_importing_qvsym_imports_neither_xarray_nor_zarr():
    code = ("import sys, qvsym; qvsym.Curve; qvsym.road_grid; import qvsym.sweep.engine, qvsym.sweep.store; "
            "print(sorted(m for m in ('xarray', 'zarr', 'h5netcdf') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_readme_snippet_opens_a_map_with_xarray_and_plots_it(tmp_path, monkeypatch):
    """The README's "Labelled arrays" snippet, run as written (in a scratch folder)."""
    import re
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    section = readme.split("## Labelled arrays", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "map.png").stat().st_size > 5000
    assert (tmp_path / "runs" / "duffing-map.zarr" / "zarr.json").is_file()


def test_bifurcation_family_stacks_diagrams_of_different_lengths(tmp_path):
    from qvsym.dynamics.diagram import BifurcationDiagram
    from qvsym.studies.family import Study

    model = qvsym.load_model("quarter-vehicle")

    def diagram(me, K):
        values = np.array([10.0, 15.0])
        P = [np.full((K, 2), me + v) for v in values]   # a value that names its member and point
        return BifurcationDiagram(model=model.with_params(me=me), parameter="omega", values=values, poincare=P,
                                  direction="forward", sweep=np.array(["forward"] * 2), period=np.array([1, 2]),
                                  settled=np.array([True, True]), diverged=np.array([False, False]))

    study = Study(model=model, parameter="me", values=(5.0, 6.0), kind="bifurcation",
                  items=[diagram(5.0, 3), diagram(6.0, 5)])
    ds = load_dataset(study.save(tmp_path / "fam.zarr"))
    assert ds["poincare"].dims == ("me", "point", "sample", "state") and ds["poincare"].shape == (2, 2, 5, 2)
    assert ds["me"].attrs["units"] == "kg m" and ds.attrs["qvsym_kind"] == "bifurcation-family"
    np.testing.assert_array_equal(ds["poincare"].values[0, 1, :3], np.full((3, 2), 20.0))
    assert np.all(np.isnan(ds["poincare"].values[0, :, 3:]))   # the shorter member, padded
    np.testing.assert_array_equal(ds["poincare"].values[1, 0], np.full((5, 2), 16.0))
    np.testing.assert_array_equal(ds["period"].values, [[1, 2], [1, 2]])
