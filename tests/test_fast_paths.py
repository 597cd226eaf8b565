"""Every fast path equals the reference path it replaces.

- the compiled closed form (qvsym.hb.compiled) against the generated numpy functions;
- the compiled continuation core (engine="compiled") against the Python loop (engine="python");
- the batched multipliers (stacked eigenvalues, exponents followed between full solutions)
  against floquet_multipliers point by point;
- the truncation estimate from Fourier coefficients against Curve.truncation (3H + 2 AFT);
- batched families against single traces.
"""

import logging

import numpy as np
import pytest

import qvsym
from qvsym.bench.frc import differences, set_distance
from qvsym.errors import ConvergenceError, InputError
from qvsym.hb.branch import Problem
from qvsym.hb.continuation import continue_branch, continue_branches
from qvsym.hb.frc import truncation_of
from qvsym.hb.stability import floquet_multipliers, floquet_multipliers_batch
from qvsym.hb.system import harmonic_system

FUNCTIONS = ("residual", "jacobian", "residual_jacobian", "jacobian_params", "velocity_jacobian")


def _outputs(x):
    return x if isinstance(x, tuple) else (x,)


@pytest.mark.parametrize("name,H,v", [("duffing", 7, 1), ("quarter-vehicle", 5, 1), ("quarter-vehicle", 6, 2),
                                      ("quarter-car-2dof", 3, 1), ("half-car-4dof", 1, 1)])
def test_compiled_closed_form_equals_the_numpy_module(name, H, v, rng):
    hs = harmonic_system(name, H, v)
    assert hs.compiled is not None
    N, P = hs.size, len(hs.params)
    Q1 = rng.normal(size=N) * 0.03
    QB = rng.normal(size=(N, 3, 4)) * 0.03
    wB = rng.uniform(0.5, 20.0, size=(3, 4))
    pB = hs.params[:, None, None] * rng.uniform(0.5, 1.5, size=(P, 3, 4))
    for fn in FUNCTIONS:
        for args in ((Q1, 1.7, hs.params), (QB, wB, hs.params), (QB, 2.0, pB), (Q1, wB, pB)):
            fast = _outputs(hs.compiled.call(fn, *args))
            ref = _outputs(getattr(hs.module, fn)(*args))
            assert len(fast) == len(ref)
            for a, b in zip(fast, ref):
                assert a.shape == b.shape
                # the same operations in the same order: equal to the last bit or an ulp
                np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14 * max(1.0, float(np.max(np.abs(b)))))


@pytest.mark.parametrize("name,H,v", [("quarter-vehicle", 7, 1), ("quarter-vehicle", 6, 2), ("half-car-4dof", 3, 1)])
def test_each_function_is_compiled_alone_and_equals_the_joint_one(name, H, v, rng):
    # residual and jacobian compile their own generated function unless residual_jacobian is
    # compiled already; both routes evaluate the same CSE expressions: equal to the bit, and
    # to the numpy module to 1e-12 relative. Only what is asked for is compiled.
    from qvsym.hb.compiled import CompiledHarmonic

    module = harmonic_system(name, H, v).module
    alone, joint = CompiledHarmonic(module), CompiledHarmonic(module)
    joint.prepare()
    N, P = alone.N, alone.P
    Q = rng.normal(size=(N, 5)) * 0.03
    w = rng.uniform(0.5, 20.0, size=5)
    p = np.asarray(harmonic_system(name, H, v).params)[:, None] * rng.uniform(0.5, 1.5, size=(P, 5))
    J_alone = _outputs(alone.jacobian(Q, w, p))
    assert set(alone.compiled_functions) == {"jacobian"}
    assert alone.route("jacobian")[0] == "jacobian" and joint.route("jacobian")[0] == "residual_jacobian"
    R_alone = _outputs(alone.residual(Q, w, p))
    assert set(alone.compiled_functions) == {"jacobian", "residual"}
    for fn, got in (("jacobian", J_alone), ("residual", R_alone)):
        ref = _outputs(getattr(module, fn)(Q, w, p))
        for a, b, c in zip(got, _outputs(getattr(joint, fn)(Q, w, p)), ref):
            np.testing.assert_array_equal(a, b)
            np.testing.assert_allclose(a, c, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(c))))


_SYNTHETIC = """
import numpy
MODEL = "synthetic"
KIND = "harmonic"
HARMONICS = 1
SUBHARMONIC = 1
N_UNKNOWNS = 2
PARAMETERS = ("a",)


def _inputs(Q, w, p):
    Q = numpy.asarray(Q, dtype=float)
    return Q, w, numpy.asarray(p, dtype=float), Q.shape[1:]


def velocity_jacobian(Q, w, p):
    _Q, w, _p, _shape = _inputs(Q, w, p)
    q0, q1 = _Q
    a, = _p
    _D = numpy.zeros((2, 2) + _shape)
    x0 = numpy.sqrt(q0**2 + 1.0)
    _D[0, 0] = numpy.arctan2(q1, x0) * w
    _D[1, 0] = numpy.tan(q0) - x0**2.5 / a + numpy.pi
    _D[1, 1] = -numpy.cosh(q1) + 2.0**0.5
    return _D
"""


def test_text_ir_covers_intrinsics_libm_powers_and_zero_fill(tmp_path, rng, monkeypatch):
    # constructs the polynomial presets never print (sqrt, arctan2, tan, cosh, a real power,
    # folded constants, an unwritten element): the compiled point and batch entries against
    # the same text run by numpy (libm and numpy may differ by an ulp)
    import importlib.util

    from qvsym.hb.compiled import CompiledHarmonic

    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path / "cache"))  # compiled here, not loaded
    path = tmp_path / "synthetic_h1.py"
    path.write_text(_SYNTHETIC)
    spec = importlib.util.spec_from_file_location("synthetic_h1", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    c = CompiledHarmonic(module)
    for Q, w, p in ((np.array([0.3, -0.7]), 1.3, np.array([2.0])),
                    (rng.normal(size=(2, 6)), rng.uniform(0.5, 3.0, 6), np.array([0.5]))):
        got, ref = c.velocity_jacobian(Q, w, p), module.velocity_jacobian(Q, w, p)
        assert got.shape == ref.shape and np.all(got[0, 1] == 0.0)
        np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-15)
    assert c.compiled_functions["velocity_jacobian"]["statements"] == 4


def test_system_methods_run_compiled_and_refuse_bad_shapes():
    hs = harmonic_system("quarter-vehicle", 3)
    assert hs.compiled.usable("residual_jacobian")
    R, J, Jw = hs.residual_jacobian(np.zeros(hs.size), 7.0)
    assert R.shape == (7,) and J.shape == (7, 7) and Jw.shape == (7,)
    with pytest.raises(ValueError, match="Q must have shape"):
        hs.residual(np.zeros(5), 7.0)


def test_object_code_is_cached_and_reused(tmp_path, monkeypatch):
    from qvsym.hb import compiled

    import subprocess
    import sys

    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path))
    # a fresh process: this one may have loaded the same object code already (one LLVM engine per process)
    code = ("from qvsym.hb import compiled; from qvsym import harmonic_system\n"
            "compiled.CompiledHarmonic(harmonic_system('duffing', 3).module).address('velocity_jacobian')\n")
    subprocess.run([sys.executable, "-c", code], check=True, timeout=600)
    module = harmonic_system("duffing", 3).module
    first = compiled.CompiledHarmonic(module)
    cached = list((tmp_path / "hb").glob("closed_form_*.o"))
    assert len(cached) == 1
    key = first.cache_key("velocity_jacobian")
    assert compiled._cached_object(key, compiled._llvm()[0]) is not None
    # a damaged entry is detected by its checksum and compiled again
    cached[0].write_bytes(cached[0].read_bytes()[:-40])
    assert compiled._cached_object(key, compiled._llvm()[0]) is None


def test_untranslatable_text_falls_back_to_numpy(tmp_path, monkeypatch):
    from qvsym.hb import compiled

    module = harmonic_system("duffing", 1).module
    c = compiled.CompiledHarmonic(module)
    from qvsym.hb import point_ir

    monkeypatch.setattr(point_ir, "_expr", lambda writer, env, node: (_ for _ in ()).throw(
        point_ir.Unsupported("a construct the translator does not know")))
    monkeypatch.setattr(compiled, "_cached_object", lambda key, llvm: None)
    c._seal = "untranslatable"
    assert c.usable("jacobian_params") is False and "translator" in c._broken["jacobian_params"]


def test_no_numba_means_no_compiled_closed_form(monkeypatch):
    from qvsym.hb import compiled

    monkeypatch.setenv("QVSYM_NO_NUMBA", "1")
    monkeypatch.setattr(compiled, "_MODULES", {})
    hs = harmonic_system("duffing", 3)
    assert hs.compiled is None
    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, stability=False)  # the Python loop
    assert curve.success
    with pytest.raises(InputError, match="engine='compiled' is unavailable"):
        qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, engine="compiled")


@pytest.fixture(scope="module")
def pyharm_pair():
    # H = 7 down to w = 0.01 warns about truncation; silence it here only, then restore the level
    # (a leaked level hides the warning that tests/test_edge_cases.py asserts when run after this file)
    log = logging.getLogger("qvsym.hb.frc")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        kw = dict(omega=(0.01, 2.5), harmonics=7)
        return qvsym.frc("duffing", engine="compiled", **kw), qvsym.frc("duffing", engine="python", **kw)
    finally:
        log.setLevel(level)


def test_compiled_core_equals_the_reference_path(pyharm_pair):
    # the case: same points, same located folds and peaks to 1e-10 (measured: 2e-16;
    # the compiled location runs scipy's brentq step for step), multipliers of every point
    # to 1e-10 (the full selection and the followed exponents; measured 5e-14)
    fast, ref = pyharm_pair
    d = differences(fast, ref)
    assert len(fast) == len(ref) == 164 and fast.newton_iterations == ref.newton_iterations
    assert d["points"] < 1e-12 and d["bifurcations"] < 1e-10 and d["peaks"] < 1e-10
    assert d["multipliers"] < 1e-10 and d["stable_flags_differ"] == 0
    assert [p.harmonic for p in fast.peaks] == [p.harmonic for p in ref.peaks] and len(fast.peaks) == 5
    folds = sorted(b.omega for b in fast.bifurcations if b.kind == "fold")
    assert folds == pytest.approx([1.616438, 1.862976], abs=1e-6)   # docs/references.md (pyHarm case)
    assert fast.peak(1).amplitude == pytest.approx(1.781521, abs=1e-6)


@pytest.mark.parametrize("case", ["parameter", "downwards", "stopped", "aft-free"])
def test_compiled_core_on_the_other_standard_problems(case):
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    if case == "parameter":
        call = dict(fn=qvsym.continue_parameter, args=(model, "c1", (150.0, 700.0), 9.0), kw=dict(harmonics=3))
    elif case == "downwards":
        call = dict(fn=qvsym.frc, args=(model,), kw=dict(omega=(4.0, 14.0), harmonics=3, direction=-1))
    elif case == "stopped":
        call = dict(fn=qvsym.frc, args=(model,), kw=dict(omega=(4.0, 14.0), harmonics=3, max_points=57))
    else:  # AFT has no machine code: auto runs the Python loop, and says nothing
        call = dict(fn=qvsym.frc, args=(model,), kw=dict(omega=(4.0, 14.0), harmonics=3, method="aft"))
    fast = call["fn"](*call["args"], engine="auto", **call["kw"])
    ref = call["fn"](*call["args"], engine="python", **call["kw"])
    d = differences(fast, ref)
    assert fast.status == ref.status and fast.message == ref.message
    assert d["points"] < 1e-12 and d["bifurcations"] < 1e-10 and d["peaks"] < 1e-10 and d["multipliers"] < 1e-10
    if case == "stopped":
        assert len(fast) == 57 and fast.status == qvsym.results.STOPPED


@pytest.mark.parametrize("name,omega,H,points,peaks", [("quarter-car-2dof", (5.0, 90.0), 3, 200, 10),
                                                      ("half-car-4dof", (5.0, 90.0), 3, 300, 10),
                                                      ("quarter-car-2dof-exciter", (40.0, 90.0), 5, 60, 2)])
def test_compiled_step_equals_the_python_step_on_the_other_presets(name, omega, H, points, peaks):
    # the road-driven presets at H = 3 over 5 .. 90 rad/s: 261 and 391 points, folds and
    # Neimark-Sacker points (located by the Python Brent on both paths), peaks of harmonics
    # 1 to 3 (located in one compiled call on the compiled path), points whose Hill
    # multipliers fail Liouville's check (the same monodromy fallback on both paths);
    # measured: points 3e-14, multipliers 3e-13, bifurcations 9e-14, peaks 1e-14. The exciter
    # car above its resonances (below 40 rad/s 187 of 303 points need the monodromy, a minute
    # a path): 70 points, multipliers 1e-14
    kw = dict(omega=omega, harmonics=H)
    fast, ref = qvsym.frc(name, engine="compiled", **kw), qvsym.frc(name, engine="python", **kw)
    d = differences(fast, ref)
    assert len(fast) == len(ref) > points and fast.status == ref.status and fast.message == ref.message
    assert fast.stability_fallbacks == ref.stability_fallbacks
    assert d["points"] < 1e-12 and d["bifurcations"] < 1e-10 and d["peaks"] < 1e-10 and d["multipliers"] < 1e-10
    assert d["stable_flags_differ"] == 0 and len(fast.peaks) >= peaks


def test_compiled_location_takes_the_steps_of_scipys_brentq(monkeypatch):
    # every fold and peak of a1 of the pyHarm case at H = 3: the root in one compiled call
    # (qvsym.hb.location) against scipy's brentq on the same compiled corrector
    # (Lane.point_at), from the same branch points, so any difference is the root finder's
    from scipy.optimize import brentq

    from qvsym.hb import detection, location

    seen = {}
    real = detection.locate_all

    def spy(problem, points, dof, settings, point_at=None, skipped=None, locate=None):
        seen.update(problem=problem, points=list(points), point_at=point_at, locate=locate)
        return real(problem, points, dof, settings, point_at, skipped, locate)

    monkeypatch.setattr(detection, "locate_all", spy)
    qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, engine="compiled")
    layout = seen["problem"].system.layout
    ic, is_ = layout.index(0, 1, "c"), layout.index(0, 1, "s")
    N = layout.size

    def peak1(p):
        return p.Q[ic] * (p.t[ic] * p.scale[ic]) + p.Q[is_] * (p.t[is_] * p.scale[is_])

    tests = {"fold": lambda p: p.t[-1], "peak1": peak1}
    checked = {"fold": 0, "peak1": 0}
    points, point_at, locate = seen["points"], seen["point_at"], seen["locate"]
    for a, b in zip(points[:-1], points[1:]):
        for kind, g in tests.items():
            if not g(a) * g(b) < 0:
                continue
            p, why = locate(kind, a, b.ds)
            assert why is None and p is not None, kind
            sigma = brentq(lambda s: g(point_at(a, s)) if s > 0 else g(a), 0.0, b.ds, xtol=location.XTOL,
                           rtol=location.RTOL, maxiter=location.MAXITER)
            assert p.ds == sigma, kind                  # the same iterates: the same root, bit for bit
            assert abs(g(p)) < 1e-9 and p.Q.shape == (N,)
            checked[kind] += 1
    assert checked == {"fold": 2, "peak1": 1}
    assert locate("branch-point", points[0], points[1].ds) is NotImplemented


def test_compiled_core_fails_where_the_reference_fails(tmp_path):
    # a forcing term with a pole at w = wp: Newton cannot pass it; both paths stop there with
    # the same message and the same partial curve
    model = qvsym.Model("duffing-pole", ("x",), (("m", 1.0), ("c", 0.3), ("k", 1.0), ("k3", 1.0), ("F", 1.0),
                                                  ("wp", 2.0)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4", dissipation="c*x_dot**2/2",
                        forces=(("x", "F*cos(w*t) - 0.1*x/(wp - w)**2"),))
    errors = []
    for engine in ("compiled", "python"):
        with pytest.raises(ConvergenceError) as info:
            qvsym.frc(model, omega=(0.5, 2.5), harmonics=3, engine=engine)
        errors.append(info.value)
    assert str(errors[0]) == str(errors[1]) and "did not converge" in str(errors[0])
    assert differences(errors[0].partial, errors[1].partial)["points"] < 1e-12


def test_any_problem_still_runs_on_the_generic_loop():
    # a Problem subclass (as augmented fold systems and backbones are written) goes through
    # the Python loop with its own evaluate: here R scaled by 2, which has the same branch
    class Doubled(Problem):
        def evaluate(self, Q, lam):
            R, J, Jl = super().evaluate(Q, lam)
            return 2 * R, 2 * J, 2 * Jl

    hs = harmonic_system("duffing", 3)
    plain = continue_branch(Problem(hs), (0.5, 2.5), stability=False)
    doubled = continue_branch(Doubled(hs), (0.5, 2.5), stability=False)
    assert len(doubled) == len(plain)
    np.testing.assert_allclose(doubled.Q, plain.Q, rtol=0, atol=1e-9 * np.max(np.abs(plain.Q)))
    with pytest.raises(InputError, match="engine='compiled' is unavailable"):
        continue_branch(Doubled(hs), (0.5, 2.5), engine="compiled")


def multiplier_tolerance(hs, Q, omega, J_Q, s, newton=0.0):
    """How far two correct computations of the Floquet multipliers mu_j = exp(s_j T) at one
    point may differ: a backward-stable eigensolver returns the eigenvalues of A + E with
    ||E|| <= c n eps ||A|| (c of order 1, n = 2N the order of Hill's matrix A), which moves the
    eigenvalue s_j by at most kappa_j ||E||, kappa_j = ||y_j|| ||x_j|| / |y_j^H x_j| its condition
    number (left and right eigenvectors), and the multiplier by T |mu_j| times that. Two paths
    that build A with different rounding (stacked or point by point) and solve it apart differ
    by up to twice the bound; ``newton`` adds the relative step tolerance of the followed
    exponents."""
    from scipy.linalg import eig

    from qvsym.hb.stability import hill_matrices

    n, N, H = hs.layout.n_dof, hs.size, hs.layout.harmonics
    L2, L1, J = hill_matrices(hs, Q, omega, J_Q=J_Q)
    B = np.kron(np.eye(2 * H + 1), np.linalg.inv(L2[:n, :n]))
    A = np.block([[np.zeros((N, N)), np.eye(N)], [-B @ J, -B @ L1]])
    w, left, right = eig(A, left=True, right=True)
    kappa = np.linalg.norm(left, axis=0) * np.linalg.norm(right, axis=0) / np.abs(np.sum(left.conj() * right, axis=0))
    T = 2 * np.pi * hs.layout.subharmonic / omega
    nearest = [int(np.argmin(np.abs(w - sj))) for sj in s]
    move = 2 * (2 * N) * np.finfo(float).eps * np.linalg.norm(A) * kappa[nearest] + newton * np.maximum(1.0, np.abs(s))
    return float(np.max(T * np.abs(np.exp(s * T)) * move))


@pytest.mark.parametrize("name,H,omega,params", [("quarter-vehicle", 5, (0.5, 25.0), {"me": 1.5}),
                                                  ("quarter-car-2dof-exciter", 5, (60.0, 90.0), {"cs": 200.0, "me": 2.0}),
                                                  ("quarter-car-2dof", 3, (2.0, 20.0), {})])
def test_batched_multipliers_equal_the_point_by_point_ones(name, H, omega, params):
    # the second case crosses both Neimark-Sacker points of NEIMARK_SACKER_EXAMPLE (four
    # multipliers, complex pairs on and off the unit circle); in the third, followed
    # exponents once ended on shifted copies of one family (a multiplier twice, its
    # conjugate missing) between two agreeing full solutions, and its two real negative
    # multipliers near 13.75 rad/s carry a truncation artefact Im mu of 3e-8 whose sign
    # depends on which of two tied exponents the selection picks (set_distance ignores it)
    from qvsym.hb.stability import hill_exponents

    model = qvsym.load_model(name).with_params(**params)
    curve = qvsym.frc(model, omega=omega, harmonics=H, stability=False, engine="python")
    hs = harmonic_system(model, H)
    J = np.array([hs.jacobian(curve.Q[:, k], curve.omega[k])[0] for k in range(len(curve))])
    P = np.repeat(hs.params[:, None], len(curve), axis=1)
    ref = np.array([floquet_multipliers(hs, curve.Q[:, k], curve.omega[k], J_Q=J[k])[0] for k in range(len(curve))])
    s = [hill_exponents(hs, curve.Q[:, k], curve.omega[k], J_Q=J[k]) for k in range(len(curve))]
    for track, newton in ((False, 0.0), (True, 1e-13)):   # 1e-13: the step test of exponent_tracking
        tol = np.array([multiplier_tolerance(hs, curve.Q[:, k], curve.omega[k], J[k], s[k], newton)
                        for k in range(len(curve))])
        mu, _ = floquet_multipliers_batch(hs, curve.Q, curve.omega, P, J, track=track)
        gap = np.array([set_distance(m, r) for m, r in zip(mu, ref)])
        worst = int(np.argmax(gap / tol))
        assert gap[worst] <= tol[worst], (track, curve.omega[worst], gap[worst], tol[worst])
        assert np.all(tol < 1e-6)   # the bound itself is small: these eigenproblems are well conditioned


def test_set_distance_ignores_the_sign_of_a_lone_multipliers_imaginary_part_only():
    lone = [-0.8 + 6e-8j, -0.68 + 3e-8j, 0.02 + 0.008j, 0.02 - 0.008j]
    other = [-0.8 + 6e-8j, -0.68 - 3e-8j, 0.02 + 0.008j, 0.02 - 0.008j]
    assert set_distance(lone, other) == 0.0
    # a complex pair with one member twice and the other missing is not the same set
    twice = [-0.8 + 6e-8j, -0.68 + 3e-8j, 0.02 + 0.008j, 0.02 + 0.008j]
    assert set_distance(twice, lone) == pytest.approx(0.016)


@pytest.mark.parametrize("name,H,v,method", [("duffing", 7, 1, "closed-form"), ("quarter-vehicle", 6, 2, "closed-form"),
                                             ("quarter-car-2dof", 3, 1, "closed-form"), ("duffing", 3, 1, "aft")])
def test_truncation_estimate_equals_curve_truncation(name, H, v, method):
    omega = {"duffing": (0.5, 2.5), "quarter-vehicle": (24.0, 34.0), "quarter-car-2dof": (5.0, 90.0)}[name]
    curve = qvsym.frc(name, omega=omega, harmonics=H, subharmonic=v, method=method, stability=False)
    assert truncation_of(curve) == pytest.approx(curve.truncation(), rel=1e-10)


def test_frc_estimates_the_truncation_once_for_points_and_bifurcations(monkeypatch):
    # frc makes one truncation estimate for its points and its located bifurcations: the
    # ratio behind the warning equals truncation_of(curve), each bifurcation's truncation
    # what Curve computes by itself (the located point and its neighbours), to round-off
    from dataclasses import replace

    from qvsym.hb import frc as hb_frc

    seen = []
    real = hb_frc.warn_truncation
    monkeypatch.setattr(hb_frc, "warn_truncation", lambda curve, ratio=None: seen.append(ratio) or real(curve, ratio))
    curve = hb_frc.frc("quarter-car-2dof", omega=(5.0, 90.0), harmonics=3)
    assert seen[0] == pytest.approx(truncation_of(curve), rel=1e-12) and seen[0] > 1e-2   # it warns here
    alone = curve._assessed([replace(b, truncation=None) for b in curve.bifurcations])
    assert len(alone) == 4 and [b.truncation for b in curve.bifurcations] == \
        pytest.approx([b.truncation for b in alone], rel=1e-12)


def test_bifurcation_truncation_equals_the_aft_estimate():
    # the estimate stored on each bifurcation comes from Fourier coefficients along the
    # orbit; the reference is Curve.truncation_at (the 3H + 2 AFT system) at the same points
    curve = qvsym.frc(qvsym.load_model("quarter-vehicle").with_params(me=1.5), omega=(0.5, 25.0), harmonics=5)
    assert len(curve.bifurcations) == 2
    M = len(curve)
    for b in curve.bifurcations:
        near = [min(max(b.index, 0), M - 1), min(b.index + 1, M - 1)]
        Q = np.column_stack([b.Q] + [curve.Q[:, k] for k in near])
        omega = np.array([b.omega] + [curve.omega[k] for k in near])
        ref = float(np.max(curve.truncation_at(Q, omega)))
        assert b.truncation == pytest.approx(ref, rel=1e-10)
        assert 0.0 < b.truncation < 1e-2


def test_family_members_equal_single_traces(monkeypatch):
    from qvsym.hb import frc

    monkeypatch.setattr(frc, "FAMILY_GROUP", 3)  # two batches: 3 members, then 1
    model = qvsym.load_model("quarter-vehicle").with_params(me=1.5)
    values = [150.0, 250.0, 400.0, 800.0]
    study = qvsym.frc_family(model, vary={"c1": values}, omega=(0.5, 25.0), harmonics=5)
    assert study.parameter == "c1" and study.values == tuple(values) and study.success
    for v, member in zip(values, study.items):
        alone = qvsym.frc(model.with_params(c1=v), omega=(0.5, 25.0), harmonics=5)
        d = differences(member, alone)
        assert d["points"] == 0.0 and d["multipliers"] < 1e-12 and d["bifurcations"] == 0.0 and d["peaks"] == 0.0
    # c1 = 250 at me = 1.5 folds at 8.088 and 9.927 rad/s (docs/design.md, H = 5)
    folds = sorted(b.omega for b in study.items[1].bifurcations if b.kind == "fold")
    assert folds == pytest.approx([8.0880, 9.9267], abs=1e-3)
    older = qvsym.frc_family(model, "c1", values[:2], omega=(0.5, 25.0), harmonics=5)  # the older call
    assert differences(older.items[1], study.items[1])["points"] == 0.0


def test_family_input_errors():
    with pytest.raises(InputError, match="one parameter"):
        qvsym.frc_family("duffing", vary={"c": [0.1], "F": [1.0]})
    with pytest.raises(InputError, match="vary="):
        qvsym.frc_family("duffing")
    with pytest.raises(InputError, match="unknown parameter"):
        qvsym.frc_family("duffing", vary={"zeta": [0.1]})


def test_continue_branches_keeps_failures_per_member():
    # the member with the pole fails, the other completes; each as it would alone
    model = qvsym.Model("duffing-pole", ("x",), (("m", 1.0), ("c", 0.3), ("k", 1.0), ("k3", 1.0), ("F", 1.0),
                                                  ("g", 0.1), ("wp", 2.0)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4", dissipation="c*x_dot**2/2",
                        forces=(("x", "F*cos(w*t) - g*x/(wp - w)**2"),))
    base = harmonic_system(model, 3)
    problems = [Problem(base.with_params(g=0.1)), Problem(base.with_params(g=0.0))]
    out = continue_branches(problems, (0.5, 2.5))
    assert isinstance(out[0], ConvergenceError) and out[1].success
    alone = continue_branch(problems[1], (0.5, 2.5))
    assert differences(out[1], alone)["points"] == 0.0


def test_compiled_neglected_jacobian_equals_the_numpy_one(rng):
    # the numba loops of the truncation estimate against the numpy formulas they replace
    from qvsym.hb import aft
    from qvsym.hb.kernel import neglected_jacobian

    for n, H, Hx, count in ((1, 3, 11, 4), (2, 5, 17, 3), (3, 1, 5, 2)):
        AK, BK, AC, BC = (rng.normal(size=(n, n, 2 * Hx + 1, count)) for _ in range(4))
        M = rng.normal(size=(n, n, count))
        ks, Om = np.arange(H + 1, Hx + 1), rng.uniform(0.3, 30.0, size=count)
        ref = aft._neglected_jacobian(AK, BK, AC, BC, M, ks, Om)
        J = np.empty_like(ref)
        neglected_jacobian(AK, BK, AC, BC, M, ks.astype(np.int64), Om, J)
        np.testing.assert_allclose(J, ref, rtol=1e-13, atol=1e-13 * float(np.max(np.abs(ref))))
        np.testing.assert_array_equal(aft._neglected_jacobian_fast(AK, BK, AC, BC, M, ks, Om), J)


def test_batched_selection_equals_the_per_point_selection(rng):
    # _select_many picks the same eigenvalue indices as _select on every eigenproblem, and
    # marks with -1 exactly where the greedy pick has to skip a repeated multiplier
    from qvsym.hb.stability import _full_exponents, _hill_first_order, _select, _select_many

    hs = harmonic_system("quarter-vehicle", 3)
    layout, N, count = hs.layout, hs.size, 6
    omega = rng.uniform(2.0, 20.0, size=count)
    B0 = rng.normal(size=(count, N, N))
    B1 = rng.normal(size=(count, N, N))
    s, vec = np.linalg.eig(_hill_first_order(B0, B1))
    idx = _select_many(s, vec[:, :N], layout, omega)
    assert np.all(idx[:, 0] >= 0)
    for r in range(count):
        np.testing.assert_array_equal(idx[r], _select(s[r], vec[r], layout, float(omega[r]), "symmetry",
                                                      indices=True)[1])
    assert np.all(idx[:, 0] >= 0)


def test_batched_selection_hands_repeated_multipliers_to_the_per_point_one(rng, monkeypatch):
    # synthetic eigenproblems: 2n eigenvectors on the constant harmonic (centroid 0), the
    # rest on e^(+iH theta) (centroid H); in row 0 a shifted copy s0 + i w of the first one
    # (the same multiplier) ranks among the first 2n: the batched pick gives that row up (-1)
    # and _full_exponents takes the per-point selection there, which skips the copy
    from qvsym.hb import stability

    hs = harmonic_system("quarter-vehicle", 3)
    layout, N, n, H = hs.layout, hs.size, hs.layout.n_dof, hs.layout.harmonics
    count = 3
    omega = rng.uniform(2.0, 20.0, size=count)
    s = np.empty((count, 2 * N), dtype=complex)
    vec = np.zeros((count, 2 * N, 2 * N), dtype=complex)
    for r in range(count):
        s[r] = rng.normal(size=2 * N) + 1j * rng.uniform(0.0, 0.1, size=2 * N) * omega[r]
        s[r, 2 * n - 1] = -0.5 + 1.5j * omega[r]          # ranks after the copy below
        vec[r, :n, :2 * n + 1] = rng.normal(size=(n, 2 * n + 1))
        c = rng.normal(size=(n, 2 * N - 2 * n - 1))
        vec[r, (2 * H - 1) * n:2 * H * n, 2 * n + 1:] = c
        vec[r, 2 * H * n:(2 * H + 1) * n, 2 * n + 1:] = 1j * c   # c - i s = 2c, c + i s = 0
    s[0, 2 * n] = s[0, 0] + 1j * omega[0]
    s[1:, 2 * n] = 3.0 + 0.5j * omega[1:]                 # a distinct multiplier elsewhere
    idx = stability._select_many(s, vec[:, :N], layout, omega)
    assert idx[0, 0] == -1 and np.all(idx[1:] >= 0)
    per_point = [stability._select(s[r], vec[r], layout, float(omega[r]), "symmetry", indices=True)[1]
                 for r in range(count)]
    assert 2 * n not in per_point[0] and 2 * n - 1 in per_point[0]
    for r in (1, 2):
        np.testing.assert_array_equal(idx[r], per_point[r])
    monkeypatch.setattr(stability.np.linalg, "eig", lambda A: (s, vec))
    exps = stability._full_exponents(np.zeros((count, N, N)), np.zeros((count, N, N)), layout, omega,
                                     np.arange(count))[0]
    for r in range(count):
        np.testing.assert_array_equal(exps[r], s[r, per_point[r]])


def test_a_problem_subclass_gets_its_own_answer_not_the_fast_path():
    # the compiled core knows only Problem and FixedParamsProblem exactly: a subclass that
    # changes the residual (R - d) runs on the Python loop and its branch solves R = d
    hs = harmonic_system("duffing", 3)
    d = np.zeros(hs.size)
    d[1] = 0.5                              # an extra forcing of 0.5 in the first cosine row

    class Shifted(Problem):
        def evaluate(self, Q, lam):
            R, J, Jl = super().evaluate(Q, lam)
            return R - d, J, Jl

    for engine in ("auto", "python"):
        curve = continue_branch(Shifted(hs), (0.5, 2.5), stability=False, engine=engine)
        R = np.array([Problem(hs).evaluate(curve.Q[:, k], curve.omega[k])[0] for k in range(len(curve))])
        np.testing.assert_allclose(R, np.broadcast_to(d, R.shape), rtol=0, atol=1e-9)
    plain = continue_branch(Problem(hs), (0.5, 2.5), stability=False)
    assert np.max(np.abs(curve.Q)) > 1.2 * np.max(np.abs(plain.Q))   # not the base problem's branch
    with pytest.raises(InputError, match="Shifted is not a standard problem"):
        continue_branch(Shifted(hs), (0.5, 2.5), engine="compiled")


def test_first_step_is_clamped_to_max_step():
    # max_step below the default first step ds0: no step, the first included, exceeds it.
    # Far below resonance the branch is nearly straight in lam, so each step in scaled
    # unknowns is about its change of lam / (width of the range)
    from qvsym.hb.branch import ContinuationSettings

    hs = harmonic_system("duffing", 3)
    lo, hi = 0.5, 0.52
    max_step = 0.2 * ContinuationSettings().ds0
    for engine in ("compiled", "python"):
        curve = continue_branch(Problem(hs), (lo, hi), stability=False, locate=False, max_step=max_step,
                                engine=engine)
        steps = np.diff(curve.omega) / (hi - lo)
        assert len(curve) > 1 / max_step
        assert steps[0] == pytest.approx(max_step, rel=1e-2), engine
        assert np.max(steps) <= max_step * 1.01, engine
