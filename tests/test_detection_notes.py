"""A sign change of a test function that cannot be located is named in the curve's message
(issue 28: it was dropped without a word)."""

import pytest

import qvsym
import qvsym.hb.detection as detection
import qvsym.hb.location as location


def test_every_fold_is_located_and_nothing_noted_on_the_tutorial_case():
    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, stability=False)
    assert curve.message == "complete" and len([b for b in curve.bifurcations if b.kind == "fold"]) == 2


@pytest.mark.parametrize("engine", ["python", "auto"])
def test_a_fold_that_cannot_be_located_is_named_in_the_message(monkeypatch, engine):
    """The corrector is made to fail at every trial point of the location (as it can near a
    sharp turn): the two folds of the pyHarm tutorial case (1.617 and 1.863 rad/s at H = 3)
    are then missing from ``bifurcations`` and named, with where they are, in ``message``.
    The compiled core locates folds in one compiled call (qvsym.hb.location): made to fail too."""
    monkeypatch.setattr(detection, "_point_at", lambda *args, **kwargs: None)
    monkeypatch.setattr(location, "locate_root", lambda *args: (location.FAILED_ON_THE_WAY, 0.0, 0))
    curve = qvsym.frc("duffing", omega=(0.5, 2.5), harmonics=3, stability=False, engine=engine)
    assert not [b for b in curve.bifurcations if b.kind == "fold"]
    notes = [m for m in curve.message.split("; ") if m.startswith("a fold between w = ")]
    assert len(notes) == 2 and all("was not located (the corrector failed on the way)" in m for m in notes)
    lows = sorted(float(m.split("w = ")[1].split(" and")[0]) for m in notes)
    assert lows[0] == pytest.approx(1.6164, abs=0.05) and lows[1] == pytest.approx(1.8630, abs=0.05)
    assert curve.message.startswith("complete; ")
