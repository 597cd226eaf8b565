"""Road inputs and response quantities: exact transmissibility of a base-excited linear quarter
car, closed-form output harmonics against AFT and Newmark, accelerations against the second
derivative of the response, ISO 2631-1 weightings against the standard's table, ride comfort,
the wheelbase filter of a half car, and the command line."""

import json

import numpy as np
import pytest

import qvsym
from qvsym.cli import main
from qvsym.errors import InputError
from qvsym.vehicle.comfort import WD, WK, ride_comfort, weighted_rms
from qvsym.hb.frc import solve_at
from qvsym.hb.response import Response, linear_response, transmissibility
from qvsym.studies.verify import initial_state

G = 9.81  # the static-load gravity of the presets (qvsym.model.presets.GRAVITY)


def exact_quarter_car(p, omega):
    """Complex amplitudes (zs, zu) per unit road amplitude of the linear base-excited quarter car
    ms zs'' + cs (zs' - zu') + ks (zs - zu) = 0,
    mu zu'' - cs (zs' - zu') - ks (zs - zu) + ct (zu' - y') + kt (zu - y) = 0, y = Re(e^{i w t}):
    (K - w^2 M + i w C) Z = (0, kt + i w ct)."""
    M = np.diag([p["ms"], p["mu"]])
    C = np.array([[p["cs"], -p["cs"]], [-p["cs"], p["cs"] + p["ct"]]])
    K = np.array([[p["ks"], -p["ks"]], [-p["ks"], p["ks"] + p["kt"]]])
    return np.array([np.linalg.solve(K - w**2 * M + 1j * w * C, [0.0, p["kt"] + 1j * w * p["ct"]])
                     for w in omega])


@pytest.fixture(scope="module")
def linear_car():
    model = qvsym.load_model("quarter-car-2dof").with_params(ks2=0.0, ks3=0.0, cs2=0.0)
    return model, qvsym.frc(model, omega=(1.0, 150.0), harmonics=1)


def test_base_excited_linear_quarter_car_matches_its_exact_transmissibility(linear_car):
    model, curve = linear_car
    p = model.params
    Z = exact_quarter_car(p, curve.omega)            # per unit road amplitude
    road = curve.output("y")
    assert road.kind == "input" and np.allclose(road.phasor(), p["Y"], rtol=0, atol=1e-15)
    for name, exact in (("zs", Z[:, 0]), ("zu", Z[:, 1])):
        T = transmissibility(curve.output(name), road)
        assert np.max(np.abs(T - exact) / np.abs(exact)) < 1e-10, name
    # outputs: body acceleration -w^2 zs, tire force (kt + i w ct)(y - zu), travel zs - zu
    Y, w = p["Y"], curve.omega
    for name, exact in (("body_acc", -w**2 * Z[:, 0] * Y), ("travel", (Z[:, 0] - Z[:, 1]) * Y),
                        ("tire_force", (p["kt"] + 1j * w * p["ct"]) * (1 - Z[:, 1]) * Y)):
        got = curve.output(name).phasor()
        assert np.max(np.abs(got - exact) / np.abs(exact)) < 1e-10, name
    # the linearization at rest, one Newton step from Q = 0, is the same exact solution
    Q = linear_response(qvsym.harmonic_system(model, 1), curve.omega)
    assert np.max(np.abs(Q - curve.Q)) < 1e-10 * np.max(np.abs(curve.Q))


def test_dynamic_tire_load_ratio_and_rms_of_the_linear_car(linear_car):
    model, curve = linear_car
    p = model.params
    Z = exact_quarter_car(p, curve.omega)
    rc = ride_comfort(curve)
    tire = np.abs((p["kt"] + 1j * curve.omega * p["ct"]) * (1 - Z[:, 1])) * p["Y"]
    # a sinusoid of amplitude A has RMS A / sqrt(2); static wheel load (ms + mu) g
    np.testing.assert_allclose(rc.tire_load_ratio["tire_load_ratio"], tire / np.sqrt(2) / ((p["ms"] + p["mu"]) * G),
                               rtol=1e-10)
    acc = curve.omega**2 * np.abs(Z[:, 0]) * p["Y"]
    np.testing.assert_allclose(rc.rms["body_acc"], acc / np.sqrt(2), rtol=1e-10)
    f = curve.omega / (2 * np.pi)
    np.testing.assert_allclose(rc.wk, WK(f) * acc / np.sqrt(2), rtol=1e-10)
    # a vertical acceleration gets Wk only: Wd is the horizontal weighting (ISO 2631-1 table 1)
    cols = rc.columns()
    assert set(cols) >= {"omega", "rms_body_acc", "wk_body_acc", "tire_load_ratio", "rms_travel"}
    assert rc.wd is None and "wd_body_acc" not in cols and rc.axis == "z"
    # the column is the Wk table's weighting: at 4 Hz Wk = 0.967 (Wd would be 0.512)
    four = ride_comfort(qvsym.frc(model, omega=(8 * np.pi, 8 * np.pi + 1.0), harmonics=1, stability=False))
    assert four.omega[0] == 8 * np.pi and four.wk[0] / four.rms["body_acc"][0] == pytest.approx(0.967, abs=5e-4)
    sideways = ride_comfort(curve, axis="x")
    np.testing.assert_allclose(sideways.wd, WD(f) * acc / np.sqrt(2), rtol=1e-10)
    assert sideways.wk is None and "wd_body_acc" in sideways.columns() and "wk_body_acc" not in sideways.columns()
    assert rc.success and json.loads(json.dumps(rc.to_json()))["acceleration"] == "body_acc"


# ----------------------------------------------------------------- closed form, AFT, Newmark

@pytest.fixture(scope="module")
def road_point():
    """An IHBM solution of the nonlinear road-driven quarter car (defaults, H = 5) at 20 rad/s."""
    model = qvsym.load_model("quarter-car-2dof")
    system = qvsym.harmonic_system(model, 5)
    omega = 20.0
    Q = solve_at(system, linear_response(system, omega)[:, 0], omega)
    return model, system, omega, Q


def test_output_harmonics_closed_form_equal_aft_on_the_solution(road_point):
    model, system, omega, Q = road_point
    aft = qvsym.harmonic_system(model, 5, method="aft")
    assert type(system.responses()).__name__ == "module" and hasattr(aft.responses(), "samples")
    a, b = system.output_harmonics(Q, omega), aft.output_harmonics(Q, omega)
    assert a.shape == (4, 11) and np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))


def test_acceleration_output_is_the_second_derivative_of_the_response(road_point):
    model, system, omega, Q = road_point
    acc = system.output_harmonics(Q, omega)[model.output_names.index("body_acc")]
    zs = system.layout.blocks(Q)[:, 0]
    k = np.repeat(np.arange(1, 6), 2)
    # d2/dt2 of Qc cos(k w t) + Qs sin(k w t) is -(k w)^2 times it; the EOM-replaced
    # acceleration agrees to the size of the residual (zero at a solution)
    np.testing.assert_allclose(acc[1:], -(k * omega) ** 2 * zs[1:], rtol=0, atol=1e-9 * np.max(np.abs(acc)))
    assert abs(acc[0]) < 1e-9 * np.max(np.abs(acc))


def test_output_harmonics_against_newmark(road_point):
    model, system, omega, Q = road_point
    S, periods = 512, 80
    q0, v0 = initial_state(system.layout, Q[:, None], np.array([omega]))
    sim = qvsym.simulate(model, omega, periods=periods, steps_per_period=S, x0=q0, v0=v0, transient=60,
                         max_harmonic=5, record="all")
    hb = system.output_harmonics(Q, omega)
    p = model.params
    # (1) Simulation.output (post-processing of the run's Fourier coefficients)
    for j, name in enumerate(model.output_names):
        nm = sim.output(name).coefficients[:, 0]
        assert np.max(np.abs(nm - hb[j])) < 2e-4 * np.max(np.abs(hb[j])), name
    # (2) independently of qvsym's output code: the tire force and the body acceleration
    # written out here from the stored history, over the last 20 periods
    t, zs, zu, zud = sim.t[:, 0], sim.q[0, :, 0], sim.q[1, :, 0], sim.qd[1, :, 0]
    keep = slice(60 * S, periods * S)
    y, yd = p["Y"] * np.cos(omega * t), -p["Y"] * omega * np.sin(omega * t)
    tire = p["kt"] * (y - zu) + p["ct"] * (yd - zud)
    dt = t[1] - t[0]
    acc = np.full_like(zs, np.nan)
    acc[1:-1] = (zs[2:] - 2 * zs[1:-1] + zs[:-2]) / dt**2   # central second difference, O(dt^2)

    def dft(x):
        th = omega * t[keep]
        out = [np.mean(x[keep])]
        for k in range(1, 6):
            out += [2 * np.mean(x[keep] * np.cos(k * th)), 2 * np.mean(x[keep] * np.sin(k * th))]
        return np.array(out)

    j = model.output_names.index("tire_force")
    assert np.max(np.abs(dft(tire) - hb[j])) < 2e-4 * np.max(np.abs(hb[j]))
    j = model.output_names.index("body_acc")
    assert np.max(np.abs(dft(acc) - hb[j])) < 2e-4 * np.max(np.abs(hb[j]))


def test_curve_output_along_a_nonlinear_branch():
    curve = qvsym.frc("quarter-car-2dof", omega=(3.0, 12.0), harmonics=3)
    out = curve.output("tire_force")
    assert isinstance(out, Response) and out.kind == "output" and out.unit == "N" and len(out) == len(curve)
    assert out.coefficients.shape == (7, len(curve)) and out.stable is not None
    # RMS from the harmonics equals the RMS of the synthesized period (Parseval)
    t, values = out.time_signal(len(curve) // 2, samples=512)
    assert out.rms()[len(curve) // 2] == pytest.approx(np.sqrt(np.mean(values**2)), rel=1e-12)
    assert out.max_abs()[len(curve) // 2] == pytest.approx(np.max(np.abs(values)), rel=1e-4)
    assert curve.output("zs").kind == "coordinate"
    with pytest.raises(InputError, match="unknown output 'tyre_force'"):
        curve.output("tyre_force")


# ----------------------------------------------------------------- ISO 2631-1 weightings

#: ISO 2631-1:1997, Table 3: principal frequency weightings at the nominal one-third-octave
#: band centre frequencies, factor x 1000 (docs/references.md, section "Ride comfort")
ISO_BANDS = [0.1, 0.125, 0.16, 0.2, 0.25, 0.315, 0.4, 0.5, 0.63, 0.8, 1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3,
             8, 10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80]
ISO_WK = [31.2, 48.6, 79.0, 121, 182, 263, 352, 418, 459, 477, 482, 484, 494, 531, 631, 804, 967, 1039, 1054,
          1036, 988, 902, 768, 636, 513, 405, 314, 246, 186, 132]
ISO_WD = [62.4, 97.3, 158, 243, 365, 530, 713, 853, 944, 992, 1011, 1008, 968, 890, 776, 642, 512, 409, 323,
          253, 212, 161, 125, 100, 80.0, 63.2, 49.4, 38.8, 29.5, 21.1]


@pytest.mark.parametrize("weighting,table", [(WK, ISO_WK), (WD, ISO_WD)])
def test_weightings_match_the_iso_2631_table(weighting, table):
    f = np.array(ISO_BANDS)
    got = 1000 * weighting(f)
    # the table prints 3 significant figures: a unit of its last digit is 1 above 100, 0.1 below
    unit = np.where(np.array(table) >= 100, 1.0, 0.1)
    off = np.abs(got - table) / unit
    if weighting is WD:
        # 10 Hz: the table's 212 is off the formula (201.7) and off its neighbours' 1/f trend
        # (253 at 8 Hz, 161 at 12.5 Hz); taken as a misprint, not tested
        off = off[f != 10]
    # rounding gives at most half a unit; the table itself departs from its own formula by up
    # to 0.70 units (Wk at 16 Hz: 768.70 against 768; at 1.25 Hz 484.55 against 484)
    assert np.max(off) < 0.75


def test_weightings_as_rational_transfer_functions():
    """|W| from the product of the annex A factors equals scipy's evaluation of the same
    filter written as one rational function in s (numerator and denominator polynomials)."""
    from scipy.signal import freqs

    def factors(f1, f2, f3, f4, Q4, f5=None, Q5=None, f6=None, Q6=None):
        w1, w2, w3, w4 = (2 * np.pi * x for x in (f1, f2, f3, f4))
        num, den = np.array([1.0, 0, 0]), np.array([1.0, np.sqrt(2) * w1, w1**2])       # high pass s^2/(...)
        num, den = np.polymul(num, [w2**2]), np.polymul(den, [1.0, np.sqrt(2) * w2, w2**2])
        num, den = np.polymul(num, [w4**2 / w3, w4**2]), np.polymul(den, [1.0, w4 / Q4, w4**2])
        if f5 is not None:
            w5, w6 = 2 * np.pi * f5, 2 * np.pi * f6
            num = np.polymul(num, [1.0, w5 / Q5, w5**2])
            den = np.polymul(den, [1.0, w6 / Q6, w6**2])
        return num, den

    f = np.logspace(-1.5, 2.5, 200)
    for weighting, args in ((WK, (0.4, 100, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91)),
                            (WD, (0.4, 100, 2.0, 2.0, 0.63))):
        _, h = freqs(*factors(*args), worN=2 * np.pi * f)
        np.testing.assert_allclose(weighting(f), np.abs(h), rtol=1e-12)
    assert WK(0.0) == 0 and WD(np.array([0.0]))[0] == 0


def test_weighted_rms_equals_a_time_domain_filter():
    """The weighted RMS from harmonics against the ISO filter run in time (scipy lsim of the
    rational transfer function) on a periodic three-tone acceleration, after its transient."""
    from scipy.signal import lsim

    w1 = 2 * np.pi * 1.7                       # fundamental 1.7 Hz, harmonics 1, 2, 5
    amps = {1: (0.8, -0.3), 2: (0.25, 0.4), 5: (-0.1, 0.05)}
    coef = np.zeros(11)
    for k, (c, s) in amps.items():
        coef[2 * k - 1], coef[2 * k] = c, s
    coef[0] = 0.2                              # a mean, which Wk removes
    r = Response("acc", "output", "m/s^2", np.array([w1]), coef[:, None], 5)
    expected = weighted_rms(r, WK)[0]
    # the same Wk as a state-space filter, integrated over 60 s at 4 kHz
    num = np.polymul([1.0, 0, 0], [(2 * np.pi * 100) ** 2])
    den = np.polymul([1.0, np.sqrt(2) * 2 * np.pi * 0.4, (2 * np.pi * 0.4) ** 2],
                     [1.0, np.sqrt(2) * 2 * np.pi * 100, (2 * np.pi * 100) ** 2])
    w3 = w4 = 2 * np.pi * 12.5
    num, den = np.polymul(num, [w4**2 / w3, w4**2]), np.polymul(den, [1.0, w4 / 0.63, w4**2])
    w5, w6 = 2 * np.pi * 2.37, 2 * np.pi * 3.35
    num, den = np.polymul(num, [1.0, w5 / 0.91, w5**2]), np.polymul(den, [1.0, w6 / 0.91, w6**2])
    t = np.arange(0, 60.0, 1 / 4000)
    a = coef[0] + sum(c * np.cos(k * w1 * t) + s * np.sin(k * w1 * t) for k, (c, s) in amps.items())
    _, out, _ = lsim((num, den), a, t)
    period = int(round(4000 / 1.7 * 17))      # 17 periods of 1/1.7 s = 10 s, whole samples
    assert np.sqrt(np.mean(out[-period:] ** 2)) == pytest.approx(expected, rel=2e-4)
    assert weighted_rms(r, "Wd")[0] < r.rms()[0]
    with pytest.raises(InputError, match="unknown weighting"):
        weighted_rms(r, "Wz")


# ----------------------------------------------------------------- half car: wheelbase filter

def test_wheelbase_delay_cancels_heave_and_pitch_at_the_expected_frequencies():
    """Symmetric linear half car (a = b, equal axles): heave is driven by yf + yr =
    2 Y cos(w L / 2V) cos(w t - w L / 2V), zero at w = (2j + 1) pi V / L; pitch by yf - yr,
    zero at w = 2 j pi V / L (L = a + b the wheelbase, V the speed)."""
    model = qvsym.load_model("half-car-4dof").with_params(a=1.3, b=1.3, ks3=0.0, cs2=0.0)
    p = model.params
    L, V = p["a"] + p["b"], p["V"]
    system = qvsym.harmonic_system(model, 1)
    heave_zeros = np.array([1, 3, 5]) * np.pi * V / L
    pitch_zeros = np.array([2, 4, 6]) * np.pi * V / L
    for zeros, dof, other in ((heave_zeros, "z", "th"), (pitch_zeros, "th", "z")):
        Q = linear_response(system, zeros)
        amp = system.layout.amplitudes(Q, dof)[1]
        scale = np.max(system.layout.amplitudes(linear_response(system, zeros * 1.05), dof)[1])
        assert np.all(amp < 1e-12 * scale), (dof, amp / scale)
        assert np.all(system.layout.amplitudes(Q, other)[1] > 1e-6 * scale)
    # located on a dense grid: the local minima of |z| and |th| sit at those frequencies
    omega = np.linspace(5.0, 150.0, 5801)
    Q = linear_response(system, omega)
    step = omega[1] - omega[0]
    for dof, zeros in (("z", heave_zeros), ("th", pitch_zeros)):
        a = system.layout.amplitudes(Q, dof)[1]
        minima = omega[1:-1][(a[1:-1] < a[:-2]) & (a[1:-1] < a[2:])]
        for w0 in zeros:
            assert np.min(np.abs(minima - w0)) <= step, (dof, w0)
    # the rear input is the front one delayed by L / V
    Y = system.input_harmonics(heave_zeros)
    front, rear = Y[0, 1] - 1j * Y[0, 2], Y[1, 1] - 1j * Y[1, 2]
    np.testing.assert_allclose(rear, front * np.exp(-1j * heave_zeros * L / V), atol=1e-15)


# ----------------------------------------------------------------- nondimensional form, command line

def test_nondimensional_road_car_keeps_dimensional_outputs():
    model = qvsym.load_model("quarter-car-2dof").with_params(ks2=0.0, ks3=0.0, cs2=0.0)
    nd = qvsym.nondimensionalize(model, length=0.01)
    w_ref = nd.params["w_ref"]
    omega = np.array([5.0, 40.0, 80.0])
    a = linear_response(qvsym.harmonic_system(model, 1), omega)
    ndsys = qvsym.harmonic_system(nd, 1)
    b = linear_response(ndsys, omega / w_ref)
    np.testing.assert_allclose(b * 0.01, a, rtol=1e-10, atol=1e-14)
    dim = qvsym.harmonic_system(model, 1).output_harmonics(a, omega)
    np.testing.assert_allclose(ndsys.output_harmonics(b, omega / w_ref), dim, rtol=1e-9,
                               atol=1e-12 * np.max(np.abs(dim)))


def test_frc_output_and_comfort_on_the_command_line(tmp_path, capsys):
    js, png = tmp_path / "frc.json", tmp_path / "tr.png"
    # --no-stability: the claims are about outputs, not stability (which at H = 1 hands most
    # points of this 2-DOF car to monodromy, 0.7 s each)
    argv = ["frc", "quarter-car-2dof", "--set", "ks3=0", "-H", "1", "--no-stability", "--omega", "2:40rad/s",
            "--output", "body_acc", "--output", "zs", "--hz", "--json", str(js), "--plot", str(png)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "output body_acc: max RMS" in out and png.stat().st_size > 5000
    data = json.loads(js.read_text())
    acc = data["outputs"]["body_acc"]
    assert acc["unit"] == "m/s^2" and acc["reference"] == "y" and len(acc["transmissibility"]) == len(data["omega"])
    # a body acceleration over a road displacement: |T| = w^2 |zs / y|
    T = np.array(acc["transmissibility"]) @ [1, 1j]
    Tz = np.array(data["outputs"]["zs"]["transmissibility"]) @ [1, 1j]
    np.testing.assert_allclose(np.abs(T), np.array(data["omega"]) ** 2 * np.abs(Tz), rtol=1e-6)
    js2, png2 = tmp_path / "c.json", tmp_path / "c.png"
    # H = 3: at H = 1 the Hill check of this 2-DOF car hands most points to monodromy (0.7 s each);
    # comfort needs the stability (it reports the largest values on the stable parts)
    assert main(["frc", "quarter-car-2dof", "-H", "3", "--omega", "2:20", "--comfort", "--json", str(js2),
                 "--plot", str(png2)]) == 0
    assert "wk_body_acc" in capsys.readouterr().out and png2.stat().st_size > 5000
    comfort = json.loads(js2.read_text())["comfort"]
    assert len(comfort["wk_body_acc"]) == len(comfort["omega"]) and comfort["units"]["tire_force"] == "N"


@pytest.mark.parametrize("argv,message", [
    (["frc", "quarter-car-2dof", "--omega", "2:40", "--output", "tyre"], "--output tyre: unknown output"),
    (["frc", "quarter-vehicle", "--omega", "2:40", "--comfort"], "--comfort needs an output named body_acc"),
    (["frc", "quarter-car-2dof", "--omega", "2:40", "--comfort", "--output", "zs", "--plot", "x.png"],
     "--plot draws one figure"),
])
def test_frc_response_options_refuse_bad_input_in_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_outputs_and_comfort_of_a_preset_never_import_sympy():
    """Outputs come from the committed generated modules (closed form and time domain)."""
    import subprocess
    import sys
    from pathlib import Path

    code = ("import sys, qvsym\n"
            "from qvsym.vehicle.comfort import ride_comfort\n"
            "from qvsym.hb.response import linear_response\n"
            "hs = qvsym.harmonic_system('quarter-car-2dof', 3)\n"
            "hs.output_harmonics(linear_response(hs, [5.0, 9.0]), [5.0, 9.0])\n"
            "sim = qvsym.simulate('quarter-car-2dof', [5.0, 9.0], periods=20, steps_per_period=64, backend='numpy',\n"
            "                     record='steady')\n"
            "ride_comfort(sim); sim.output('tire_force').rms()\n"
            "print(sorted(m for m in sys.modules if m == 'sympy' or m.startswith('sympy.')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=Path(__file__).resolve().parent)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
