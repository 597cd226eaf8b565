"""The car on a road: qvsym.road_spectral (exact linear statistics) and qvsym.road_response
(the compiled Newmark kernel driven by profile splines).

References: the Lyapunov covariance of the car and the road's shaping filter (scipy
solve_continuous_lyapunov) for the spectral integral; that spectral integral for the
time-domain RMS; a hand-written quarter car integrated by scipy's DOP853 for a single hump;
the same half car on hand-delayed tracks for the wheelbase delay.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.stats import norm

from qvsym.errors import InputError, ModelError
from qvsym.model.presets import quarter_car_2dof
from qvsym.road.iso8608 import RoadPSD
from qvsym.road.obstacles import obstacle_shape
from qvsym.road.profile import RoadProfile
from qvsym.vehicle.road_response import road_response
from qvsym.vehicle.road_spectral import road_spectral

LINEAR = {"ks2": 0.0, "ks3": 0.0, "cs2": 0.0}
OUTPUTS = ("travel", "tire_force", "tire_load_ratio", "body_acc")


def test_spectral_integral_equals_lyapunov_covariance():
    # a rational road PSD (white noise through two first-order filters) makes the car plus
    # filter a finite linear system; its stationary covariance is a second exact route
    psd = RoadPSD.filtered("C", cut_on=0.01, cut_off=3.0)
    for speed in (10.0, 30.0):
        a = road_spectral("quarter-car-2dof", speed=speed, psd=psd, params=LINEAR)
        b = road_spectral("quarter-car-2dof", speed=speed, psd=psd, params=LINEAR, method="lyapunov")
        for name in OUTPUTS:
            assert a.std(name) == pytest.approx(b.std(name), rel=1e-6), name
            assert math.isfinite(a.std(name)) and a.std(name) > 0


def test_lyapunov_reports_white_noise_reaching_an_output():
    # one filter pole: the road velocity is white, and the tyre force holds ct y'
    psd = RoadPSD.filtered("C", cut_on=0.01)
    b = road_spectral("quarter-car-2dof", speed=20.0, psd=psd, params=LINEAR, method="lyapunov")
    assert math.isinf(b.std("tire_force")) and "infinite variance of tire_force" in b.message
    assert math.isfinite(b.std("travel"))


def test_time_domain_rms_matches_the_spectral_answer():
    spec = road_spectral("quarter-car-2dof", "C", 20.0, params=LINEAR)
    res = road_response("quarter-car-2dof", "C", 20.0, 120.0, seed=1, params=LINEAR)
    assert res.status == 0 and res.backend == "numba"
    # the window is one period of the synthesised road, so only the Newmark period error
    # (pi f dt)^2 / 3 < 0.8 % at the top frequency separates the two; the issue asks 3 %
    for name in OUTPUTS:
        assert res.rms(name) == pytest.approx(spec.rms(name), rel=1e-2), name
    assert res.weighted_rms("body_acc") == pytest.approx(spec.weighted_rms("body_acc"), rel=1e-2)
    c = res.comfort("body_acc")
    assert c.aw == pytest.approx(spec.weighted_rms("body_acc"), rel=3e-2)   # filter start-up included
    f, S = res.psd("travel")
    band = (f > 0.5) & (f < 20)
    exact = spec.psd_of("travel", f[band])
    # Welch's estimate of one record scatters; its band integral does not
    assert np.trapezoid(S[band], f[band]) == pytest.approx(np.trapezoid(exact, f[band]), rel=0.1)


def _quarter_car_rhs(p, V, height, length, at):
    ms, mu, ks, ks2, ks3, cs, cs2, kt, ct = (p[k] for k in ("ms", "mu", "ks", "ks2", "ks3", "cs", "cs2", "kt", "ct"))

    def road(t):
        z, dz = obstacle_shape(V * t - (at + length / 2), height, length, "raised-cosine")
        return float(z), float(V * dz)

    def rhs(t, x):
        zs, zu, vs, vu = x
        y, yd = road(t)
        s, sd = zs - zu, vs - vu
        fs = cs * sd + cs2 * sd ** 2 + ks * s + ks2 * s ** 2 + ks3 * s ** 3
        return [vs, vu, -fs / ms, (fs - ct * (vu - yd) - kt * (zu - y)) / mu]

    return rhs


@pytest.mark.parametrize("params", [LINEAR, {}], ids=["linear", "nonlinear"])
def test_single_hump_against_dop853(params):
    h, l, at, V = 0.05, 2.0, 3.0, 5.0
    hump = RoadProfile.hump(h, l, at=at, total=30.0, shape="raised-cosine")
    p = dict(quarter_car_2dof().parameters) | params
    errors = []
    for dt in (2e-3, 1e-3):
        res = road_response("quarter-car-2dof", hump, V, 4.0, dt=dt, params=params)
        t = res.t
        ref = solve_ivp(_quarter_car_rhs(p, V, h, l, at), (0.0, t[-1]), [0, 0, 0, 0], method="DOP853",
                        t_eval=t, rtol=1e-11, atol=1e-13, max_step=0.01)
        travel = ref.y[0] - ref.y[1]
        errors.append(np.max(np.abs(res.signal("travel")[:, 0] - travel)) / np.max(np.abs(travel)))
    # Newmark is second order: halving the step divides the error by about 4
    assert errors[1] < 2e-3
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_wheelbase_delay_equals_hand_delayed_tracks():
    a, b, V = 1.2, 1.4, 10.0
    L = a + b
    hump = RoadProfile.hump(0.04, 1.5, at=10.0, total=40.0, shape="raised-cosine")
    auto = road_response("half-car-4dof", hump, V, 2.5)
    assert [w.offset for w in auto.wheels] == pytest.approx([0.0, L], abs=1e-9)
    # the same car with both wheels at the front axle, the front track moved L ahead: the
    # delay is now in the road, written by hand
    front = RoadProfile.hump(0.04, 1.5, at=10.0 - L, total=40.0, shape="raised-cosine")
    hand = road_response("half-car-4dof", {"left": front, "right": hump}, V, 2.5,
                         wheels={"yf": ("left", 0.0), "yr": ("right", 0.0)})
    assert np.max(np.abs(hand.signal("yf") - auto.signal("yf"))) < 1e-9
    for name in ("body_acc", "pitch_acc", "travel_f", "travel_r"):
        x, y = auto.signal(name), hand.signal(name)
        assert np.max(np.abs(x - y)) <= 1e-6 * np.max(np.abs(x)), name


def test_random_road_rear_input_is_the_front_one_delayed():
    # a step dividing both the window and the wheelbase time (a + b) / V = 0.13 s
    res = road_response("half-car-4dof", "C", 20.0, 5.2, seed=4, dt=0.13 / 400)
    assert res.dt == pytest.approx(0.13 / 400, rel=1e-12)
    yf, yr = res.signal("yf")[:, 0], res.signal("yr")[:, 0]
    np.testing.assert_allclose(yr[400:], yf[:-400], rtol=0, atol=1e-10)
    assert np.max(np.abs(yr - yf)) > 1e-3          # the two wheels do see different road


def test_batch_of_seeds_and_speeds_equals_single_runs():
    many = road_response("quarter-car-2dof", "D", [15.0, 25.0], 20.0, seed=[0, 1])
    assert many.batch == 4 and list(many.speed) == [15.0, 15.0, 25.0, 25.0]
    one = road_response("quarter-car-2dof", "D", 25.0, 20.0, seed=1, dt=many.dt)
    assert one.rms("body_acc") == pytest.approx(many.rms("body_acc")[3], rel=1e-12)


def test_numpy_engine_equals_the_compiled_kernel():
    # the same scheme written twice: the numba kernel (no Python per step) and a numpy loop
    fast = road_response("half-car-4dof", "D", 20.0, 2.0, seed=3)
    slow = road_response("half-car-4dof", "D", 20.0, 2.0, seed=3, backend="numpy", dt=fast.dt)
    assert (fast.backend, slow.backend) == ("numba", "numpy")
    for name in ("body_acc", "pitch_acc", "travel_r"):
        x = fast.signal(name)
        np.testing.assert_allclose(slow.signal(name), x, rtol=0, atol=1e-8 * np.max(np.abs(x)))


def test_road_holding_counts_lift_off():
    res = road_response("quarter-car-2dof", "D", 25.0, 30.0, seed=0)
    assert res.status == 0
    rh = res.road_holding(rattle_space=0.05)
    ratio = res.record("tire_load_ratio")[:, 0]
    assert 0 < rh.lift_off["tire_load_ratio"] == pytest.approx(np.mean(ratio < -1.0))
    assert rh.tire_load["tire_load_ratio"] == pytest.approx(res.rms("tire_load_ratio"))
    assert 0 <= rh.rattle["travel"] <= 1
    # the Gaussian estimate of the fraction beyond the rattle space from the same record's sigma
    sd = np.std(res.record("travel")[:, 0])
    assert rh.rattle_gaussian["travel"] == pytest.approx(2 * norm.sf(0.05 / sd), rel=1e-12)
    counts, edges = res.histogram("travel", bins=40)
    assert np.sum(counts * np.diff(edges)) == pytest.approx(1.0, rel=1e-12)
    lo, hi = res.extremes("travel")
    assert edges[0] == lo and edges[-1] == hi
    row = next(r for r in res.table() if r["output"] == "travel")
    assert row["rms"] == res.rms("travel") and row["unit"] == "m"


def test_divergence_is_reported_not_hidden():
    # the nonlinear quarter car leaves the road for good on class E at 30 m/s (its quadratic
    # damper term cs2 s'^2 is not odd in s'); the run says where, and statistics are NaN
    res = road_response("quarter-car-2dof", "E", 30.0, 30.0, seed=0)
    assert res.status == -1 and "diverged at t =" in res.message
    assert math.isnan(res.rms("body_acc"))
    with pytest.raises(InputError, match="diverged"):
        res.comfort("body_acc")


@pytest.mark.parametrize("call, error, words", [
    (lambda: road_response("quarter-car-2dof", "C", 0.0, 10.0), InputError, "speed must be a positive number"),
    (lambda: road_response("quarter-car-2dof", "Q", 20.0, 10.0), InputError, "unknown road class"),
    (lambda: road_response("duffing", "C", 20.0, 10.0), ModelError, "has no road inputs"),
    (lambda: road_response("quarter-car-2dof", "C", 20.0, 10.0, dt=0.01), InputError, "cannot resolve the road band"),
    (lambda: road_response("quarter-car-2dof", RoadProfile.flat(10.0), 20.0, 10.0), InputError, "too short"),
    (lambda: road_response("quarter-car-2dof", "C", 20.0, -1.0), InputError, "duration must be a positive"),
    (lambda: road_spectral("quarter-car-2dof", "C", 20.0, method="lyapunov"), InputError, "rational road PSD"),
])
def test_bad_road_input_gets_one_clear_line(call, error, words):
    with pytest.raises(error, match=words) as info:
        call()
    assert "\n" not in str(info.value)


def test_road_figures_have_labelled_axes():
    import matplotlib.pyplot as plt

    res = road_response("quarter-car-2dof", "C", 20.0, 20.0, seed=0, params=LINEAR)
    spec = road_spectral("quarter-car-2dof", "C", 20.0, params=LINEAR)
    fig = res.plot()
    assert [ax.get_ylabel() for ax in fig.axes] == ["y (m)", "travel (m)", "tire_force (N)", "tire_load_ratio (1)"]
    ax = res.plot_psd("body_acc", spec)
    assert ax.get_xlabel() == "frequency (Hz)" and ax.get_lines()[1].get_linestyle() == "--"
    ax = RoadProfile.iso8608("C", 200.0).plot(span=(0, 50))
    assert ax.get_ylabel() == "elevation z (mm)"
    plt.close("all")


def test_road_grid_is_resumable_and_equals_single_runs(tmp_path):
    from qvsym import road_grid

    kw = dict(classes="BC", seeds=(0, 1), duration=10.0, backend="serial", store=tmp_path / "grid")
    first = road_grid("quarter-car-2dof", [15.0, 25.0], **kw)
    assert first.status == 0 and first.fields["aw"].shape == (2, 2, 2) and len(first.computed) == 4
    again = road_grid("quarter-car-2dof", [15.0, 25.0], **kw)
    assert again.computed == () and len(again.reused) == 4
    np.testing.assert_array_equal(again.fields["aw"], first.fields["aw"])
    one = road_response("quarter-car-2dof", "C", 25.0, 10.0, seed=1)
    assert first.fields["rms_travel"][1, 1, 1] == pytest.approx(one.rms("travel"), rel=1e-12)
    assert first.fields["aw"][1, 1, 1] == pytest.approx(one.comfort("body_acc").aw, rel=1e-12)
    # a rougher class, the same phases: every response grows by 2 (Gd four times larger)
    np.testing.assert_array_less(first.fields["aw"][:, 0], first.fields["aw"][:, 1])


def _periodic_train(h, l, L, shape, n=4000):
    s = np.arange(n) * (L / n)
    z, dz = obstacle_shape((s + L / 2) % L - L / 2, h, l, shape)
    return RoadProfile(L / n, z, dz, periodic=True, band=(1 / L, 4 / l), name="hump train")


def test_hump_train_by_ihbm_equals_the_time_domain_on_the_true_train():
    # the nonlinear quarter car over raised-cosine humps 5 cm x 2 m every 8 m at 5 m/s: IHBM of
    # the Fourier-series input (K = H = 10, AFT) against Newmark on the sampled train itself
    import qvsym
    from qvsym.vehicle.hump_train import hump_train_model, omega_of

    h, l, L, V = 0.05, 2.0, 8.0, 5.0
    train = hump_train_model("quarter-car-2dof", h, l, L, harmonics=10, shape="raised-cosine")
    w0 = omega_of(V, L)
    curve = qvsym.frc(train, omega=(0.97 * w0, w0), harmonics=10, method="aft", stability=False)
    assert curve.omega[-1] == pytest.approx(w0, rel=1e-12)
    res = road_response("quarter-car-2dof", _periodic_train(h, l, L, "raised-cosine"), V, 20 * L / V, settle=30.0)
    # the truncation at 10 harmonics (of the input, a_k ~ 1/k^3, and of the response) and
    # Newmark's period error
    for name, rel in (("travel", 1e-3), ("tire_force", 1e-3), ("body_acc", 1e-3)):
        assert curve.output(name).rms()[-1] == pytest.approx(res.rms(name), rel=rel), name


def test_hump_train_inputs_carry_the_wheelbase_phase():
    from qvsym.codegen.loader import time_domain
    from qvsym.vehicle.hump_train import hump_train_model, omega_of

    h, l, L, V = 0.06, 3.0, 11.0, 12.0
    train = hump_train_model("half-car-4dof", h, l, L, harmonics=16, shape="raised-cosine")
    tm = time_domain(train)
    w = omega_of(V, L)
    t = np.linspace(0.0, 2 * L / V, 301)
    y = np.asarray(tm.input_values(t, w, np.array(train.parameter_vector())[:, None] * np.ones(t.size)))
    # 16 harmonics of a raised cosine (its curvature jumps at the ends) miss by up to 3e-3 of the
    # height next to the ends
    for i, d in enumerate((0.0, 1.2 + 1.4)):
        x = (V * t - d + L / 2) % L - L / 2
        exact, _ = obstacle_shape(x, h, l, "raised-cosine")
        np.testing.assert_allclose(y[i], exact, rtol=0, atol=5e-3 * h)
    assert np.max(np.abs(y[0] - y[1])) > 0.5 * h      # the rear wheel is not at the front one


@pytest.mark.slow
def test_road_grid_on_a_dask_cluster_equals_the_serial_grid():
    distributed = pytest.importorskip("distributed")
    from qvsym import road_grid

    kw = dict(classes="C", seeds=(0, 1), duration=5.0)
    serial = road_grid("quarter-car-2dof", [15.0, 25.0], backend="serial", **kw)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                                  silence_logs=40) as cluster:
        remote = road_grid("quarter-car-2dof", [15.0, 25.0], scheduler=cluster.scheduler_address, **kw)
    for k in serial.fields:
        np.testing.assert_array_equal(serial.fields[k], remote.fields[k], err_msg=k)


@pytest.mark.slow   # generating the 7-DOF modules takes about 20 s
def test_full_car_on_identical_tracks_moves_as_the_half_car():
    # mb and Iy twice the half car's, identical tracks: no roll, heave and pitch of the half car
    from qvsym.vehicle.full_car import full_car_7dof

    hump = RoadProfile.hump(0.04, 1.5, at=10.0, total=40.0, shape="raised-cosine")
    full = road_response(full_car_7dof(), hump, 10.0, 2.5)
    assert [(w.track, round(w.offset, 9)) for w in full.wheels] == [("left", 0.0), ("right", 0.0), ("left", 2.6),
                                                                    ("right", 2.6)]
    half = road_response("half-car-4dof", hump, 10.0, 2.5, dt=full.dt)
    for a, b in (("body_acc", "body_acc"), ("pitch_acc", "pitch_acc"), ("travel_fl", "travel_f"),
                 ("travel_rr", "travel_r"), ("tire_load_ratio_fr", "tire_load_ratio_f")):
        y = half.signal(b)
        assert np.max(np.abs(full.signal(a) - y)) <= 1e-12 * np.max(np.abs(y)), a
    assert np.max(np.abs(full.signal("roll_acc"))) < 1e-12


@pytest.mark.slow
def test_full_car_on_correlated_tracks_against_the_spectral_answer():
    from qvsym.vehicle.full_car import full_car_7dof

    car = full_car_7dof().with_params(ks3=0.0, cs2=0.0)
    spec = road_spectral(car, "C", 20.0)                       # isotropic tracks tw = 1.5 m apart
    res = road_response(car, "C", 20.0, 300.0, seed=1)
    # over one period the two tracks' independent phases leave cross terms (a statistical
    # error of about 1-2 % here, unlike the deterministic single track)
    for name in ("body_acc", "pitch_acc", "roll_acc", "seat_acc", "travel_fl", "tire_load_ratio_rr"):
        assert res.rms(name) == pytest.approx(spec.rms(name), rel=4e-2), name
    apart = road_spectral(car, "C", 20.0, coherence="independent").rms("roll_acc")
    same = road_spectral(car, "C", 20.0, coherence="identical").rms("roll_acc")
    assert apart > spec.rms("roll_acc") > 0.5 * apart and same < 1e-6 * apart   # output rows by differences


def _damped_car(**values):
    """The road quarter car with a damper odd in the velocity (cs s' + cs2 |s'| s') and an
    asymmetric one (cc in compression, cr in rebound, by Min and Max)."""
    from dataclasses import replace

    m = quarter_car_2dof()
    sd = "(zs_dot - zu_dot)"
    D = f"cs*{sd}**2/2 + cs2*Abs{sd}**3/3 + cc*Min({sd}, 0)**2/2 + cr*Max({sd}, 0)**2/2 + ct*(zu_dot - y_dot)**2/2"
    car = replace(m, name="quarter-car-2dof-dampers", dissipation=D,
                  parameters=tuple(m.parameters) + (("cc", 0.0), ("cr", 0.0)))
    return car.with_params(**values)


@pytest.mark.parametrize("values", [{}, {"cs": 0.0, "cs2": 0.0, "cc": 400.0, "cr": 1200.0}],
                         ids=["odd", "asymmetric"])
def test_physical_dampers_on_the_compiled_kernel_against_dop853(values):
    # the road kernel compiles Abs, Min and Max, and a hump run equals DOP853 on the car
    # written out here
    h, l, at, V = 0.06, 2.0, 3.0, 6.0
    car = _damped_car(**values)
    p = dict(car.parameters)
    hump = RoadProfile.hump(h, l, at=at, total=30.0, shape="raised-cosine")
    res = road_response(car, hump, V, 3.0, dt=5e-4)
    assert res.backend == "numba"

    def rhs(t, x):
        zs, zu, vs, vu = x
        z, dz = obstacle_shape(V * t - (at + l / 2), h, l, "raised-cosine")
        s, sd = zs - zu, vs - vu
        fs = (p["cs"] * sd + p["cs2"] * abs(sd) * sd + p["cc"] * min(sd, 0.0) + p["cr"] * max(sd, 0.0)
              + p["ks"] * s + p["ks2"] * s ** 2 + p["ks3"] * s ** 3)
        return [vs, vu, -fs / p["ms"], (fs - p["ct"] * (vu - V * float(dz)) - p["kt"] * (zu - float(z))) / p["mu"]]

    ref = solve_ivp(rhs, (0.0, res.t[-1]), [0, 0, 0, 0], method="DOP853", t_eval=res.t, rtol=1e-11, atol=1e-13,
                    max_step=2e-3)
    travel = ref.y[0] - ref.y[1]
    assert np.max(np.abs(res.signal("travel")[:, 0] - travel)) < 2e-3 * np.max(np.abs(travel))


def test_an_odd_damper_keeps_the_car_on_class_e():
    # the preset's cs2 s'^2 is not odd in s' (it pushes in rebound) and the car diverges on class
    # E at 30 m/s (test_divergence_is_reported_not_hidden); with cs2 |s'| s' it does not
    res = road_response(_damped_car(), "E", 30.0, 30.0, seed=0)
    assert res.status == 0 and np.isfinite(res.rms("body_acc"))


def test_equivalent_linearisation_is_exact_gaussian_expectation_and_near_the_simulation():
    from qvsym.vehicle.equivalent import state_covariance

    eq = road_spectral("quarter-car-2dof", "C", 20.0, method="equivalent")
    assert "approximate" in eq.message and eq.method == "equivalent"
    lin = eq.lins[0]
    # the cubature is exact for the cubic suspension: E[ks + 2 ks2 s + 3 ks3 s^2] = ks + 3 ks3 E[s^2]
    # (s = zs - zu of zero mean), the damper's E[cs + 2 cs2 s'] = cs
    P = state_covariance(lin, eq.psd, eq.wheels, 20.0)
    pv = dict(eq.model.parameters)
    var_s = P[0, 0] - 2 * P[0, 1] + P[1, 1]
    assert lin.K[0, 0] == pytest.approx(pv["ks"] + 3 * pv["ks3"] * var_s, rel=1e-5)   # the fixed point's tolerance
    assert lin.C[0, 0] == pytest.approx(pv["cs"], rel=1e-10)
    # against the nonlinear simulation: body acceleration within 5 % where the car linearised
    # at rest misses by 21 % (class C, 20 m/s)
    at_rest = road_spectral("quarter-car-2dof", "C", 20.0)
    res = road_response("quarter-car-2dof", "C", 20.0, 300.0, seed=1)
    assert eq.rms("body_acc") == pytest.approx(res.rms("body_acc"), rel=5e-2)
    assert eq.weighted_rms("body_acc") == pytest.approx(res.weighted_rms("body_acc"), rel=5e-2)
    assert abs(at_rest.rms("body_acc") / res.rms("body_acc") - 1) > 0.15
    # on the linear car it is the exact answer
    flat = road_spectral("quarter-car-2dof", "C", 20.0, method="equivalent", params=LINEAR)
    assert flat.rms("body_acc") == pytest.approx(road_spectral("quarter-car-2dof", "C", 20.0, params=LINEAR)
                                                  .rms("body_acc"), rel=1e-9)
