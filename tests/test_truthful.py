"""No silent hang, no silent success (issue 28): a runaway branch stops with its reason, an
undamped mode is named before solving, a failed or skipped piece of work is counted in the
result's status and message."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.errors import ConvergenceError
from qvsym.model.toml_format import model_from_toml

REPO = Path(__file__).resolve().parents[1]

#: a user's road-driven two-DOF car (issue 28): body ms, wheel mu, suspension spring ks with
#: cubic hardening k3, linear damper cs, tyre spring kt (no tyre damping), road amplitude Y.
#: At large suspension travel the hardening spring locks body and wheel together: one mass
#: ms + mu on the undamped tyre, sqrt(kt / (ms + mu)) = 21.854 rad/s, so the branch of a
#: lightly damped car follows that undamped mode without bound.
CAR_TOML = """\
[model]
name = "user-car"
coordinates = ["zs", "zu"]

[parameters]
ms = 300.0
mu = 35.0
ks = 18e3
k3 = 5e6
cs = 1000.0
kt = 160e3
Y = 0.01

[energy]
kinetic = "ms*zs_dot**2/2 + mu*zu_dot**2/2"
potential = "ks*(zs - zu)**2/2 + k3*(zs - zu)**4/4 + kt*(zu - y)**2/2"
dissipation = "cs*(zs_dot - zu_dot)**2/2"

[inputs]
y = "Y*cos(w*t)"

[outputs]
travel = "zs - zu"
body_acc = "zs_ddot"
"""


@pytest.fixture(scope="module")
def car_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("car") / "car.toml"
    path.write_text(CAR_TOML)
    return path


@pytest.fixture(scope="module")
def car():
    return model_from_toml(CAR_TOML, source="car.toml")


def _qvsym(args, cwd, timeout=240):
    """Run the command line in a subprocess; a hang fails the test by the harness's timeout
    (subprocess.TimeoutExpired), not by a timed assertion."""
    env = dict(os.environ, PYTHONPATH=str(REPO), MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "qvsym", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout)


# ----------------------------------------------------------------- the runaway branch

@pytest.mark.parametrize("options", [[], ["--no-stability"]], ids=["stability", "no-stability"])
def test_a_runaway_branch_stops_with_its_reason_whatever_the_options(car_file, options, tmp_path):
    """Before the fix the stability run hung over 10 minutes in the monodromy fallback while
    the branch ran away to 3.4e6 m (the run without stability failed after 2 s at that size)."""
    out = _qvsym(["frc", str(car_file), "--set", "cs=300", "-H", "5", "--omega", "3:30", "--json", "r.json",
                  *options], cwd=tmp_path)
    assert out.returncode == 1, out.stderr
    assert "the branch runs away: max |zs| = " in out.stderr and "check the damping of every mode" in out.stderr
    assert "RuntimeWarning" not in out.stderr
    data = json.loads((tmp_path / "r.json").read_text())
    assert data["status"] == -1 and not data["success"] and "runs away" in data["message"]
    size = np.max(np.abs(data["max_abs"]))
    start = np.abs(data["max_abs"][0])
    # stopped at the first point past 1e4 times the start (the step is at most a few per cent)
    assert 1e4 * start < size < 1.2e4 * start
    assert len(data["omega"]) > 100   # the points computed so far are kept


@pytest.mark.parametrize("engine", ["compiled", "python"])
def test_max_amplitude_stops_a_branch_where_the_user_says(car, engine):
    with pytest.raises(ConvergenceError, match=r"past max_amplitude = 0\.5") as info:
        qvsym.frc(car.with_params(cs=300.0), omega=(3.0, 30.0), harmonics=3, stability=False, max_amplitude=0.5,
                  engine=engine)
    curve = info.value.partial
    sizes = curve.max_abs()
    assert curve.status == -1 and sizes[-1] > 0.5 and np.all(sizes[:-1] <= 0.5)


# ----------------------------------------------------------------- the undamped car

def _undamped_frequencies(p):
    """Natural frequencies of the car linearised at rest, written out here: M = diag(ms, mu),
    K = [[ks, -ks], [-ks, ks + kt]] (rad/s, ascending)."""
    M = np.diag([p["ms"], p["mu"]])
    K = np.array([[p["ks"], -p["ks"]], [-p["ks"], p["ks"] + p["kt"]]])
    return np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real))


def test_the_undamped_car_is_named_before_solving_and_fails_instead_of_1e22_m(car_file, car, tmp_path):
    """Before the fix: exit 0 after 104 s, 'fold w = 21.854335 rad/s max|zs| = 1.36715e+22'
    among raw numpy overflow warnings."""
    out = _qvsym(["frc", str(car_file), "--set", "cs=0", "-H", "5", "--omega", "3:30"], cwd=tmp_path)
    w = _undamped_frequencies(car.params)
    line = next(x for x in out.stderr.splitlines() if "undamped modes at" in x)
    assert f"{w[0]:.6g} rad/s" in line and f"{w[1]:.6g} rad/s" in line and "1 of them in the range" in line
    assert out.stderr.index("undamped modes") < out.stderr.index("runs away")   # named before the solution
    assert out.returncode == 1 and "e+22" not in out.stdout + out.stderr
    assert "RuntimeWarning" not in out.stderr and "overflow" not in out.stderr


def test_undamped_modes_of_the_linearisation(car):
    from qvsym.hb.undamped import undamped_modes

    undamped = qvsym.harmonic_system(car.with_params(cs=0.0), 3)
    np.testing.assert_allclose(undamped_modes(undamped), _undamped_frequencies(car.params), rtol=1e-12)
    assert undamped_modes(qvsym.harmonic_system(car.with_params(cs=300.0), 3)).size == 0
    # a damper on one coordinate of two equal masses on equal springs leaves no mode undamped,
    # but a damper between two masses with the same motion in the in-phase mode does
    twin = qvsym.Model(name="twin", coordinates=("a", "b"), parameters=(("c", 1.0), ("F", 1.0)),
                       kinetic="a_dot**2/2 + b_dot**2/2", potential="a**2/2 + b**2/2 + (a - b)**2/2",
                       dissipation="c*(a_dot - b_dot)**2/2", forces=(("a", "F*cos(w*t)"),))
    np.testing.assert_allclose(undamped_modes(qvsym.harmonic_system(twin, 1)), [1.0], rtol=1e-12)


# ----------------------------------------------------------------- statistics of a simulation

def test_rms_of_a_period_two_motion_comes_from_its_time_series():
    """The quarter vehicle at w = 15.5 rad/s settles on a period-2 motion. Before the fix the
    RMS came from the harmonics k w only: 0.0148 against 0.0223 from the time history."""
    kw = dict(periods=240, transient=160, steps_per_period=128)
    sim = qvsym.simulate("quarter-vehicle", 15.5, record="steady", **kw)
    pc = sim.poincare[0, -6:, 0]
    assert abs(pc[0] - pc[1]) > 1e-2 and np.allclose(pc[::2], pc[0], atol=1e-6)   # period 2, not 1
    t, x = sim.steady_state(0, "x")
    direct = np.sqrt(np.mean(x[:-1] ** 2))          # the stored samples of whole periods, written out here
    assert sim.output("x").rms()[0] == pytest.approx(direct, rel=1e-9)
    assert direct == pytest.approx(0.0223, abs=1e-4)
    from qvsym.time.series import periodic_trajectories

    assert not periodic_trajectories(sim)[0]
    # the harmonics of w alone miss the w / 2 content
    assert np.sqrt(np.sum(sim.harmonics[0, 1:, 0] ** 2) / 2 + sim.harmonics[0, 0, 0] ** 2) < 0.7 * direct
    # declared as period 2, the harmonics of w / 2 carry it all
    two = qvsym.simulate("quarter-vehicle", 15.5, record="steady", subharmonic=2, **kw)
    assert periodic_trajectories(two)[0]
    assert two.output("x").rms()[0] == pytest.approx(direct, rel=1e-4)
    # without a stored history the statistics are refused, not made up
    summary = qvsym.simulate("quarter-vehicle", 15.5, **kw)
    with pytest.raises(qvsym.errors.InputError, match="record='steady'"):
        summary.output("x")


def test_ride_comfort_of_a_quasi_periodic_motion_comes_from_its_time_series():
    """quarter-car-2dof at 66 rad/s (between its Neimark-Sacker points): before the fix the
    body acceleration RMS was 2.51 against 5.71 m/s^2 from the time history."""
    from qvsym.vehicle.comfort import ride_comfort

    S = 128
    sim = qvsym.simulate("quarter-car-2dof", 66.0, periods=500, transient=250, steps_per_period=S, record="steady")
    rc = ride_comfort(sim)
    t, zs = sim.steady_state(0, "zs")
    dt = t[1] - t[0]
    acc = (zs[2:] - 2 * zs[1:-1] + zs[:-2]) / dt**2   # central second difference, O(dt^2)
    direct = np.sqrt(np.mean(acc ** 2))
    # the difference quotient errs by about (k w dt)^2 / 12 = 2e-4 at the fundamental
    assert rc.rms["body_acc"][0] == pytest.approx(direct, rel=3e-3)
    assert direct > 5.0
    road = rc.rms["travel"][0]
    travel = np.sqrt(np.mean((zs - sim.steady_state(0, "zu")[1])[:-1] ** 2))
    assert road == pytest.approx(travel, rel=1e-9)


# ----------------------------------------------------------------- families, silent drops

def test_a_family_whose_members_stopped_at_max_points_is_not_complete():
    from qvsym.results import STOPPED

    study = qvsym.frc_family("duffing", vary={"c": [0.1, 0.2]}, omega=(0.2, 3.0), harmonics=3, max_points=20,
                             stability=False)
    assert all(c.status == STOPPED and len(c) == 20 for c in study.items)
    assert study.status == STOPPED and not study.status == 0
    assert len(study.messages) == 2 and "c = 0.1: stopped after max_points = 20" in study.message
    whole = qvsym.frc_family("duffing", vary={"c": [0.1, 0.2]}, omega=(0.2, 3.0), harmonics=3, stability=False)
    assert whole.status == 0 and whole.message == "complete"


def test_loci_leave_the_invalid_part_out_of_the_region_chart_and_name_the_failed_start_curves(car):
    """The car's fold locus in (omega, cs): before the fix the chart shaded a 'three periodic
    solutions' region up to cs = 1200 along a locus that sits at max |zs| = 25 m with a
    truncation estimate up to 5e-2, and the start curves at cs = 375, which run away, were
    dropped without a word."""
    from qvsym.codegen.loader import time_domain
    from qvsym.hb.aft import truncation_ratio
    from qvsym.hb.frc import TRUNCATION_WARNING

    r = qvsym.loci(car, omega=(3.0, 30.0), param={"cs": (100.0, 1200.0)}, kinds="fold", harmonics=5)
    (locus,) = r.loci
    assert locus.amplitude.max() > 20.0 and np.any(~locus.valid)
    # the validity is the truncation estimate of each point, recomputed here
    system = qvsym.harmonic_system(car, 5)
    bad = int(np.flatnonzero(~locus.valid)[0])
    params = np.array(system.params, dtype=float)
    params[car.parameter_names.index("cs")] = locus.b[bad]
    ratio = truncation_ratio(time_domain(car), system.layout, locus.Q[:, bad:bad + 1], np.array([locus.a[bad]]),
                             params[:, None])
    assert ratio > TRUNCATION_WARNING and locus.truncation[bad] == pytest.approx(ratio, rel=1e-9)
    assert r.regions() == []   # the region it bounds is left out
    assert "outside the validity of H = 5" in locus.message
    assert r.status == qvsym.results.PARTIAL and "the start curve at cs = 375 (up omega) failed" in r.message
    assert not r.message.startswith("complete")   # a partial result does not open with "complete"
    # a user's amplitude limit marks the points above it
    limited = qvsym.loci(car, omega=(3.0, 30.0), param={"cs": (100.0, 1200.0)}, kinds="fold", harmonics=5,
                         start_values=[200.0], max_amplitude=1.0)
    (locus,) = limited.loci
    assert np.all(~locus.valid[locus.amplitude > 1.0]) and "max_amplitude = 1" in locus.message


def test_a_special_point_whose_location_fails_is_named(monkeypatch):
    """Brent's method failing on every step: before the fix the duffing cusp was dropped
    without a word."""
    import qvsym.locus.tracer as tracer

    def broken(*args, **kw):
        raise RuntimeError("no convergence")

    monkeypatch.setattr(tracer, "brentq", broken)
    r = qvsym.loci("duffing", omega=(0.5, 3.0), param={"F": (0.2, 1.5)}, harmonics=1, start_values=[1.0])
    assert not r.points_of_kind("cusp")
    assert "a cusp between (" in r.loci[0].message and "was not located (RuntimeError: no convergence)" in \
        r.loci[0].message


def test_hill_multipliers_that_nothing_confirmed_are_labelled_and_counted(car, monkeypatch):
    """Where Hill's multipliers fail Liouville's check the monodromy matrix decides; when that
    integration fails too, Hill's answer was returned labelled "hill" and the curve said
    "complete". The car at cs = 300 fails Liouville's check above about 12 rad/s at H = 5."""
    import qvsym.hb.stability as stability

    model = car.with_params(cs=300.0)
    honest = qvsym.frc(model, omega=(3.0, 16.0), harmonics=5)
    assert honest.stability_fallbacks > 0 and "unchecked" not in honest.message

    def broken(*args, **kw):
        raise ConvergenceError("monodromy integration failed (test)")

    monkeypatch.setattr(stability, "monodromy", broken)
    # the batched fallback of floquet_multipliers_batch: every point failed
    monkeypatch.setattr(stability, "monodromy_many", lambda system, Q, *a, **kw: [None] * Q.shape[1])
    curve = qvsym.frc(model, omega=(3.0, 16.0), harmonics=5)
    system = qvsym.harmonic_system(model, 5)
    k = len(curve) - 1
    mu, how = stability.floquet_multipliers(system, curve.Q[:, k], curve.omega[k])
    assert how == stability.UNCHECKED
    assert f"stability unchecked at {honest.stability_fallbacks} of {len(curve)} points" in curve.message
    assert "the monodromy integration failed" in curve.message


def test_the_monodromy_fallback_shows_progress(car, capsys):
    """The per-point fallbacks (about a second each) draw a progress bar when asked; before the
    fix the stage after the continuation's bar printed nothing for minutes."""
    from qvsym.hb.stability import floquet_multipliers_batch

    model = car.with_params(cs=300.0)
    curve = qvsym.frc(model, omega=(3.0, 16.0), harmonics=5, stability=False)
    system = qvsym.harmonic_system(model, 5)
    last = range(len(curve) - 6, len(curve))     # on the hardening branch above 15 rad/s
    Q, omega = curve.Q[:, last], curve.omega[last]
    J = np.array([system.jacobian(Q[:, k], omega[k])[0] for k in range(len(last))])
    params = np.repeat(np.array(system.params, dtype=float)[:, None], len(last), axis=1)
    capsys.readouterr()
    mu, methods = floquet_multipliers_batch(system, Q, omega, params, J, progress=True)
    assert "monodromy" in methods
    assert "stability: Liouville check failed, monodromy" in capsys.readouterr().err


def test_frc_command_line_stops_at_max_amplitude_and_refuses_a_bad_one(car_file, tmp_path, capsys):
    # the library's option on the command line: the partial curve written, every kept point within A
    from qvsym.cli import main

    out = tmp_path / "limited.json"
    code = main(["frc", str(car_file), "--set", "cs=300", "-H", "3", "--omega", "3:30", "--no-stability",
                 "--max-amplitude", "0.5", "--json", str(out)])
    assert code != 0 and "past max_amplitude = 0.5" in capsys.readouterr().err
    data = json.loads(out.read_text())
    assert len(data["omega"]) > 10
    with pytest.raises(qvsym.errors.InputError, match="max_amplitude = -1.0: give a positive number"):
        qvsym.frc(qvsym.load_model("duffing"), omega=(0.5, 2.0), harmonics=1, max_amplitude=-1.0)
