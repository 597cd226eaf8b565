"""Sign changes of the multiplier test functions that are not bifurcation candidates by
themselves are decided before any search and counted in the curve's message (issue 29):
between Hill and monodromy multipliers (or next to unchecked ones), and Neimark-Sacker sign
changes where no complex pair crosses the unit circle."""

import logging
import re
from types import SimpleNamespace

import numpy as np
import pytest

import qvsym
import qvsym.hb.detection as detection

NS = detection._TESTS.index("neimark-sacker")


def _road_curve():
    log = logging.getLogger("qvsym.hb.frc")
    level = log.level
    log.setLevel(logging.ERROR)   # the H = 1 truncation warning is expected here
    try:
        return qvsym.frc("quarter-car-2dof", omega=(5.0, 90.0), harmonics=1)
    finally:
        log.setLevel(level)


def _dismissed(message):
    """(count, [(lo, hi), ...]) of the dismissed sign changes named in a curve's message."""
    count, spans = 0, []
    for note in message.split("; "):
        m = re.match(r"(\d+) (period-doubling|neimark-sacker)( and \S+)? test-function sign changes? .*dismissed", note)
        if m:
            count += int(m.group(1))
            spans += [tuple(sorted(map(float, s))) for s in re.findall(r"w ([-\d.e+]+)-([-\d.e+]+)", note)]
    return count, spans


def test_the_road_curve_at_h1_finds_the_same_bifurcations_and_counts_the_dismissed(monkeypatch):
    """Reference: the same curve with every sign change searched by Brent's method (the
    pre-check replaced by the identity, the path before issue 29's fix); each search is
    recorded with whether it located an accepted bifurcation."""
    searched = []
    locate, accept = detection._locate, detection._accept

    def spy(kind, problem, a, b, *args, **kwargs):
        p = locate(kind, problem, a, b, *args, **kwargs)
        if kind in ("period-doubling", "neimark-sacker"):
            searched.append((kind, tuple(sorted((a.lam, b.lam))), p is not None and accept(kind, p)))
        return p

    with monkeypatch.context() as m:
        m.setattr(detection, "_confirmed", lambda problem, points, steps, notes: steps)
        m.setattr(detection, "_locate", spy)
        reference = _road_curve()
    curve = _road_curve()
    assert [b.kind for b in curve.bifurcations] == [b.kind for b in reference.bifurcations]
    assert {b.kind for b in curve.bifurcations} >= {"fold", "neimark-sacker"}
    for got, ref in zip(curve.bifurcations, reference.bifurcations):
        assert got.omega == pytest.approx(ref.omega, rel=1e-9) and got.amplitude == pytest.approx(ref.amplitude, rel=1e-9)
    assert [(p.harmonic, round(p.omega, 9)) for p in curve.peaks] == [(p.harmonic, round(p.omega, 9)) for p in reference.peaks]
    assert np.array_equal(curve.stable, reference.stable)
    # what was dismissed is exactly what the reference searched in vain
    count, spans = _dismissed(curve.message)
    vain = sorted(span for _, span, found in searched if not found)
    assert count == len(spans) == len(vain) >= 1
    # the message prints 4 significant digits
    assert np.allclose(np.array(sorted(spans)), np.array(vain), rtol=1e-3, atol=0)
    kept = [note for note in curve.message.split("; ") if not _dismissed(note)[0]]
    assert "; ".join(kept) == reference.message
    assert _dismissed(reference.message)[0] == 0


def _point(lam, mu, how="monodromy"):
    return SimpleNamespace(lam=lam, mu=np.array(mu, dtype=complex), mu_method=how)


def test_a_neimark_sacker_sign_change_without_a_pair_crossing_the_circle_is_dismissed():
    """A real pair whose product crosses 1 (1.1 * 0.88 = 0.968 -> 1.15 * 0.9 = 1.035: a
    neutral saddle) flips the Neimark-Sacker test function; a complex pair of modulus
    0.98 -> 1.02 flips it too and is the one kept."""
    saddle = [_point(1.0, [1.1, 0.88, 0.1, 0.05]), _point(1.1, [1.15, 0.9, 0.1, 0.05])]
    pair = [_point(2.0, [0.98j, -0.98j, 0.5, 0.2]), _point(2.1, [1.02j, -1.02j, 0.5, 0.2])]
    for a, b in (saddle, pair):   # both are sign changes of the test function
        assert detection.multiplier_tests(a.mu)["neimark-sacker"] * detection.multiplier_tests(b.mu)["neimark-sacker"] < 0
    notes = []
    points = saddle + pair
    kept = detection._confirmed(SimpleNamespace(parameter=None), points, [(0, NS), (2, NS)], notes)
    assert kept == [(2, NS)]
    assert len(notes) == 1 and notes[0].startswith("1 neimark-sacker test-function sign change dismissed") \
        and "w 1-1.1" in notes[0]


def test_steps_between_hill_points_or_of_other_tests_are_left_alone():
    """Same method at both ends (Hill's two checked selections are one family) and a test
    that does not use multipliers: nothing is recomputed (no problem is needed) nor dismissed."""
    points = [_point(1.0, [0.98j, -0.98j, 0.5, 0.2], "hill"), _point(1.1, [1.02j, -1.02j, 0.5, 0.2], "hill-imaginary")]
    notes = []
    fold = detection._TESTS.index("fold")
    assert detection._confirmed(None, points, [(0, NS), (0, fold)], notes) == [(0, NS), (0, fold)]
    assert notes == []
    assert detection._mixed(_point(0, [1], "hill"), _point(0, [1], "monodromy-scipy"))
    assert detection._mixed(_point(0, [1], "monodromy"), _point(0, [1], "hill-unchecked"))
    assert not detection._mixed(_point(0, [1], "monodromy"), _point(0, [1], "monodromy-scipy"))


def test_a_step_whose_end_the_monodromy_cannot_integrate_is_dismissed_and_named(monkeypatch):
    """Monodromy at point 0, Hill at points 1 and 2: the step 0-1 is recomputed by monodromy
    (stubbed here: point 0 integrates, point 1 does not) and dismissed as not known; the
    Hill-Hill step 1-2, a complex pair crossing the circle, keeps Hill's multipliers and stays."""
    points = [_point(1.0, [0.98j, -0.98j, 0.5, 0.2], "monodromy"), _point(1.1, [1.01j, -1.01j, 0.5, 0.2], "hill"),
              _point(1.2, [0.99j, -0.99j, 0.5, 0.2], "hill")]
    for p in points:
        p.Q = np.zeros(2)
    asked = []

    def stub(system, Q, omega, params):
        asked.append(list(omega))
        return [SimpleNamespace(multipliers=points[0].mu), None]

    monkeypatch.setattr(detection, "monodromy_many", stub)
    problem = SimpleNamespace(parameter=None, system=None, omega_params=lambda lam: (lam, np.zeros(0)))
    notes = []
    assert detection._confirmed(problem, points, [(0, NS), (1, NS)], notes) == [(1, NS)]
    assert asked == [[1.0, 1.1]]
    assert len(notes) == 1 and "the monodromy integration fails at an end" in notes[0] and "w 1-1.1" in notes[0]
