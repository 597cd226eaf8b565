"""Two-parameter bifurcation loci (qvsym.locus.loci): augmented systems, continuation, special
points, the chart, the command line and the second-order generated modules.

Reference values and their provenance are listed in docs/references.md (section 5, test_loci.py).
"""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.errors import InputError
from qvsym.locus.augmented import (
    FoldProblem,
    LocusParameters,
    NeimarkSackerProblem,
    PeriodDoubling,
    PeriodDoublingProblem,
    bordered,
)
from qvsym.locus.loci import Locus, loci, point_on_locus
from qvsym.locus.regions import polygon_contains, regions
from qvsym.hb.stability import hill_multipliers, monodromy
from qvsym.hb.system import harmonic_system

REPO = Path(__file__).resolve().parent.parent
TWO_DOF = "quarter-car-2dof-exciter"  # exciter-driven 2-DOF quarter car (cs, me, ... of the exciter model)


@pytest.fixture(scope="module")
def qv_fold():
    """Fold locus of quarter-vehicle in (w, me), H = 3, from the curve at me = 1."""
    model = qvsym.load_model("quarter-vehicle")
    start = qvsym.frc(model.with_params(me=1.0), omega=(5.0, 14.0), harmonics=3, stability=False)
    return loci(model, omega=(5.0, 14.0), param={"me": (0.5, 2.5)}, kinds="fold", harmonics=3, start=start)


@pytest.fixture(scope="module")
def qv_pd():
    """Period-doubling (and fold) loci of quarter-vehicle (defaults) in (w, me), H = 5, from the
    low branch traced down at me = 5.5. (H = 5: Hill's test on a single curve and the odd-block
    condition of the locus agree to 1e-10 there; at H = 3 they differ by up to 3e-6 rad/s, the
    truncation of Hill's multiplier, which carries a small imaginary part near -1.)"""
    model = qvsym.load_model("quarter-vehicle")
    start = qvsym.frc(model, omega=(10.0, 20.0), harmonics=5, direction=-1)
    return loci(model, omega=(10.0, 20.0), param={"me": (2.0, 8.0)}, kinds=("fold", "pd"), harmonics=5,
                start=start)


@pytest.fixture(scope="module")
def two_dof_ns():
    """Neimark-Sacker locus of quarter-car-2dof in (w, cs) at me = 2, H = 3."""
    model = qvsym.load_model(TWO_DOF).with_params(cs=200.0, me=2.0)
    start = qvsym.frc(model, omega=(70.0, 83.0), harmonics=3)
    return loci(model, omega=(70.0, 83.0), param={"cs": (150.0, 260.0)}, kinds="ns", harmonics=3, start=start)


# ---------------------------------------------------------------------------- second order
@pytest.mark.parametrize("name,H,v", [("quarter-vehicle", 5, 1), ("quarter-vehicle", 6, 2), ("duffing", 1, 1),
                                      (TWO_DOF, 3, 1)])
def test_second_order_modules_equal_central_differences(name, H, v):
    from qvsym.codegen.loader import load_second_order

    hs = harmonic_system(name, H, v)
    so = load_second_order(hs.model, H, v)
    rng = np.random.default_rng(7)
    N, p, w = hs.size, hs.params, 9.3 if name != "duffing" else 1.3
    Q, u = 0.02 * rng.normal(size=N), rng.normal(size=N)
    JQu, Jwu, Jpu = so.jacobian_directional(Q, w, p, u)
    h = 1e-6

    def cd(f):
        return (np.asarray(f(Q + h * u)) - np.asarray(f(Q - h * u))) / (2 * h)

    for got, want in ((JQu, cd(lambda q: hs.jacobian(q, w)[0])), (Jwu, cd(lambda q: hs.jacobian(q, w)[1])),
                      (Jpu, cd(lambda q: hs.jacobian_params(q, w))),
                      (so.velocity_jacobian_directional(Q, w, p, u), cd(lambda q: hs.velocity_jacobian(q, w)))):
        assert np.max(np.abs(got - want)) <= 1e-7 * max(np.max(np.abs(want)), 1e-30)
    Dw, Dp = so.velocity_jacobian_derivatives(Q, w, p)
    hw = 1e-5
    want = (np.asarray(hs.velocity_jacobian(Q, w + hw)) - np.asarray(hs.velocity_jacobian(Q, w - hw))) / (2 * hw)
    assert np.max(np.abs(Dw - want)) <= 1e-7 * np.max(np.abs(want))
    for k in range(len(p)):
        dp = np.zeros(len(p))
        dp[k] = 1e-5 * abs(p[k])
        want = (np.asarray(hs.velocity_jacobian(Q, w, p + dp)) - np.asarray(hs.velocity_jacobian(Q, w, p - dp))) / \
            (2 * dp[k])
        assert np.max(np.abs(Dp[:, :, k] - want)) <= 1e-7 * max(np.max(np.abs(want)), 1e-12)
    # second derivatives commute: D_u J_Q v = D_v J_Q u; a batch of directions equals single calls
    vv = rng.normal(size=N)
    assert np.allclose(JQu @ vv, so.jacobian_directional(Q, w, p, vv)[0] @ u, rtol=1e-10,
                       atol=1e-12 * np.max(np.abs(JQu)))
    U = rng.normal(size=(N, 3))
    assert np.array_equal(so.jacobian_directional(Q[:, None], w, p, U)[0][..., 1],
                          so.jacobian_directional(Q, w, p, U[:, 1])[0])


def test_second_order_module_of_a_user_model_is_generated_into_the_cache_and_a_stale_one_rebuilt(tmp_path,
                                                                                                 monkeypatch):
    from qvsym.codegen.loader import load_second_order

    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path))
    model = qvsym.Model("duff-loci", ("x",), (("m", 1.0), ("c", 0.2), ("k", 1.0), ("k3", 0.5), ("F", 0.4)),
                        kinetic="m*x_dot**2/2", potential="k*x**2/2 + k3*x**4/4", dissipation="c*x_dot**2/2",
                        forces=(("x", "F*cos(w*t)"),))
    mod = load_second_order(model, 1)
    path = Path(mod.__file__)
    assert path.parent == tmp_path and mod.KIND == "second-order" and mod.HARMONICS == 1
    # d/dQ (J_Q u) of k3 x^3 at Q = 0 vanishes; at x = A cos: the (c1, c1) entry is 9/2 k3 A u_c1 ... check one
    # value against the single-harmonic Jacobian k + 3/4 k3 (3 A^2) in the c1 row: d/dA = 9/2 k3 A
    A = 0.3
    JQu = mod.jacobian_directional(np.array([0.0, A, 0.0]), 1.1, np.array(model.parameter_vector()),
                                   np.array([0.0, 1.0, 0.0]))[0]
    assert JQu[1, 1] == pytest.approx(9 / 2 * 0.5 * A, rel=1e-13)
    text = path.read_text().replace("GENERATOR_VERSION = 1", "GENERATOR_VERSION = 0")
    path.write_text(text)
    mod2 = load_second_order(model, 1)
    assert mod2.GENERATOR_VERSION == 1


# ---------------------------------------------------------------------------- augmented systems
def _fd_check(problem, Y, b, steps):
    G, GY, Gb = problem.evaluate(Y, b)
    for j in range(Y.size):
        e = np.zeros(Y.size)
        e[j] = steps[j]
        col = (problem.evaluate(Y + e, b)[0] - problem.evaluate(Y - e, b)[0]) / (2 * steps[j])
        assert np.allclose(GY[:, j], col, rtol=1e-5, atol=1e-6 * np.max(np.abs(GY))), j
    hb = steps[-1]
    col = (problem.evaluate(Y, b + hb)[0] - problem.evaluate(Y, b - hb)[0]) / (2 * hb)
    assert np.allclose(Gb, col, rtol=1e-5, atol=1e-6 * np.max(np.abs(Gb)))


@pytest.mark.parametrize("names,omega", [(("omega", "me"), None), (("c1", "me"), 9.0), (("omega", "k3"), None)])
def test_fold_and_period_doubling_jacobians_equal_central_differences(names, omega):
    hs = harmonic_system("quarter-vehicle", 3)
    space = LocusParameters(hs, names, omega)
    rng = np.random.default_rng(3)
    Q = np.zeros(hs.size)
    Q[hs.layout.index(0, 1, "c")] = 0.03
    Q += 0.003 * rng.normal(size=hs.size)
    a = 9.5 if names[0] == "omega" else 250.0
    b = {"me": 1.5, "k3": 7.2e6}[names[1]]
    Y = np.concatenate([Q, [a]])
    from qvsym.codegen.loader import load_second_order

    so = load_second_order(hs.model, 3)
    steps = np.concatenate([np.full(hs.size, 1e-7), [1e-6 * abs(a)], [1e-6 * abs(b)]])
    fold = FoldProblem(hs, names[1], omega, space=space, second=so).at(Y, b)
    _fd_check(fold, Y, b, steps)
    pd = PeriodDoublingProblem(hs, names[1], omega, space=space, second=so, doubling=PeriodDoubling.of(hs)).at(Y, b)
    _fd_check(pd, Y, b, steps)


@pytest.mark.parametrize("names,omega", [(("omega", "cs"), None), (("omega", "ms"), None), (("cs", "me"), 76.0)])
def test_neimark_sacker_jacobian_equals_central_differences(names, omega):
    from qvsym.codegen.loader import load_second_order

    hs = harmonic_system(qvsym.load_model(TWO_DOF).with_params(cs=200.0, me=2.0), 3)
    space = LocusParameters(hs, names, omega)
    rng = np.random.default_rng(5)
    Q = 1e-3 * rng.normal(size=hs.size)
    a = 76.0 if names[0] == "omega" else 200.0
    b = {"cs": 200.0, "ms": 365.0, "me": 2.0}[names[1]]
    Y = np.concatenate([Q, [a, 13.5]])
    so = load_second_order(hs.model, 3)
    problem = NeimarkSackerProblem(hs, names[1], omega, space=space, second=so).at(Y, b)
    steps = np.concatenate([np.full(hs.size, 1e-8), [1e-6 * abs(a), 1e-6], [1e-6 * abs(b)]])
    _fd_check(problem, Y, b, steps)


def test_bordered_system_vanishes_exactly_at_a_singular_matrix():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(6, 6))
    U, s, Vt = np.linalg.svd(A)
    s[-1] = 0.0
    S = U @ np.diag(s) @ Vt
    v, w, g = bordered(S, U[:, -1], Vt[-1])
    assert abs(g) < 1e-13 and np.allclose(S @ v, 0, atol=1e-12) and np.allclose(S.T @ w, 0, atol=1e-12)
    v, w, g = bordered(A, U[:, -1], Vt[-1])
    # g equals -sigma_min (up to sign) for the exact singular borders of the nearby singular matrix
    assert abs(abs(g) - np.linalg.svd(A, compute_uv=False)[-1]) < 1e-12


# ---------------------------------------------------------------------------- fold loci
@pytest.mark.parametrize("n", [5, pytest.param(20, marks=pytest.mark.slow)])
def test_folds_of_twenty_single_curves_lie_on_the_fold_locus(qv_fold, n):
    """20 frequency responses at me = 0.86 .. 2.4 (5 in the default run, all 20 with -m slow),
    traced down from 14 rad/s (which meets both folds where both are in the range): each fold
    located on the curve (a sign change of d w / ds) is on the locus to 1e-8 rad/s (the locus
    solved at that me)."""
    model = qvsym.load_model("quarter-vehicle")
    count = 0
    for me in np.linspace(0.86, 2.4, n):
        frc = qvsym.frc(model.with_params(me=me), omega=(5.0, 14.0), harmonics=3, stability=False, direction=-1)
        folds = [b.omega for b in frc.bifurcations if b.kind == "fold"]
        assert len(folds) == (2 if me < 1.78 else 1), (me, folds)  # the upper fold leaves at me = 1.79
        for wf in folds:
            w_locus, _ = point_on_locus(qv_fold, 0, me, near=wf)
            assert abs(w_locus - wf) < 1e-8, (me, wf, w_locus)
            count += 1
    assert count >= 1.5 * n  # 32 of 20 curves, 8 of 5


def test_fold_locus_has_its_cusp_and_ends_on_the_box(qv_fold):
    (c,) = qv_fold.loci
    assert qv_fold.status == 0 and c.status == 0 and not c.closed
    cusps = qv_fold.points_of_kind("cusp")
    assert len(cusps) == 1
    cusp = cusps[0]
    # the cusp lies between 0.80 (no folds) and 0.85 (two folds 0.01 apart) of test_edge_cases
    assert 0.80 < cusp.b < 0.85 and 7.0 < cusp.a < 8.0
    assert np.min(c.b) - 1e-4 < cusp.b <= np.min(c.b)  # the jump region begins there
    ends = qv_fold.points_of_kind("end")
    assert len(ends) == 2 and all("bound" in e.note for e in ends)
    assert {round(e.b, 12) for e in ends} | {round(e.a, 12) for e in ends} >= {2.5}
    # the bifurcating orbit has a Floquet multiplier +1 by Hill's method of the same H (to 1e-8)
    hs = harmonic_system("quarter-vehicle", 3)
    for j in (10, len(c) // 2, len(c) - 10):
        assert np.min(np.abs(hill_multipliers(hs.with_params(me=c.b[j]), c.Q[:, j], c.a[j]) - 1.0)) < 1e-8


def test_fold_locus_converges_to_the_monodromy_fold_as_harmonics_grow():
    """Independent check by the DOP853 monodromy matrix of the exact (shooting-refined) orbit at
    locus points: its multiplier is 1 up to the truncation of H, which falls with H (near a fold
    the multiplier moves as the square root of the distance in w, so a 1e-6 truncation shows as
    1e-3)."""
    model = qvsym.load_model("quarter-vehicle")
    gaps = {}
    for H in (3, 5):
        start = qvsym.frc(model.with_params(me=1.0), omega=(7.0, 10.0), harmonics=H, stability=False)
        r = loci(model, omega=(7.0, 10.0), param={"me": (0.8, 1.3)}, harmonics=H, start=start)
        (c,) = r.loci
        hs = harmonic_system(model, H)
        gaps[H] = []
        for near in (7.9, 8.6):  # the two folds at me = 1.2 (7.92 and 8.55 rad/s)
            w, Q = point_on_locus(r, 0, 1.2, near=near)
            mu = monodromy(hs.with_params(me=1.2), Q, w, refine=True)[0]
            gaps[H].append(float(np.min(np.abs(mu - 1.0))))
    assert max(gaps[3]) < 1e-2 and max(gaps[5]) < 2e-4
    assert all(g5 < 0.1 * g3 for g3, g5 in zip(gaps[3], gaps[5])), gaps


def test_duffing_single_harmonic_cusp_equals_the_discriminant_of_its_amplitude_relation():
    """x'' + 0.3 x' + x + x^3 = F cos(w t) with H = 1: the amplitude relation is the cubic
    G(z) = z ((k - m w^2 + 3/4 k3 z)^2 + (c w)^2) - F^2 in z = A^2. Its discriminant vanishes on
    the fold curve; the cusp is where the curve Disc(w, F) = 0 is singular."""
    import sympy as sp

    z, w, s = sp.symbols("z w s", positive=True)  # s = F^2
    m, c, k, k3 = 1, sp.Rational(3, 10), 1, 1
    G = z * ((k - m * w ** 2 + sp.Rational(3, 4) * k3 * z) ** 2 + (c * w) ** 2) - s
    disc = sp.discriminant(sp.Poly(G, z), z).as_expr()
    # singular point of the fold curve disc(w, s) = 0: d disc / ds = 0 (linear in s) gives s(w), then
    # disc(w, s(w)) = 0; keep the real root with s > 0 (the other is the softening mirror image)
    s_of_w = sp.solve(sp.diff(disc, s), s)[0]
    cusps = []
    for root in sp.real_roots(sp.Poly(sp.numer(sp.together(disc.subs(s, s_of_w))), w)):
        w_r = sp.N(root, 30)
        s_r = sp.N(s_of_w.subs(w, w_r), 30)
        if w_r > 0 and s_r > 0:
            assert abs(sp.N(sp.diff(disc, w).subs({w: w_r, s: s_r}))) < 1e-20  # the gradient vanishes too
            cusps.append((float(w_r), float(sp.sqrt(s_r))))
    assert len(set(cusps)) == 1
    w_c, F_c = cusps[0]
    # the triple root of the cubic there is the squared amplitude
    z_c = float(sp.solve(sp.diff(G, z, 2).subs(w, w_c), z)[0])
    r = loci("duffing", omega=(0.5, 3.0), param={"F": (0.2, 1.5)}, harmonics=1, start_values=[1.0])
    (cusp,) = r.points_of_kind("cusp")
    assert abs(cusp.a - w_c) < 1e-9 and abs(cusp.b - F_c) < 1e-9
    assert np.hypot(cusp.Q[1], cusp.Q[2]) ** 2 == pytest.approx(z_c, abs=1e-8)
    assert abs(cusp.Q[0]) < 1e-14  # odd nonlinearity: no DC


def test_fold_locus_in_two_model_parameters_at_a_fixed_frequency():
    """Duffing (H = 1) at w = 1.6 in (F, c): one fold locus through the cusp of E21 at fixed w
    (triple root of the amplitude cubic: c_c = (m w^2 - k) / (sqrt(3) w), z_c = 8 (m w^2 - k) /
    (9 k3), F_c = 3/4 k3 z_c^(3/2)), to 1e-9; the two folds of a single curve along F at
    c = 0.25 (qvsym.continue_parameter) lie on it to 1e-8."""
    r = loci("duffing", omega=1.6, param={"F": (0.2, 2.0), "c": (0.1, 0.7)}, harmonics=1, start_values=[0.3])
    assert r.status == 0 and r.parameters == ("F", "c") and len(r.of_kind("fold")) == 1
    m, k, k3, w = 1.0, 1.0, 1.0, 1.6
    c_c = (m * w**2 - k) / (np.sqrt(3.0) * w)
    F_c = 0.75 * k3 * (8 * (m * w**2 - k) / (9 * k3)) ** 1.5
    (cusp,) = r.points_of_kind("cusp")
    assert abs(cusp.a - F_c) < 1e-9 and abs(cusp.b - c_c) < 1e-9
    curve = qvsym.continue_parameter(qvsym.load_model("duffing").with_params(c=0.25), "F", (0.2, 2.0), omega=w,
                                     harmonics=1)
    folds = [b.value for b in curve.bifurcations if b.kind == "fold"]
    assert len(folds) == 2
    for F in folds:
        assert abs(point_on_locus(r, 0, 0.25, near=F)[0] - F) < 1e-8, (F, folds)


def test_fold_locus_of_the_two_dof_quarter_car():
    """quarter-car-2dof (cs = 200, me = 2): the body-resonance folds of single curves lie on the
    (w, me) fold locus; the jump region closes in a cusp at a smaller exciter."""
    model = qvsym.load_model(TWO_DOF).with_params(cs=200.0)
    start = qvsym.frc(model.with_params(me=2.0), omega=(6.0, 18.0), harmonics=3, stability=False)
    r = loci(model, omega=(6.0, 18.0), param={"me": (0.5, 2.2)}, harmonics=3, start=start)
    assert r.status == 0 and len(r.of_kind("fold")) == 1
    (cusp,) = r.points_of_kind("cusp")
    assert 0.5 < cusp.b < 2.0
    frc = qvsym.frc(model.with_params(me=1.5), omega=(6.0, 18.0), harmonics=3, stability=False)
    folds = [x.omega for x in frc.bifurcations if x.kind == "fold"]
    assert len(folds) == 2
    for wf in folds:
        assert abs(point_on_locus(r, 0, 1.5, near=wf)[0] - wf) < 1e-8


# ---------------------------------------------------------------------------- period doubling
@pytest.mark.parametrize("n", [5, pytest.param(20, marks=pytest.mark.slow)])
def test_period_doubling_points_of_twenty_single_curves_lie_on_the_locus(qv_pd, n):
    """20 frequency responses (low branch, traced down) at me = 2.6 .. 8 (5 in the default run,
    all 20 with -m slow): every period-doubling point located by Hill's multipliers along the
    curve is on the locus to 1e-8 rad/s."""
    model = qvsym.load_model("quarter-vehicle")
    (c,) = qv_pd.of_kind("period-doubling")
    count = 0
    for me in np.linspace(2.6, 8.0, n):
        frc = qvsym.frc(model.with_params(me=me), omega=(12.5, 20.0), harmonics=5, direction=-1)
        pds = [b.omega for b in frc.bifurcations if b.kind == "period-doubling"]
        assert len(pds) == 2, (me, pds)
        for wp in pds:
            assert abs(point_on_locus(qv_pd, qv_pd.loci.index(c), me, near=wp)[0] - wp) < 1e-8, (me, wp)
            count += 1
    assert count == 2 * n


def test_period_doubling_locus_has_a_multiplier_at_minus_one_and_its_tip(qv_pd):
    (c,) = qv_pd.of_kind("period-doubling")
    i = qv_pd.loci.index(c)
    hs = harmonic_system("quarter-vehicle", 5)
    for j in (5, len(c) // 3, len(c) - 5):  # independent: DOP853 monodromy of the shooting-refined orbit
        mu = monodromy(hs.with_params(me=c.b[j]), c.Q[:, j], c.a[j], refine=True)[0]
        assert np.min(np.abs(mu + 1.0)) < 1e-6, mu
    tips = [p for p in qv_pd.points if p.kind == "extremum" and p.locus == i]
    assert len(tips) == 1 and np.min(c.b) - 1e-4 < tips[0].b <= np.min(c.b)
    assert 2.0 < tips[0].b < 3.0  # the smallest exciter with period doubling at c1 = 250
    # at the default exciter the locus passes through the period doublings 14.3751 and 16.1413 rad/s
    # (regression values of docs/references.md, reproduced there by an independent script)
    for w in (14.3751, 16.1413):
        assert abs(point_on_locus(qv_pd, i, 5.5, near=w)[0] - w) < 1e-4
    assert c.inside is not None and [k for k, _ in qv_pd.regions()].count("period-doubling") == 1
    assert not qv_pd.points_of_kind("fold-flip")  # the period-2 region stays inside the jump region


@pytest.mark.slow  # ~50 s: two loci of a user model (generation of its modules included)
def test_fold_flip_points_where_a_mathieu_tongue_crosses_the_fold_locus(tmp_path_factory, monkeypatch):
    """No fold-flip point can exist in one DOF with velocity-only damping (Liouville: at a fold
    the second multiplier is exp(-c T/m) > 0, never -1). Two DOF: a Duffing oscillator x drives a
    mode y parametrically (g x y^2 / 2), so the orbit y = 0 period-doubles in a Mathieu tongue
    near w = 2 sqrt(kb), which crosses the Duffing fold locus. A fold-flip point is located on
    both loci (the odd-block determinant changes sign along the fold locus, det J_Q along the
    period-doubling locus) and reported once; each is singular for both conditions and lies on
    both loci (each solved at that F) to 1e-8. The Duffing cusp is that of the single-DOF
    relation (E21), because y = 0 decouples."""
    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    model = qvsym.Model("duffing-mathieu", ("x", "y"),
                        (("c", 0.3), ("k3", 1.0), ("kb", 0.64), ("cb", 0.02), ("g", 0.5), ("F", 1.0)),
                        kinetic="x_dot**2/2 + y_dot**2/2", potential="x**2/2 + k3*x**4/4 + kb*y**2/2 + g*x*y**2/2",
                        dissipation="c*x_dot**2/2 + cb*y_dot**2/2", forces=(("x", "F*cos(w*t)"),))
    r = loci(model, omega=(1.25, 1.45), param={"F": (0.33, 0.5)}, kinds=("fold", "pd"), harmonics=1,
             start_values=[0.45], max_step=0.05)
    flips = r.points_of_kind("fold-flip")
    assert len(flips) == 2
    (fold,) = [i for i, c in enumerate(r.loci) if c.kind == "fold"]
    pds = [i for i, c in enumerate(r.loci) if c.kind == "period-doubling"]  # both sides of the tongue
    hs = harmonic_system(model, 1)
    doubling = PeriodDoubling.of(hs)
    for p in flips:
        par = hs.with_params(F=p.b).params
        for A in (np.asarray(hs.jacobian(p.Q, p.a, par)[0]), doubling.odd_block(p.Q, p.a, par)[1]):
            sv = np.linalg.svd(A, compute_uv=False)
            assert sv[-1] < 1e-12 * sv[0]
        assert abs(point_on_locus(r, fold, p.b, near=p.a)[0] - p.a) < 1e-8
        gaps = [abs(point_on_locus(r, i, p.b, near=p.a)[0] - p.a) for i in pds
                if np.min(r.loci[i].b) <= p.b <= np.max(r.loci[i].b)]
        assert min(gaps) < 1e-8
    (cusp,) = r.points_of_kind("cusp")
    assert abs(cusp.a - 1.2930065371) < 1e-9 and abs(cusp.b - 0.3461436618) < 1e-9


def test_no_fold_flip_on_the_quarter_vehicle_by_liouville(qv_pd):
    """Along the fold locus of the single-DOF quarter vehicle the odd-block determinant keeps its
    sign (a multiplier -1 at a fold is impossible there), and no fold-flip point is reported."""
    hs = harmonic_system("quarter-vehicle", 5)
    doubling = PeriodDoubling.of(hs)
    (fold,) = qv_pd.of_kind("fold")
    signs = {np.linalg.slogdet(doubling.odd_block(fold.Q[:, j], fold.a[j], hs.with_params(me=fold.b[j]).params)[1])[0]
             for j in range(len(fold))}
    assert len(signs) == 1 and not qv_pd.points_of_kind("fold-flip")


# ---------------------------------------------------------------------------- Neimark-Sacker
def test_neimark_sacker_locus_of_the_two_dof_quarter_car(two_dof_ns):
    """The (w, cs) locus at me = 2 passes through the known points 75.468651 and 77.765143 rad/s
    at cs = 200; single curves at other cs have their NS points on it; the pair is on the unit
    circle at locus points (refined monodromy); the quasi-periodic window closes at a top cs."""
    r = two_dof_ns
    (c,) = r.of_kind("neimark-sacker")
    i = r.loci.index(c)
    for w in (75.468651, 77.765143):
        assert abs(point_on_locus(r, i, 200.0, near=w)[0] - w) < 1e-6
    model = qvsym.load_model(TWO_DOF).with_params(me=2.0)
    for cs in (170.0, 190.0, 205.0):
        frc = qvsym.frc(model.with_params(cs=cs), omega=(70.0, 83.0), harmonics=3)
        ns = [b.omega for b in frc.bifurcations if b.kind == "neimark-sacker"]
        assert len(ns) == 2, (cs, ns)
        for wn in ns:
            assert abs(point_on_locus(r, i, cs, near=wn)[0] - wn) < 1e-8
    (top,) = [p for p in r.points if p.kind == "extremum" and p.locus == i]
    assert 205.0 < top.b < 220.0 and 75.5 < top.a < 77.8
    hs = harmonic_system(model, 3)
    for j in (3, len(c) // 2, len(c) - 3):
        mu = monodromy(hs.with_params(cs=c.b[j]), c.Q[:, j], c.a[j], refine=True)[0]
        pair = mu[np.abs(mu.imag) > 1e-6]
        assert np.min(np.abs(np.abs(pair) - 1.0)) < 1e-5, mu
    assert np.all((c.kappa > 0) & (c.kappa < c.a / 2))


# ---------------------------------------------------------------------------- result, chart, CLI
def test_json_and_chart(qv_pd, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from qvsym.results import dumps

    data = json.loads(dumps(qv_pd.to_json()))
    assert data["parameters"] == ["omega", "me"] and data["success"] is True and data["status"] == 0
    assert {d["kind"] for d in data["loci"]} == {"fold", "period-doubling"}
    assert all(len(d["omega"]) == len(d["me"]) == d["points"] for d in data["loci"])
    assert {p["type"] for p in data["points"]} >= {"end", "extremum"}
    ax = qv_pd.plot()
    assert ax.get_xlabel() == "excitation frequency ω (rad/s)" and ax.get_ylabel() == "me (kg m)"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "period-2 (period-1 unstable, multiplier < -1)" in labels and "fold locus (jump)" in labels


def test_chart_with_a_map_underneath(qv_fold):
    """A (small) map over the same box drawn faded under the loci; a map over other axes is refused."""
    import matplotlib

    matplotlib.use("Agg")
    from qvsym.sweep.engine import Axis, SweepSpec, run_sweep

    (alo, ahi), (blo, bhi) = qv_fold.ranges
    spec = SweepSpec(model=qv_fold.model, x=Axis("omega", alo, ahi, 4), y=Axis("me", blo, bhi, 3),
                     quantity="amplitude", periods=20, steps_per_period=32, engine="numpy")
    overlay = run_sweep(spec, workers=1)
    ax = qv_fold.plot(overlay=overlay)
    assert ax.collections and 0 < ax.collections[0].get_alpha() < 1
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "fold locus (jump)" in labels and ax.get_xlim() == (alo, ahi)
    wrong = run_sweep(SweepSpec(model=qv_fold.model, x=Axis("me", blo, bhi, 2), y=Axis("omega", alo, ahi, 2),
                                quantity="amplitude", periods=20, steps_per_period=32, engine="numpy"), workers=1)
    with pytest.raises(InputError, match="overlay map must have x = omega and y = me"):
        qv_fold.plot(overlay=wrong)


def _chord(a, b, inside=None, kind="period-doubling", closed=False):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return Locus(kind, ("omega", "me"), a, b, np.zeros((1, a.size)), np.zeros(a.size), closed=closed, inside=inside)


def test_regions_are_the_faces_that_hold_the_inside_points():
    box = ((0.0, 1.0), (0.0, 1.0))
    # one chord from the bottom to the top edge: the side of the inside point, closed along the edge
    (kind, right), = regions([_chord([0.3, 0.4, 0.6], [0.0, 0.5, 1.0], (0.9, 0.5))], box)
    assert right[-2:].tolist() == [[1.0, 1.0], [1.0, 0.0]] and polygon_contains(right, 0.9, 0.5)
    (_, left), = regions([_chord([0.3, 0.4, 0.6], [0.0, 0.5, 1.0], (0.1, 0.5))], box)
    assert left[-2:].tolist() == [[0.0, 1.0], [0.0, 0.0]]
    # a U from the top edge to the top edge bounds its inside without a corner
    (_, u), = regions([_chord([0.2, 0.5, 0.8], [1.0, 0.2, 1.0], (0.5, 0.6))], box)
    assert u.shape == (3, 2)
    # two chords bound a strip (a tongue): the face between them, not the two half planes
    tongue = [_chord([0.3, 0.35, 0.4], [0.0, 0.5, 1.0], (0.5, 0.5)), _chord([0.7, 0.65, 0.6], [0.0, 0.5, 1.0],
                                                                          (0.5, 0.5))]
    (_, strip), = regions(tongue, box)
    assert polygon_contains(strip, 0.5, 0.5) and not polygon_contains(strip, 0.1, 0.5) and \
        not polygon_contains(strip, 0.9, 0.5)
    # a closed locus is its own region; a locus that ends inside the box bounds nothing; kinds apart
    loop = _chord([0.4, 0.6, 0.5, 0.4], [0.4, 0.4, 0.6, 0.4], kind="neimark-sacker", closed=True)
    loose = _chord([0.3, 0.4], [0.0, 0.5], (0.9, 0.5), kind="fold")
    assert [k for k, _ in regions([loop, loose] + tongue, box)] == ["neimark-sacker", "period-doubling"]


def test_cli_loci_writes_json_and_plot(tmp_path, capsys):
    import matplotlib

    matplotlib.use("Agg")
    from qvsym.cli import main

    out, fig = tmp_path / "loci.json", tmp_path / "loci.png"
    code = main(["loci", "duffing", "--omega", "0.5:3", "--param", "F=0.2:1.5", "-H", "1", "--start-values", "1",
                 "--json", str(out), "--plot", str(fig)])
    assert code == 0
    data = json.loads(out.read_text())
    assert [p["type"] for p in data["points"]].count("cusp") == 1 and fig.stat().st_size > 1000
    assert data["loci"][0]["F"][0] == pytest.approx(1.5) and "cusp" in capsys.readouterr().out
    assert main(["loci", "duffing", "--omega", "0.5:3", "--param", "F=0.2:1.5", "--json", str(out)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err


@pytest.mark.parametrize("argv,fragment", [
    (["--omega", "3:1", "--param", "me=1:2"], "upper bound"),
    (["--omega", "5:10", "--param", "mass=1:2"], "unknown parameter 'mass'"),
    (["--omega", "5:10", "--param", "me=1:2", "--kinds", "hopf"], "unknown kind of locus"),
    (["--omega", "5:10", "--param", "me"], "write NAME=LO:HI"),
    (["--omega", "9", "--param", "me=1:2"], "two parameters"),
    (["--omega", "5:10", "--param", "me=1:2", "--param", "me=2:3"], "given twice"),
    (["--omega", "5:10", "--param", "me=1:2", "--map", "4,3"], "give --plot FILE too"),
    (["--omega", "5:10", "--param", "me=1:2", "--map", "4x3", "--plot", "x.png"], "write NX,NY"),
    (["--omega", "5:10", "--param", "me=1:2", "--map", "1,3", "--plot", "x.png"], "at least 2 points"),
])
def test_cli_bad_input_is_one_line_and_exit_2(argv, fragment, capsys):
    from qvsym.cli import main

    assert main(["loci", "quarter-vehicle", *argv]) == 2
    err = capsys.readouterr().err
    assert fragment in err and len(err.strip().splitlines()) == 1, err


def test_bad_python_input(tmp_path, monkeypatch):
    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path))
    with pytest.raises(InputError, match="unknown kind"):
        loci("duffing", (0.5, 2.0), {"F": (0.2, 1.0)}, kinds="hopf")
    with pytest.raises(InputError, match="must be finite with lo < hi"):
        loci("duffing", (0.5, 2.0), {"F": (1.0, 0.2)})
    with pytest.raises(InputError, match="start curve must run along omega"):
        c = qvsym.continue_parameter("duffing", "F", (0.2, 1.0), omega=1.2, harmonics=1)
        loci("duffing", (0.5, 2.0), {"F": (0.2, 1.0)}, harmonics=1, start=c)
    model = qvsym.Model("stop-loci", ("x",), (("m", 1.0), ("c", 0.1), ("F", 0.3)), kinetic="m*x_dot**2/2",
                        potential="x**2/2", dissipation="c*x_dot**2/2", forces=(("x", "F*cos(w*t) - Max(x, 0)"),))
    with pytest.raises(qvsym.GenerationError, match="method='aft'"):
        loci(model, (0.5, 2.0), {"F": (0.2, 1.0)}, harmonics=1)


def test_loci_of_a_preset_import_no_sympy():
    code = ("import sys, qvsym\n"
            "qvsym.loci('quarter-vehicle', omega=(12.5, 20.0), param={'me': (5.0, 6.0)}, harmonics=3,"
            " start_values=[5.5], kinds=('fold', 'pd'))\n"
            "print(sorted(m for m in sys.modules if m == 'sympy' or m.startswith('sympy.')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO / "tests",
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
