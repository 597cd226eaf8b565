"""IHBM against Newmark (qvsym.studies.verify) and the simulate / verify command lines."""

import json

import numpy as np
import pytest

import qvsym
from qvsym.cli import main
from qvsym.studies.verify import verify


@pytest.fixture(scope="module")
def multi_valued():
    # me = 1.5 kg m: the hardening FRC folds at w = 8.088 and 9.927 rad/s (test_continuation)
    return qvsym.load_model("quarter-vehicle").with_params(me=1.5)


@pytest.fixture(scope="module")
def verification(multi_valued):
    # S = 2048: the located peak sits next to the upper fold, where the phase is most sensitive to
    # Newmark's period error (coefficient gap 1.3e-3 at S = 512, 3.1e-4 at 1024, 7.8e-5 at 2048: dt^2)
    return verify(multi_valued, omega=(3.0, 14.0), harmonics=7, steps_per_period=2048)


def test_quarter_vehicle_ihbm_and_newmark_agree_on_every_stable_branch(verification):
    v = verification
    # >= 5 distinct frequencies, on both stable branches
    assert np.unique(np.round(v.omega, 9)).size >= 5
    assert set(v.branch.tolist()) == {0, 1}
    # one frequency inside the multi-valued range carries a point on each stable branch
    shared = [w for w in np.unique(v.omega) if np.sum(v.omega == w) == 2]
    assert shared and 8.088 < shared[0] < 9.927
    pair = v.omega == shared[0]
    lo, hi = sorted(v.newmark_max_abs[pair])
    assert hi > 3 * lo  # two distinct coexisting steady states, both reached by Newmark
    # the documented tolerance 1e-3 relative, at H = 7 (measured below 1e-4 at S = 2048)
    assert v.passed.all() and v.tolerance == 1e-3
    assert np.all(v.errors < 2e-4)
    assert not v.diverged.any()


def test_default_points_include_the_located_peaks_on_stable_branches(verification):
    """The resonances are checked: every peak the curve located on a stable branch is one of the
    verified points (same frequency, same branch), and Newmark confirms its amplitude there."""
    from qvsym.studies.verify import stable_branches

    v = verification
    branches = [b for b in stable_branches(v.curve) if b[1] - b[0] >= 2]
    on_stable = [(pk, bi) for pk in v.curve.peaks for bi, (i0, i1) in enumerate(branches) if i0 <= pk.index < i1]
    assert on_stable, "the me = 1.5 kg m curve has its primary resonance on a stable branch"
    for pk, bi in on_stable:
        hit = np.flatnonzero((v.branch == bi) & np.isclose(v.omega, pk.omega, rtol=1e-9, atol=0))
        assert hit.size == 1, (pk.omega, v.omega)
        assert v.passed[hit[0]]


def test_refinement_falls_as_dt_squared_to_the_truncation_floor(verification):
    r = verification.refinement
    assert r.steps_per_period[:5] == (64, 128, 256, 512, 1024)
    # H = 7: second order over the whole range (64..4096 steps per period)
    np.testing.assert_allclose(r.order, 2.0, atol=0.05)
    # H = 3: second order at first, then level at its truncation floor (about 9e-6)
    e3 = r.floors[3]
    assert e3[1] / e3[2] == pytest.approx(4.0, rel=0.05)
    assert e3[-1] == pytest.approx(e3[-2], rel=1e-3) and 1e-6 < e3[-1] < 1e-4
    # H = 1: the truncation error dominates at every step (about 7e-3)
    assert np.ptp(r.floors[1]) < 0.05 * r.floors[1].max()


def test_verification_against_own_newton_solution(multi_valued):
    # an independent path: Newton on the generated residual at a fixed frequency, then Newmark
    from qvsym.hb.curve import max_abs
    from qvsym.time.newmark import simulate

    hs = qvsym.harmonic_system(multi_valued, 7)
    w = 12.0
    Q = np.zeros(hs.size)
    Q[hs.layout.index(0, 1, "c")] = 1.5 * w**2 / (17.9e3 - 365 * w**2)
    for _ in range(30):
        R, J, _ = hs.residual_jacobian(Q, w)
        Q = Q - np.linalg.solve(J, R)
    assert np.max(np.abs(hs.residual(Q, w))) < 1e-9
    q0 = hs.layout.synthesize(Q, np.zeros(1))[:, 0]
    v0 = hs.layout.synthesize(Q, np.zeros(1), derivative=1)[:, 0] * w
    sim = simulate(multi_valued, w, x0=q0, v0=v0, periods=160, transient=120, steps_per_period=512,
                   max_harmonic=7, store=False)
    a = hs.layout.amplitudes(Q, 0)
    np.testing.assert_allclose(sim.harmonics[0, :, 0], a, atol=1e-4 * a[1])
    assert sim.max_abs[0, 0] == pytest.approx(max_abs(hs.layout, Q, 0), rel=1e-4)


def test_simulate_cli_writes_design_fields(tmp_path, capsys):
    out = tmp_path / "sim.json"
    png = tmp_path / "sim.png"
    code = main(["simulate", "duffing", "--set", "k3=0", "--omega", "0.8", "--periods", "60",
                 "--steps-per-period", "128", "--x0", "0.2", "--json", str(out), "--plot", str(png)])
    assert code == 0 and png.stat().st_size > 1000
    data = json.loads(out.read_text())
    # linear oscillator m=1, c=0.3, k=1, F=1: X = 1 / sqrt((1 - w^2)^2 + (c w)^2)
    X = 1 / np.sqrt((1 - 0.64) ** 2 + 0.24**2)
    assert data["harmonics"][0][1] == pytest.approx(X, rel=1e-3)
    assert data["motion"] == "period-1" and data["period"] == 1
    assert len(data["poincare"]) == 31 and len(data["poincare"][0]) == 2
    assert "period-1" in capsys.readouterr().out


def test_simulate_cli_batch_and_bad_input(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert main(["simulate", "duffing", "--omega", "0.5:1.5:3", "--periods", "20", "--steps-per-period", "64",
                 "--json", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["omega"] == [0.5, 1.0, 1.5] and len(data["motion"]) == 3
    assert main(["simulate", "duffing", "--omega", "-1", "--periods", "5"]) == 2
    assert main(["simulate", "duffing", "--omega", "1", "--x0", "1,2,3"]) == 2
    assert main(["simulate", "duffing", "--omega", "1", "--steps-per-period", "1"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("qvsym: error:") == 3


def test_verify_cli(tmp_path, capsys):
    out = tmp_path / "v.json"
    png = tmp_path / "v.png"
    code = main(["verify", "duffing", "--harmonics", "5", "--omega", "0.5:2.5", "--points", "2",
                 "--steps-per-period", "256", "--no-refine", "--json", str(out), "--plot", str(png)])
    data = json.loads(out.read_text())
    assert code == 0 and data["passed"] and png.stat().st_size > 1000
    assert len({round(p["omega"], 9) for p in data["points"]}) >= 4
    assert max(p["coefficient_error"] for p in data["points"]) < 1e-3
    assert "points agree within" in capsys.readouterr().out
    assert main(["verify", "duffing", "--omega", "2:1"]) == 2


@pytest.mark.slow  # about a minute: the exciter 2-DOF car at H = 5 and its Newmark runs
def test_verify_flags_ihbm_solutions_newmark_does_not_confirm():
    # quarter-car-2dof-exciter, H = 5: at large amplitude (body amplitude > 0.3 m) the relative
    # velocity is so large that the c2 v^2 damper term (v' = -(c2/m) v^2 blows up for v < 0)
    # dominates and H = 5 does not represent the motion; Newmark started on that IHBM orbit
    # leaves it (or diverges) at any dt, and verify must say so rather than pass it.
    curve = qvsym.frc("quarter-car-2dof-exciter", omega=(3.0, 16.0), harmonics=5)
    v = verify(None, curve=curve, per_branch=3, refine=False)
    small, large = v.hb_max_abs < 0.15, v.hb_max_abs > 0.3
    assert small.sum() >= 2 and large.sum() >= 1
    assert v.passed[small].all() and not v.passed[large].any()
    assert v.notes and not v.passed.all()


def test_period_two_branch_is_confirmed_by_newmark():
    # quarter-vehicle defaults: period doubling near 2.05 w_n on the low branch; the v = 2
    # branch (H = 10 harmonics of w t / 2) found by branch switching is a Newmark attractor
    from qvsym.hb.switching import switch_to_period_doubled

    period_one = qvsym.frc("quarter-vehicle", omega=(8.0, 60.0), harmonics=5, direction=-1)
    pd = min((b for b in period_one.bifurcations if b.kind == "period-doubling"), key=lambda b: b.omega)
    branch = switch_to_period_doubled(period_one, pd, omega=(8.0, 20.0))
    v = verify(None, curve=branch, per_branch=3, refine_steps=(128, 256, 512))
    assert v.curve.subharmonic == 2 and v.passed.all() and np.all(v.errors < 2e-4)
    # the half-frequency harmonic (k = 1 of w t / 2) is what period doubling adds
    assert np.all(v.newmark_harmonics[:, 1] > 0.01)
    np.testing.assert_allclose(v.refinement.order, 2.0, atol=0.05)


def test_a_gap_that_falls_as_dt_squared_is_rerun_with_finer_steps(multi_valued):
    # the peak next to the upper fold (9.92 rad/s) misses 1e-3 at S = 512 only through
    # Newmark's O(dt^2) period error: twice the steps must cut the gap about 4x and pass
    curve = qvsym.frc(multi_valued, omega=(0.5, 25.0), harmonics=7)
    fixed = verify(None, curve=curve, refine=False, max_steps_per_period=512)
    assert np.all(fixed.point_steps == 512) and not fixed.passed.all()
    finer = verify(None, curve=curve, refine=False)
    rerun = np.flatnonzero(finer.point_steps > 512)
    assert finer.passed.all() and rerun.size >= 1
    np.testing.assert_array_equal(rerun, np.flatnonzero(~fixed.passed))
    assert np.all(finer.point_steps[rerun] == 1024)
    ratio = fixed.errors[rerun] / finer.errors[rerun]
    assert np.all((ratio > 3.0) & (ratio < 5.0))        # dt^2: 4 per halving of dt
    assert any("dt^2" in n for n in finer.notes)
    assert [p["steps_per_period"] for p in finer.to_json()["points"]] == finer.point_steps.tolist()


def test_a_truncation_gap_is_not_rerun_away():
    # duffing at H = 1: the IHBM solution itself is off by about 1e-2 near resonance (the
    # neglected third harmonic); more Newmark steps do not close that gap, so the points stay
    # failed at the base step and no rerun is reported
    curve = qvsym.frc("duffing", omega=(1.5, 2.0), harmonics=1)
    v = verify(None, curve=curve, refine=False, per_branch=1, peaks=False, periods=40, transient=20)
    assert (~v.passed).sum() >= 1 and np.all(v.point_steps == 512)
    assert not any("dt^2" in n for n in v.notes)
    with pytest.raises(qvsym.errors.InputError, match="max_steps_per_period"):
        verify(None, curve=curve, refine=False, max_steps_per_period=256)
