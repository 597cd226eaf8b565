"""Every periodic solution at a frequency (qvsym.solutions) and complete response curves."""

from pathlib import Path

import numpy as np
import pytest

import qvsym
from qvsym.hb.stability import monodromy
from qvsym.model.catalog import load_model
from qvsym.steady_states.example import isola_model
from qvsym.steady_states.homotopy import solve_polynomial
from qvsym.steady_states.polynomial import polynomial_system

#: the isola model of issue 25: x'' + (0.12 - 0.4 x^2 + 0.2 x^4) x' + x + 0.1 x^3 = 0.04 cos(w t)
ISOLA = isola_model()
ROOT = Path(__file__).resolve().parents[1]


def test_the_command_line_model_file_is_the_example():
    assert load_model(str(ROOT / "docs" / "models" / "isola-damping.toml")).fingerprint == ISOLA.fingerprint


def duffing_amplitudes(m, c, k, k3, F, w):
    """The real positive roots A of the classical one-harmonic frequency-amplitude relation of
    m x'' + c x' + k x + k3 x^3 = F cos(w t): A^2 [(k - m w^2 + 3/4 k3 A^2)^2 + (c w)^2] = F^2,
    a cubic in z = A^2 (Nayfeh and Mook, Nonlinear Oscillations, 1979, section 4.1)."""
    D = k - m * w * w
    z = np.roots([9 / 16 * k3 ** 2, 1.5 * k3 * D, D * D + (c * w) ** 2, -F * F])
    z = z[(np.abs(z.imag) < 1e-10 * np.abs(z)) & (z.real > 0)].real
    return np.sort(np.sqrt(z))


@pytest.mark.parametrize("w, count", [(0.8, 1), (1.5, 3)])
def test_duffing_one_harmonic_against_the_cubic_with_every_path_accounted_for(w, count):
    params = dict(c=0.1, F=0.3)
    exact = duffing_amplitudes(1.0, 0.1, 1.0, 1.0, 0.3, w)
    assert len(exact) == count
    s = qvsym.solutions("duffing", w, harmonics=1, params=params)
    assert len(s) == count
    assert s.amplitudes().shape == (count, 2)
    np.testing.assert_allclose(s.amplitudes()[:, 1], exact, rtol=1e-10)
    ev = s.evidence
    # the Bezout number 3^3 of three cubic equations, each path ending somewhere
    assert ev.paths == 27 and ev.failed == 0
    assert ev.finite + ev.at_infinity == 27
    assert ev.real == count and ev.proven and s.status == 0
    assert ev.second_net_only == 0


def test_the_homotopy_finds_the_complex_solutions_too():
    # Q0 = 0 and the 2 x 2 cubic system in (a, b) has 9 = 3 x 3 solutions, of which the
    # cubic in A^2 gives 3 amplitudes (each with one phase): the other 6 are complex pairs.
    system = qvsym.harmonic_system(qvsym.load_model("duffing").with_params(c=0.1, F=0.3), 1)
    poly = polynomial_system(system, 1.5)
    hom = solve_polynomial(poly)
    assert hom.finite == 9 and hom.at_infinity == 18 and hom.failed == 0
    F, _ = poly.evaluate(hom.solutions)
    assert np.max(np.abs(F)) < 1e-10


@pytest.mark.parametrize("w", [0.5, 1.2, 3.0])
def test_duffing_root_count_is_the_same_at_every_frequency(w):
    # the number of isolated complex solutions is the same for all but finitely many w
    # (Sommese and Wampler 2005, theorem 7.1.1): a path misjudged at infinity would show as a
    # count that changes with w
    system = qvsym.harmonic_system(qvsym.load_model("duffing").with_params(c=0.1, F=0.3), 1)
    hom = solve_polynomial(polynomial_system(system, w))
    assert hom.finite == 9 and hom.failed == 0
    # every path of the run kept is accounted for; roots only a smaller perturbation found are
    # counted at infinity in it
    assert hom.finite - hom.other_runs + hom.at_infinity + hom.failed == 27


def independent_multistart(system, omega, starts=200, seed=11):
    """Plain Newton (no deflation) from a grid of amplitudes and phases of the first
    harmonic, written here apart from the library's multistart: the distinct solutions."""
    rng = np.random.default_rng(seed)
    lay = system.layout
    found = []
    for A in np.geomspace(0.01, 3.0, 20):
        for phase in np.linspace(0, 2 * np.pi, starts // 20, endpoint=False):
            Q = np.zeros(system.size)
            Q[lay.index(0, 1, "c")], Q[lay.index(0, 1, "s")] = A * np.cos(phase), A * np.sin(phase)
            Q[2 * 1 + 1:] = 0.01 * A * rng.normal(size=system.size - 3)
            for _ in range(60):
                R, J, _ = system.residual_jacobian(Q, omega)
                try:
                    dQ = np.linalg.solve(np.asarray(J, dtype=float), -np.asarray(R, dtype=float))
                except np.linalg.LinAlgError:
                    break
                Q = Q + dQ
                if not np.all(np.isfinite(Q)) or np.max(np.abs(Q)) > 100:
                    break
                if np.max(np.abs(dQ)) < 1e-12:
                    if not any(np.max(np.abs(Q - q)) < 1e-8 for q in found):
                        found.append(Q)
                    break
    return np.array(sorted(found, key=lambda q: lay.amplitudes(q)[1]))


@pytest.mark.slow
def test_isola_model_at_five_harmonics_against_an_independent_multistart():
    w = 1.05
    s = qvsym.solutions(ISOLA, w, harmonics=5)
    reference = independent_multistart(qvsym.harmonic_system(ISOLA, 5), w)
    assert len(reference) == 3          # the main response and the two of the isola
    assert len(s) == 3
    np.testing.assert_allclose(s.points, reference, atol=1e-9)
    # the stability of each against the monodromy matrix of the HB orbit (independent of Hill)
    system = qvsym.harmonic_system(ISOLA, 5)
    for q, stable in zip(s.points, s.stable):
        mu = monodromy(system, q, w)[0]
        assert bool(np.max(np.abs(mu)) < 1) == bool(stable)
    # the homotopy at H0 = 1 found all three (lifted); each of its 75 = 3 x 5 x 5 paths is counted
    ev = s.evidence
    assert ev.lifted == 3 and ev.paths == 75 and ev.real == 3
    assert ev.finite + ev.at_infinity + ev.failed == 75
    assert (s.status == 0) == ev.proven == (ev.failed == 0)


def test_aft_is_labelled_not_proven_complete():
    s = qvsym.solutions("duffing", 1.5, harmonics=3, params=dict(c=0.1, F=0.3), method="aft")
    assert not s.evidence.proven and "not proven complete" in s.message and s.status == 2
    closed = qvsym.solutions("duffing", 1.5, harmonics=3, params=dict(c=0.1, F=0.3))
    assert len(s) == len(closed) == 3
    np.testing.assert_allclose(s.points, closed.points, atol=1e-9)


def test_bad_frequency_is_one_clear_error():
    with pytest.raises(qvsym.InputError, match="positive frequency"):
        qvsym.solutions("duffing", -1.0, harmonics=1)


@pytest.mark.slow
def test_complete_frc_finds_the_isola_that_plain_continuation_misses():
    w = 1.05
    plain = qvsym.frc(ISOLA, (0.8, 1.3), harmonics=5)
    crossings = np.sum((plain.omega[:-1] - w) * (plain.omega[1:] - w) <= 0)
    assert crossings == 1           # the main curve has one solution at w
    result = qvsym.frc(ISOLA, (0.8, 1.3), harmonics=5, complete=True, samples=5)
    assert isinstance(result, qvsym.CompleteResponse)
    assert len(result.branches) == 2 and len(result.isolas) == 1
    isola = result.isolas[0]
    assert isola.closed and 0.8 < isola.omega.min() < w < isola.omega.max() < 1.3
    # it closes: its last point is back at its first
    assert np.max(np.abs(isola.Q[:, -1] - isola.Q[:, 0])) < 0.05 * np.max(np.abs(isola.Q))
    # at w it passes through the two large solutions of the independent multistart
    reference = independent_multistart(qvsym.harmonic_system(ISOLA, 5), w)
    for q in reference[1:]:
        assert np.min(np.max(np.abs(isola.Q - q[:, None]), axis=0)) < 0.02 * np.max(np.abs(q))
    rows = result.table()
    assert [r["kind"] for r in rows] == ["main", "isola"] and rows[1]["stable_part"]
    # the last round found nothing new; the refinement stopped by itself
    assert result.rounds >= 2 and len(result.samples) == len(result.counts)


def test_command_line_table_and_json(tmp_path, capsys):
    from qvsym.cli import main

    out = tmp_path / "s.json"
    code = main(["solutions", "duffing", "-w", "1.5", "-H", "1", "--set", "c=0.1", "--set", "F=0.3",
                 "--json", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "3 periodic solution(s)" in text and "27 paths" in text and "18 at infinity" in text
    import json

    data = json.loads(out.read_text())
    np.testing.assert_allclose(np.array(data["amplitudes"])[:, 1], duffing_amplitudes(1.0, 0.1, 1.0, 1.0, 0.3, 1.5),
                               rtol=1e-10)
    assert data["evidence"]["paths"] == 27 and data["success"]
    assert main(["solutions", "duffing", "-w", "0"]) == 2


def test_complete_response_figure_marks_the_isola(tmp_path):
    # a complete response assembled from the Duffing's curve (one branch, no isola) and a
    # closed branch flagged isola: the figure draws both, labels the isola, solid and dashed
    import matplotlib

    matplotlib.use("Agg")
    from qvsym.steady_states.complete import Branch, CompleteResponse, _as_branch

    curve = qvsym.frc(qvsym.load_model("duffing").with_params(c=0.1, F=0.3), (1.0, 2.0), harmonics=1)
    loop = _as_branch(curve, closed=True, isola=True)
    assert isinstance(loop, Branch) and loop.isola and len(loop) == len(curve)
    result = CompleteResponse([_as_branch(curve), loop], np.array([1.5]), np.array([3]), 1)
    ax = result.plot()
    labels = [line.get_label() for line in ax.get_lines()]
    assert any(lab.startswith("isola 1-2 rad/s") for lab in labels)
    assert {line.get_linestyle() for line in ax.get_lines()} == {"-", "--"}
    assert "rad/s" in ax.get_xlabel() and "(m)" in ax.get_ylabel()
    ax.figure.savefig(tmp_path / "complete.png")


def test_a_branch_traced_both_ways_is_joined_in_order():
    from qvsym.steady_states.complete import _joined

    model = qvsym.load_model("duffing").with_params(c=0.1, F=0.3)
    whole = qvsym.frc(model, (0.5, 2.5), harmonics=1)
    q = qvsym.solutions(model, 1.0, harmonics=1).points[0]
    up = qvsym.frc(model, (0.5, 2.5), harmonics=1, start=(q, 1.0), direction=1.0)
    down = qvsym.frc(model, (0.5, 2.5), harmonics=1, start=(q, 1.0), direction=-1.0)
    joined = _joined(down, up)
    assert len(joined) == len(up) + len(down) - 1
    assert joined.omega[0] == pytest.approx(0.5) and joined.omega[-1] == pytest.approx(2.5)
    # the same folds as the curve traced in one go, at the renumbered points
    folds = sorted(b.value for b in joined.bifurcations if b.kind == "fold")
    np.testing.assert_allclose(folds, sorted(b.value for b in whole.bifurcations if b.kind == "fold"), rtol=1e-8)
    for b in joined.bifurcations:
        assert abs(joined.omega[b.index] - b.value) < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("name", ["quarter-car-2dof", "quarter-car-2dof-exciter"])
def test_two_dof_cars_coexisting_solutions_against_a_long_multistart(name):
    # about 8 minutes each on a shared core: 729 homotopy paths at H0 = 1 (n = 2, degree 3),
    # the real solutions lifted through H = 2 to H = 3; the road car and the paper's exciter car
    model = qvsym.load_model(name)
    w, H = 10.0, 3
    s = qvsym.solutions(model, w, harmonics=H)
    ev = s.evidence
    assert ev.paths == 729 and ev.finite - ev.other_runs + ev.at_infinity + ev.failed == 729
    assert ev.failed == 0 and ev.lifted == ev.real == 3 and ev.proven
    system = qvsym.harmonic_system(model, H)
    rng = np.random.default_rng(5)
    lay = system.layout
    found = []
    for _ in range(600):   # plain Newton from random first harmonics of both coordinates
        Q = np.zeros(system.size)
        for i in range(2):
            A, phase = np.exp(rng.uniform(np.log(1e-3), np.log(0.5))), rng.uniform(0, 2 * np.pi)
            Q[lay.index(i, 1, "c")], Q[lay.index(i, 1, "s")] = A * np.cos(phase), A * np.sin(phase)
        for _ in range(80):
            R, J, _ = system.residual_jacobian(Q, w)
            try:
                dQ = np.linalg.solve(np.asarray(J, dtype=float), -np.asarray(R, dtype=float))
            except np.linalg.LinAlgError:
                break
            Q = Q + dQ
            if not np.all(np.isfinite(Q)) or np.max(np.abs(Q)) > 10:
                break
            if np.max(np.abs(dQ)) < 1e-13:
                if not any(np.max(np.abs(Q - q)) < 1e-9 for q in found):
                    found.append(Q)
                break
    reference = np.array(sorted(found, key=lambda q: lay.amplitudes(q)[1]))
    assert len(reference) == len(s) == 3
    np.testing.assert_allclose(s.points, reference, atol=1e-10)
    # the middle one of three on a folded branch is the saddle between two stable nodes
    assert list(s.stable) == [True, False, True]


def test_a_solution_only_the_second_net_found_means_not_proven(monkeypatch):
    # a homotopy that (wrongly) sent every path to infinity: the multistart still finds the
    # three solutions of the Duffing at 1.5 rad/s, and the result must say the homotopy was not
    # complete instead of claiming a proof
    from qvsym.steady_states import states
    from qvsym.steady_states.homotopy import HomotopySolve

    def blind(poly, seed=0):
        return HomotopySolve(paths=poly.bezout, solutions=np.zeros((poly.size, 0), complex),
                             singular=np.zeros((poly.size, 0), complex), at_infinity=poly.bezout, failed=0,
                             crossings=0, steps=0, gamma=1.0)

    monkeypatch.setattr(states, "solve_polynomial", blind)
    s = qvsym.solutions("duffing", 1.5, harmonics=1, params=dict(c=0.1, F=0.3))
    ev = s.evidence
    assert ev.failed == 0 and ev.second_net_only == len(s) == 3
    assert not ev.proven and s.status == 2
    assert "found only by the multistart" in s.message


def test_frc_complete_on_the_command_line_table_json_and_figure(tmp_path, capsys):
    # the Duffing of the tests above (c = 0.1, F = 0.3, H = 1) over 1-2 rad/s: its three
    # solutions at 1.5 rad/s (the cubic in A^2) all lie on the main curve, so the complete
    # response is that one branch and no isola
    import json

    from qvsym.cli import main

    out, fig = tmp_path / "c.json", tmp_path / "c.png"
    code = main(["frc", "duffing", "--set", "c=0.1", "--set", "F=0.3", "--omega", "1.0:2.0", "-H", "1",
                 "--complete", "--json", str(out), "--plot", str(fig)])
    assert code == 0
    text = capsys.readouterr().out
    assert "1 branch(es), 0 isola(s)" in text and "main" in text
    data = json.loads(out.read_text())
    assert len(data["branches"]) == 1 and data["table"][0]["kind"] == "main"
    assert data["status"] == 0 and max(data["counts"]) == 3
    amplitude = np.array(data["branches"][0]["harmonics"])[:, 1]
    exact = duffing_amplitudes(1.0, 0.1, 1.0, 1.0, 0.3, 1.5)
    omega = np.array(data["branches"][0]["omega"])
    # the main curve passes 1.5 rad/s three times, once through each root of the cubic
    crossings = np.flatnonzero(np.diff(np.sign(omega - 1.5)) != 0)
    assert len(crossings) == 3
    for i in crossings:
        f = (1.5 - omega[i]) / (omega[i + 1] - omega[i])
        a = amplitude[i] + f * (amplitude[i + 1] - amplitude[i])
        assert np.min(np.abs(exact - a)) < 1e-2 * a
    assert fig.stat().st_size > 0
    assert main(["frc", "duffing", "--omega", "1:2", "--complete", "--backbone"]) == 2


@pytest.mark.slow
def test_complete_parameter_continuation_finds_the_branch_plain_continuation_misses():
    # the isola model at 1.05 rad/s with the forcing F as the parameter: continuation from
    # F = 0.02 stays on the small response; every solution at the sampled F seeds the branch
    # of the large ones (the isola at F = 0.04), which folds at F about 0.0345
    plain = qvsym.continue_parameter(ISOLA, "F", (0.02, 0.06), 1.05, harmonics=3)
    result = qvsym.continue_parameter(ISOLA, "F", (0.02, 0.06), 1.05, harmonics=3, complete=True, samples=3)
    assert np.max(plain.amplitudes()[:, 1]) < 0.5
    rows = result.table()
    assert [r["kind"] for r in rows] == ["main", "branch"]
    fold = rows[1]["F_min"]
    assert 0.03 < fold < 0.04 and rows[1]["amplitude_min"] > 0.9
    # the branch passes F = 0.04 at the two large solutions that `solutions` finds there
    at = qvsym.solutions(ISOLA, 1.05, harmonics=3, params={"F": 0.04}, stability=False)
    large = at.points[at.amplitudes()[:, 1] > 0.9]
    assert len(large) == 2
    branch = result.branches[1]
    for q in large:
        assert np.min(np.max(np.abs(branch.Q - q[:, None]), axis=0)) < 0.05


def isola_exact_roots(w, k=1.0, k3=0.1, c0=0.12, c2=0.4, c4=0.2, F=0.04):
    """Every complex solution Q = (a0, a1, b1) of the one-harmonic balance of the isola model,
    x = a0 + a1 cos(w t) + b1 sin(w t), derived here by hand. The mean equation is
    a0 (k + k3 a0^2 + 3/2 k3 r) = 0 with r = a1^2 + b1^2 (the damping term is the derivative
    of a polynomial in x, of mean zero). On each branch (a0 = 0, or a0^2 = -(k + 3/2 k3 r) / k3)
    the first harmonic reads alpha a1 + beta b1 = F, alpha b1 - beta a1 = 0 with
    alpha = k - w^2 + k3 (3 a0^2 + 3/4 r) and beta = w (c0 - c2 (a0^2 + r/4)
    + c4 (a0^4 + 3/2 a0^2 r + r^2/8)), so a1 = F alpha / D, b1 = F beta / D with D = alpha^2 +
    beta^2, and r D = F^2: a quintic in r on each branch, 5 + 2 x 5 = 15 solutions."""
    from numpy.polynomial import polynomial as P

    out = []
    for a0sq in ([0.0], [-k / k3, -1.5]):          # a0^2 as a polynomial in r
        alpha = P.polyadd([k - w * w], P.polyadd(P.polymul([3 * k3], a0sq), [0, 0.75 * k3]))
        ceff = P.polyadd(P.polyadd([c0], P.polymul([-c2], P.polyadd(a0sq, [0, 0.25]))),
                         P.polymul([c4], P.polyadd(P.polyadd(P.polypow(a0sq, 2), P.polymul([0, 1.5], a0sq)),
                                                   [0, 0, 0.125])))
        beta = P.polymul([w], ceff)
        quintic = P.polysub(P.polymul([0, 1], P.polyadd(P.polypow(alpha, 2), P.polypow(beta, 2))), [F * F])
        slope = P.polyder(quintic)
        for r in P.polyroots(quintic):
            for _ in range(5):    # the roots span 1e-3 .. 1e5: Newton polishes the small ones
                r = r - P.polyval(r, quintic) / P.polyval(r, slope)
            a, b = P.polyval(r, alpha), P.polyval(r, beta)
            D = a * a + b * b
            a0 = np.sqrt(complex(P.polyval(r, a0sq)))
            for s in ((1, -1) if abs(a0) > 0 else (1,)):
                out.append([s * a0, F * a / D, F * b / D])
    return np.array(out).T


@pytest.mark.parametrize("w", [0.5, 0.85, 1.05, 1.2])
def test_isola_homotopy_finds_every_root_below_its_reach_and_nothing_else(w):
    # the isola model's balance has 15 finite roots (isola_exact_roots) for every w, most of
    # them huge complex ones near the points a1 = +-i b1 at infinity, where the coefficients'
    # round-off leaves clusters no endgame separates; the homotopy of the perturbed system
    # decides every one of its 75 paths and claims the roots below infinity_reach: exactly
    # those of the exact list, no more, the real ones equal to the independent multistart
    system = qvsym.harmonic_system(ISOLA, 1)
    poly = polynomial_system(system, w)
    hom = solve_polynomial(poly)
    assert hom.paths == 75 and hom.failed == 0
    assert hom.finite - hom.other_runs + hom.at_infinity == 75
    exact = isola_exact_roots(w)
    assert exact.shape == (3, 15)
    found = poly.scale * hom.solutions
    reach = poly.scale * hom.infinity_reach
    below = exact[:, np.max(np.abs(exact), axis=0) < reach]
    assert below.shape[1] >= 1 and found.shape[1] >= below.shape[1]
    # tolerance: the recovered coefficients are exact to about 1e-14, which moves a root of
    # scaled size 60 (|Q| = 2.7) by 3e-7 (Newton on the recovered system from the exact root)
    for q in below.T:      # every exact root below the reach is found
        assert np.min(np.max(np.abs(found - q[:, None]), axis=0)) < 1e-6 * max(1.0, np.max(np.abs(q)))
    for q in found.T:      # and everything found is an exact root
        assert np.min(np.max(np.abs(exact - q[:, None]), axis=0)) < 1e-6 * max(1.0, np.max(np.abs(q)))
    # the real solutions: those of the exact list (all small), and the independent plain-Newton
    # multistart finds no other (it may miss some: it proves nothing)
    real = (poly.scale * hom.real_solutions()).T
    exact_real = exact[:, np.max(np.abs(exact.imag), axis=0) < 1e-9].real.T
    assert len(real) == len(exact_real) == (3 if w == 1.05 else 1)
    np.testing.assert_allclose(real[np.argsort(real[:, 1])], exact_real[np.argsort(exact_real[:, 1])], atol=1e-7)
    for q in independent_multistart(system, w):
        assert np.min(np.max(np.abs(real - q[None, :]), axis=1)) < 1e-7   # recovered vs closed form: see above


def test_parameter_homotopy_reaches_every_frequency_with_every_path_accounted_for():
    # one total-degree solve at a complex w*, then the same 75 paths to each real frequency:
    # every path ends somewhere at every frequency, what is found is an exact root
    # (isola_exact_roots), every exact root below the reach is found, and the real ones are
    # those of the exact list
    from qvsym.steady_states.parameter import frequency_start, track_frequencies

    ws = [0.5, 0.85, 1.05, 1.2]
    start = frequency_start(qvsym.harmonic_system(ISOLA, 1), (0.5, 1.2))
    assert start.start.paths == 75 and start.start.failed == 0
    tracks = track_frequencies(start, ws)
    scale = tracks.family.scale
    for j, w in enumerate(ws):
        assert tracks.paths[j] == 75 and tracks.failed[j] == 0
        assert tracks.solutions[j].shape[1] + tracks.at_infinity[j] == 75
        exact = isola_exact_roots(w)
        found = scale * tracks.solutions[j]
        for q in found.T:
            assert np.min(np.max(np.abs(exact - q[:, None]), axis=0)) < 1e-6 * max(1.0, np.max(np.abs(q)))
        for q in exact[:, np.max(np.abs(exact), axis=0) < scale * tracks.infinity_reach[j]].T:
            assert np.min(np.max(np.abs(found - q[:, None]), axis=0)) < 1e-6 * max(1.0, np.max(np.abs(q)))
        assert tracks.real_solutions(j).shape[1] == (3 if w == 1.05 else 1)
