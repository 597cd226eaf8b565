"""Continuation (qvsym.hb.frc, qvsym.hb.continuation, qvsym.hb.curve) against exact and published values."""

import numpy as np
import pytest

import qvsym
from qvsym.errors import ConvergenceError, InputError
from qvsym.results import COMPLETE, FAILED, STOPPED


def test_linear_oscillator_is_the_exact_frf():
    model = qvsym.load_model("duffing").with_params(k3=0.0, c=0.1)
    curve = qvsym.frc(model, omega=(0.2, 3.0), harmonics=3)
    m, c, k, F = 1.0, 0.1, 1.0, 1.0
    w = curve.omega
    exact = F / np.sqrt((k - m * w**2) ** 2 + (c * w) ** 2)
    amps = curve.amplitudes().T   # (H + 1, points)
    assert curve.status == COMPLETE and curve.success and w[0] == 0.2 and w[-1] == 3.0
    assert np.max(np.abs(amps[1] - exact) / exact) < 1e-10
    assert np.max(np.abs(amps[[0, 2, 3]])) < 1e-12
    assert np.all(curve.stable)
    # no fold on a linear curve; the peak sits at sqrt(k/m - c^2/(2 m^2))
    assert not curve.bifurcations
    assert curve.peak().omega == pytest.approx(np.sqrt(1 - 0.1**2 / 2), abs=1e-9)


def test_duffing_single_harmonic_relation_and_analytic_folds():
    from scipy.optimize import fsolve

    curve = qvsym.frc("duffing", omega=(0.05, 2.5), harmonics=1)
    m, c, k, k3, F = 1.0, 0.3, 1.0, 1.0, 1.0
    A, w = curve.amplitudes()[:, 1], curve.omega

    def G(A, w):
        return ((k - m * w**2 + 0.75 * k3 * A**2) ** 2 + (c * w) ** 2) * A**2 - F**2

    assert np.max(np.abs(G(A, w))) < 1e-10
    folds = [b for b in curve.bifurcations if b.kind == "fold"]
    assert len(folds) == 2
    for b in folds:
        a1 = curve.layout.amplitudes(b.Q)[1]

        def eqs(x):  # G = 0 and dG/dA = 0: the analytic jump points
            a, ww = x
            u = k - m * ww**2 + 0.75 * k3 * a**2
            return [G(a, ww), 3 * k3 * u * a**3 + 2 * a * (u**2 + (c * ww) ** 2)]

        a_exact, w_exact = fsolve(eqs, [a1, b.omega], xtol=1e-14)
        assert b.omega == pytest.approx(w_exact, abs=1e-8)
        assert a1 == pytest.approx(a_exact, abs=1e-7)


def test_pyharm_tutorial_case_h7():
    # docs/references.md: pyHarm Tuto_001, H = 7, w 0.01 .. 2.5
    curve = qvsym.frc("duffing", omega=(0.01, 2.5), harmonics=7)
    peak = curve.peak(1)
    assert peak.amplitude == pytest.approx(1.781521, abs=1e-5)
    assert peak.omega == pytest.approx(1.848864, abs=1e-5)
    assert peak.max_abs == pytest.approx(1.839805, abs=1e-5)
    assert curve.layout.amplitudes(peak.Q)[3] == pytest.approx(0.056590, abs=1e-5)
    folds = sorted(b.omega for b in curve.bifurcations if b.kind == "fold")
    assert folds == pytest.approx([1.616438, 1.862976], abs=1e-5)
    # between the folds the middle branch is unstable, outside stable
    i0, i1 = sorted(b.index for b in curve.bifurcations if b.kind == "fold")
    assert np.all(curve.stable[i0 + 1:i1 + 1] == False)  # noqa: E712
    assert curve.stable[0] and curve.stable[-1]


def test_pyharm_tutorial_case_h1():
    curve = qvsym.frc("duffing", omega=(0.01, 2.5), harmonics=1)
    peak = curve.peak(1)
    assert peak.amplitude == pytest.approx(1.803361, abs=1e-5)
    assert peak.omega == pytest.approx(1.842304, abs=1e-5)


def test_harmonicbalance_readme_case():
    # docs/references.md: m = 1, c = 0.2, k = 1, k3 = 2, F = 3, H = 5, w 1 .. 5 (a strongly
    # nonlinear start: Newton from the linear solution fails, the forcing homotopy is used)
    model = qvsym.load_model("duffing").with_params(c=0.2, k3=2.0, F=3.0)
    curve = qvsym.frc(model, omega=(1.0, 5.0), harmonics=5)
    peak = curve.peak(1)
    assert peak.amplitude == pytest.approx(3.386568, abs=1e-5)
    assert peak.omega == pytest.approx(4.356930, abs=1e-5)
    folds = sorted(b.omega for b in curve.bifurcations if b.kind == "fold")
    assert folds == pytest.approx([2.340942, 4.359108], abs=1e-5)


def test_quarter_vehicle_hardening_and_super_harmonics():
    # me = 1.5 kg m: with the default 5.5 the response rides up the backbone past 60 rad/s
    # (c2 x'^2 dissipates nothing over a period), so no jump exists in range.
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    curve = qvsym.frc(model, omega=(0.2, 30.0), harmonics=5)
    wn = np.sqrt(17.9e3 / 365.0)
    folds = sorted(b.omega for b in curve.bifurcations if b.kind == "fold")
    assert len(folds) == 2 and wn < folds[0] < folds[1]  # hardening: the jumps lie above w_n
    assert folds == pytest.approx([8.0880, 9.9267], abs=2e-4)
    primary = curve.peak(1)
    assert folds[0] < primary.omega < folds[1]
    # super-harmonic resonances: harmonic 2 peaks near w_n / 2, harmonic 3 near w_n / 3
    p2 = [p.omega for p in curve.peaks if p.harmonic == 2 and p.omega < 0.6 * wn]
    p3 = [p.omega for p in curve.peaks if p.harmonic == 3 and p.omega < 0.4 * wn]
    assert len(p2) == 1 and abs(p2[0] - wn / 2) < 0.1 * wn / 2
    assert len(p3) == 1 and abs(p3[0] - wn / 3) < 0.1 * wn / 3


def test_closed_form_and_aft_trace_the_same_curve():
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    a = qvsym.frc(model, omega=(6.0, 12.0), harmonics=3)
    b = qvsym.frc(model, omega=(6.0, 12.0), harmonics=3, method="aft")
    fa = sorted(x.omega for x in a.bifurcations if x.kind == "fold")
    fb = sorted(x.omega for x in b.bifurcations if x.kind == "fold")
    assert len(fa) == 2 and fa == pytest.approx(fb, abs=1e-9)


def test_parameter_continuation_matches_frequency_curve():
    model = qvsym.load_model("duffing")
    frc = qvsym.frc(model, omega=(0.5, 1.2), harmonics=3)
    w = 1.2
    path = qvsym.hb.frc.continue_parameter(model, "F", (0.2, 1.0), w, harmonics=3)
    assert path.parameter == "F" and path.values[0] == 0.2 and path.values[-1] == 1.0
    assert np.all(path.omega == w)
    # at F = 1 the end point is the frequency curve's end point at w = 1.2
    assert np.max(np.abs(path.Q[:, -1] - frc.Q[:, -1])) < 1e-9
    # and its start point is the end point of the frequency curve with F = 0.2
    low = qvsym.frc(model.with_params(F=0.2), omega=(0.5, 1.2), harmonics=3)
    assert np.max(np.abs(path.Q[:, 0] - low.Q[:, -1])) < 1e-9


def test_save_load_and_json(tmp_path):
    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3)
    for name in ("c.npz", "c.json"):
        path = curve.save(tmp_path / name)
        back = qvsym.Curve.load(path)
        assert np.array_equal(back.Q, curve.Q) and np.array_equal(back.stable, curve.stable)
        assert np.allclose(back.multipliers, curve.multipliers, rtol=0, atol=1e-15)
        assert [b.omega for b in back.bifurcations] == [b.omega for b in curve.bifurcations]
        assert back.model == curve.model and back.peak().omega == curve.peak().omega
    data = curve.to_json()
    assert len(data["omega"]) == len(curve) and len(data["harmonics"][0]) == 4
    assert {b["type"] for b in data["bifurcations"]} == {"fold"}
    assert np.shape(data["multipliers"]) == (len(curve), 2, 2)
    assert data["max_abs"][0] == pytest.approx(curve.max_abs()[0])


def test_plot_marks_bifurcations(tmp_path):
    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3)
    ax = curve.plot()
    styles = {line.get_linestyle() for line in ax.get_lines()}
    assert "-" in styles and "--" in styles
    assert "ω" in ax.get_xlabel() and "rad/s" in ax.get_xlabel()
    ax.figure.savefig(tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000


@pytest.mark.parametrize("rng_", [(2.0, 1.0), (1.0, 1.0), (-1.0, 2.0), (0.0, 2.0)])
def test_bad_ranges(rng_):
    with pytest.raises(InputError):
        qvsym.frc("duffing", omega=rng_, harmonics=3)


def test_bad_harmonics_and_unforced_model():
    with pytest.raises(InputError):
        qvsym.frc("duffing", omega=(0.5, 2.0), harmonics=0)
    with pytest.raises(InputError, match="no forcing"):
        qvsym.frc(qvsym.load_model("duffing").with_params(F=0.0), omega=(0.5, 2.0), harmonics=3)


def test_failure_keeps_the_partial_curve(tmp_path, monkeypatch):
    # max_points stops cleanly; a Newton failure raises with the computed part kept
    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, max_points=10)
    assert len(curve) == 10 and curve.status == STOPPED and curve.message.startswith("stopped")
    import qvsym.hb.continuation as cont
    import qvsym.hb.trace as trace

    real, calls = trace.correct, []

    def failing(*args, **kw):  # the corrector stops converging after 30 steps
        calls.append(1)
        return real(*args, **kw) if len(calls) <= 30 else None

    monkeypatch.setattr(trace, "correct", failing)
    monkeypatch.setattr(cont, "compiled_lane", lambda problem, engine: None)  # the Python loop calls correct
    with pytest.raises(ConvergenceError) as info:
        qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, checkpoint=str(tmp_path / "p.npz"))
    partial = info.value.partial
    assert partial is not None and 20 <= len(partial) <= 31   # the start and at most 30 steps
    assert "did not converge" in str(info.value) and f"{partial.omega[-1]:.6g}" in str(info.value)
    saved = qvsym.Curve.load(tmp_path / "p.npz")
    assert saved.message == str(info.value) and saved.status == FAILED and not saved.success


def test_cli_frc_writes_design_fields(tmp_path, capsys):
    import json

    from qvsym.cli import main

    out, png = tmp_path / "f.json", tmp_path / "f.png"
    assert main(["frc", "duffing", "--harmonics", "7", "--omega", "0.01:2.5", "--json", str(out),
                 "--plot", str(png), "--quiet"]) == 0
    data = json.loads(out.read_text())
    folds = sorted(b["omega"] for b in data["bifurcations"] if b["type"] == "fold")
    assert folds == pytest.approx([1.616438, 1.862976], abs=1e-5)
    assert np.shape(data["harmonics"]) == (len(data["omega"]), 8)
    assert len(data["max_abs"]) == len(data["stable"]) == len(data["multipliers"]) == len(data["omega"])
    assert data["status"] == COMPLETE and data["message"] == "complete" and png.stat().st_size > 1000
    for argv in (["--omega", "2:1"], ["--omega", "0:1"], ["--omega", "1:1"], ["--omega", "1:2", "-H", "0"],
                 ["--omega", "1:2", "--set", "F=0"]):
        assert main(["frc", "duffing"] + argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "no forcing" in err


def test_cli_frc_failure_saves_partial(tmp_path, monkeypatch, capsys):
    import json

    import qvsym.hb.continuation as cont
    import qvsym.hb.trace as trace
    from qvsym.cli import main

    real, calls = trace.correct, []

    def failing(*args, **kw):
        calls.append(1)
        return real(*args, **kw) if len(calls) <= 30 else None

    monkeypatch.setattr(trace, "correct", failing)
    monkeypatch.setattr(cont, "compiled_lane", lambda problem, engine: None)  # the Python loop calls correct
    out = tmp_path / "p.json"
    assert main(["frc", "duffing", "-H", "3", "--omega", "0.5:2.5", "--json", str(out), "--quiet"]) == 1
    data = json.loads(out.read_text())
    assert "did not converge" in data["message"] and data["success"] is False and len(data["omega"]) >= 20
    assert "partial results saved" in capsys.readouterr().err


@pytest.mark.parametrize("w0, eps, A, T_ref", [(1, 1, 1, 4.7680220291), (1, 1, 2, 3.1797233168),
                                                (1, 0.1, 1, 6.0606567370), (2, 3, 0.5, 2.9424972133)])
def test_undamped_duffing_period_converges_to_elliptic(w0, eps, A, T_ref):
    from scipy.special import ellipk

    from qvsym.hb.frc import free_periodic

    W = np.sqrt(w0**2 + eps * A**2)
    T_exact = 4 * ellipk(eps * A**2 / (2 * W**2)) / W
    assert T_exact == pytest.approx(T_ref, abs=1e-10)
    model = qvsym.load_model("duffing").with_params(c=0.0, F=0.0, k=w0**2, k3=eps)
    errors = []
    for H in (1, 3, 5, 7):
        w, Q = free_periodic(model, A, np.sqrt(w0**2 + 0.75 * eps * A**2), H)
        errors.append(abs(2 * np.pi / w - T_exact))
        assert np.max(np.abs(Q[[2 * k - 1 for k in range(2, H + 1, 2)]]), initial=0) < 1e-12  # no even harmonics
    if (w0, eps, A) == (1, 1, 1):
        assert 2 * np.pi / free_periodic(model, A, 1.3, 1)[0] == pytest.approx(4.7496416469, abs=1e-10)
    # geometric decrease: every two more harmonics gain at least a factor 10
    assert all(b < a / 10 for a, b in zip(errors, errors[1:])), errors
    assert errors[-1] < 3e-6 * T_exact


def test_parameter_continuation_in_the_exciter_amplitude():
    # amplitude versus me at w = 9 rad/s from the small linear response: it stays on the
    # low branch, which at me = 1.5 is the end of the frequency curve traced down from 30
    model = qvsym.load_model("quarter-vehicle")
    path = qvsym.hb.frc.continue_parameter(model, "me", (0.5, 1.5), 9.0, harmonics=3)
    assert path.values[-1] == 1.5 and path.status == COMPLETE and path.success and np.all(path.omega == 9.0)
    low = qvsym.frc(model.with_params(me=1.5), omega=(9.0, 30.0), harmonics=3, direction=-1)
    assert low.omega[-1] == 9.0
    assert np.max(np.abs(path.Q[:, -1] - low.Q[:, -1])) < 1e-9 * np.max(np.abs(low.Q[:, -1]))
    # the linear part of the response is proportional to me (force me w^2)
    a = path.amplitudes()[:, 1]
    assert a[-1] / a[0] == pytest.approx(3.0, rel=0.05)
    with pytest.raises(InputError, match="unknown parameter"):
        qvsym.hb.frc.continue_parameter(model, "zz", (0.5, 1.5), 9.0)


def test_super_harmonic_peaks_need_harmonics():
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    wn = np.sqrt(17.9e3 / 365.0)
    low = qvsym.frc(model, omega=(0.2, 0.8 * wn), harmonics=1)
    assert not low.peaks  # one harmonic: a monotone curve below the resonance
    assert np.all(np.diff(low.max_abs()) > 0)
    high = qvsym.frc(model, omega=(0.2, 0.8 * wn), harmonics=5)
    assert {p.harmonic for p in high.peaks} >= {2, 3}


def test_hostile_options():
    for kw in ({"dof": 3}, {"dof": "y"}, {"max_points": 1}, {"max_points": 2.5}, {"harmonics": 2.5},
               {"omega": (float("nan"), 2.0)}, {"omega": (1.0,)}, {"start": np.zeros(5)},
               {"method": "spectral"}):
        args = {"omega": (0.5, 2.0), "harmonics": 3} | kw
        with pytest.raises(InputError):
            qvsym.frc("duffing", **args)
    with pytest.raises(InputError, match="no forcing"):
        qvsym.hb.frc.continue_parameter(qvsym.load_model("duffing").with_params(F=0.0), "c",
                                              (0.1, 0.5), 1.0, harmonics=3)
