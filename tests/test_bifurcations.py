"""Bifurcation detection and exact location (qvsym.hb.detection)."""

import numpy as np
import pytest

import qvsym
from qvsym.hb.stability import monodromy
from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS


def test_neimark_sacker_of_the_two_dof_quarter_car():
    model = qvsym.load_model(NS["model"]).with_params(**NS["params"])
    found = {}
    for H in (3, NS["harmonics"]):
        curve = qvsym.frc(model, omega=NS["omega"], harmonics=H)
        found[H] = sorted(b.omega for b in curve.bifurcations if b.kind == "neimark-sacker")
        assert len(found[H]) == 2
    assert found[3] == pytest.approx(found[NS["harmonics"]], abs=1e-6)
    assert found[NS["harmonics"]] == pytest.approx(NS["neimark_sacker"], abs=1e-6)
    system = qvsym.harmonic_system(model, NS["harmonics"])
    for b in curve.bifurcations:
        # independent check: the monodromy matrix of the exact orbit has a complex pair on
        # the unit circle there
        mu, _, _ = monodromy(system, b.Q, b.omega, refine=True)
        pair = mu[np.abs(mu.imag) > 1e-3]
        assert len(pair) >= 2 and np.max(np.abs(np.abs(pair[:2]) - 1)) < 1e-6
    # the window between them is unstable through the complex pair only
    inside = (curve.omega > found[5][0] + 1e-3) & (curve.omega < found[5][1] - 1e-3)
    assert inside.any() and not curve.stable[inside].any()
    top = curve.multipliers[inside][:, 0]
    assert np.all(np.abs(top.imag) > 1e-3)


def test_sdof_model_has_no_neimark_sacker():
    # Liouville: the two multipliers multiply to exp(-c1 T / m) < 1, so a complex pair can
    # never reach the unit circle
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    curve = qvsym.frc(model, omega=(0.5, 30.0), harmonics=5)
    assert not [b for b in curve.bifurcations if b.kind == "neimark-sacker"]
    cplx = np.abs(curve.multipliers.imag).max(axis=1) > 1e-9
    assert np.all(np.abs(curve.multipliers[cplx]) < 1)


@pytest.fixture(scope="module")
def lower_branch():
    # quarter-vehicle at its defaults, traced down from 60 rad/s (the low, non-resonant
    # branch that a sweep from rest follows; docs/design.md section 1 saw period 2 near 2.1-2.35 w_n)
    return qvsym.frc("quarter-vehicle", omega=(8.0, 60.0), harmonics=5, direction=-1)


def test_period_doubling_located_exactly(lower_branch):
    pds = sorted(b.omega for b in lower_branch.bifurcations if b.kind == "period-doubling")
    assert len(pds) == 2
    wn = np.sqrt(17.9e3 / 365.0)
    assert 2.0 < pds[0] / wn < pds[1] / wn < 2.35
    system = qvsym.harmonic_system("quarter-vehicle", 5)
    for b in lower_branch.bifurcations:
        if b.kind != "period-doubling":
            continue
        mu, _, _ = monodromy(system, b.Q, b.omega, refine=True)
        assert np.min(np.abs(mu + 1)) < 1e-6  # a multiplier at -1, from the time domain
    # and the same points with H = 7 (converged in H)
    c7 = qvsym.frc("quarter-vehicle", omega=(8.0, 60.0), harmonics=7, direction=-1)
    assert sorted(b.omega for b in c7.bifurcations if b.kind == "period-doubling") == pytest.approx(pds, abs=1e-5)


def test_branch_switching_onto_period_two(lower_branch):
    from qvsym.hb.frc import point_at
    from qvsym.hb.switching import switch_to_period_doubled

    pd = min((b for b in lower_branch.bifurcations if b.kind == "period-doubling"), key=lambda b: b.omega)
    branch = switch_to_period_doubled(lower_branch, pd, omega=(8.0, 20.0))
    assert branch.subharmonic == 2 and branch.harmonics == 10
    # it leaves the period-1 branch at the PD point, supercritically: stable for w > w_pd
    assert [b.kind for b in branch.bifurcations] == ["branch-point"]
    assert branch.bifurcations[0].omega == pytest.approx(pd.omega, abs=1e-8)
    assert branch.omega.min() == pytest.approx(pd.omega, abs=1e-4) and branch.omega.max() == 20.0
    assert np.all(branch.stable[branch.omega > pd.omega + 0.05])
    # the orbit is genuinely of period 2 T: odd harmonics of theta = w t / 2 are present,
    # and shooting over 2 T confirms both orbit and stability
    Q = point_at(branch, 15.5)
    amps = branch.layout.amplitudes(Q)
    assert amps[1] > 1e-2
    system = qvsym.harmonic_system("quarter-vehicle", 10, subharmonic=2)
    mu, _, x0 = monodromy(system, Q, 15.5, refine=True)
    from qvsym.hb.stability import hill_multipliers

    assert np.max(np.abs(np.sort_complex(mu) - np.sort_complex(hill_multipliers(system, Q, 15.5)))) < 1e-5
    assert np.max(np.abs(mu)) < 1


def test_symmetry_breaking_branch_point_of_the_harmonicbalance_case():
    # Duffing (odd restoring force) with strong forcing: below w ~ 1.185 the symmetric
    # orbit is unstable through a real multiplier > 1 and even harmonics can grow: a
    # pitchfork, detected as a branch point (no fold: w keeps increasing through it).
    # It needs many harmonics: H = 5, 7, 10 put it at 1.18071, 1.18495, 1.18509.
    model = qvsym.load_model("duffing").with_params(c=0.2, k3=2.0, F=3.0)
    curve = qvsym.frc(model, omega=(1.0, 1.5), harmonics=10)
    bps = [b for b in curve.bifurcations if b.kind == "branch-point"]
    assert len(bps) == 1 and not [b for b in curve.bifurcations if b.kind == "fold"]
    b = bps[0]
    assert b.omega == pytest.approx(1.185092, abs=1e-5)
    assert np.all(np.diff(curve.omega) > 0)
    assert np.min(np.abs(b.multipliers - 1)) < 1e-9  # Hill: a multiplier at +1 there
    system = qvsym.harmonic_system(model, 10)
    mu, _, _ = monodromy(system, b.Q, b.omega, refine=True)
    assert np.min(np.abs(mu - 1)) < 2e-5  # and from the time domain
    assert not curve.stable[0] and curve.stable[-1]


def test_multipliers_are_exact_on_a_linear_model():
    # m x'' + c x' + k x: multipliers exp(s T), s = -c/2m +- i sqrt(k/m - c^2/4m^2)
    model = qvsym.load_model("duffing").with_params(k3=0.0, c=0.1)
    curve = qvsym.frc(model, omega=(0.3, 3.0), harmonics=3)
    s = -0.05 + 1j * np.sqrt(1 - 0.05**2)
    for j in range(0, len(curve), 7):
        T = 2 * np.pi / curve.omega[j]
        exact = np.exp(np.array([s, s.conjugate()]) * T)
        assert np.max(np.abs(np.sort_complex(curve.multipliers[j]) - np.sort_complex(exact))) < 1e-10


def test_cli_period_doubled_branches(tmp_path):
    import json

    from qvsym.cli import main

    out = tmp_path / "pd.json"
    assert main(["frc", "quarter-vehicle", "-H", "5", "--omega", "8:20", "--direction", "down",
                 "--period-doubled", "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    pds = sorted(b["omega"] for b in data["bifurcations"] if b["type"] == "period-doubling")
    assert len(pds) == 2 and len(data["branches"]) == 2
    starts = sorted(br["bifurcations"][0]["omega"] for br in data["branches"])
    assert starts == pytest.approx(pds, abs=1e-9)
    assert all(br["subharmonic"] == 2 and br["bifurcations"][0]["type"] == "branch-point" for br in data["branches"])
    # the supercritical one (lower w) is stable, the subcritical one unstable
    low = min(data["branches"], key=lambda br: br["bifurcations"][0]["omega"])
    high = max(data["branches"], key=lambda br: br["bifurcations"][0]["omega"])
    assert all(low["stable"][1:]) and not any(high["stable"][1:])


def test_non_smooth_model_by_aft(tmp_path):
    # a one-sided stop (Max term): AFT only; enough phases give one clean hardening fold pair
    path = tmp_path / "stop.toml"
    path.write_text("""[model]
name = "duffing-stop"
coordinates = ["x"]
[parameters]
m = 1.0
c = 0.1
k = 1.0
kb = 10.0
g = 0.5
F = 0.3
[energy]
kinetic = "m*x_dot**2/2"
potential = "k*x**2/2"
dissipation = "c*x_dot**2/2"
[forces]
x = "F*cos(w*t) - kb*Max(x - g, 0)"
""")
    curve = qvsym.frc(str(path), omega=(1.0, 2.0), harmonics=7, method="aft", samples=1024)
    folds = sorted(b.omega for b in curve.bifurcations if b.kind == "fold")
    assert folds == pytest.approx([1.2592, 1.4330], abs=1e-3)  # AFT of a kink: ~1e-4 from the sampling
    # round-off harmonics never produce peaks; the even harmonics here are real (one-sided)
    assert all(p.amplitude > 1e-6 for p in curve.peaks)


def test_a_period_two_branch_that_cannot_start_raises_convergence_error(lower_branch, monkeypatch):
    """When the continuation fails before its first step (no partial branch), the failure is
    the answer: a ConvergenceError naming it (was an AttributeError on the missing branch,
    which the command line reported as an internal error)."""
    import qvsym.hb.switching as switching
    from qvsym.errors import ConvergenceError

    def fails(*args, **kwargs):
        raise ConvergenceError("no step from the period-doubling point")

    monkeypatch.setattr(switching, "continue_branch", fails)
    pd = min((b for b in lower_branch.bifurcations if b.kind == "period-doubling"), key=lambda b: b.omega)
    with pytest.raises(ConvergenceError, match="no step from the period-doubling point"):
        switching.switch_to_period_doubled(lower_branch, pd, omega=(8.0, 20.0), stability=False)
