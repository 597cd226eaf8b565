"""The route section of `qvsym reproduce` (qvsym/studies/paper_route.py): NS points, the torus
between them and Newmark runs from rest labelled by their Poincare sets."""

import json

import numpy as np
import pytest

from qvsym.studies.paper_route import _label


def test_label_tells_a_cycle_a_circle_and_a_drift():
    k = np.arange(400)
    cycle = np.vstack([np.cos(2 * np.pi * k / 3), np.sin(2 * np.pi * k / 3)])
    assert _label(cycle) == ("period-3", None)
    rho = (np.sqrt(5) - 1) / 2 - 0.5            # 0.118..., irrational
    circle = np.vstack([np.cos(2 * np.pi * rho * k), 0.5 * np.sin(2 * np.pi * rho * k)])
    label, measured = _label(circle)
    assert label == "torus" and measured == pytest.approx(rho, abs=2e-3)   # mean step on an ellipse
    spiral = circle * np.exp(-k / 200.0)
    assert _label(spiral)[0] == "unsettled"
    assert _label(np.full((2, 50), np.nan))[0] == "unbounded"


@pytest.mark.slow
def test_route_section_in_the_quick_report(tmp_path):
    from qvsym.studies.examples import NEIMARK_SACKER_EXAMPLE as NS
    from qvsym.studies.reproduce import reproduce

    rep = reproduce(tmp_path, quick=True, progress=False, sections=["route"])
    md = (tmp_path / "report.md").read_text()
    assert "section failed" not in md.lower() and "route_torus" in md
    assert (tmp_path / "figures" / "route_torus.png").stat().st_size > 5000
    data = json.loads(next(tmp_path.rglob("route_torus.json")).read_text())
    runs = {r["omega"]: r for r in data["runs"]}
    assert runs[74.5]["motion"] == runs[78.5]["motion"] == "period-1"
    # between the NS points (and above the subcritical upper one, up to 77.77) the torus
    torus = data["torus"]
    for w in (75.8, 76.4, 77.0, 77.5):
        assert runs[w]["motion"] == "torus"
        rho = np.interp(w, torus["omega"], torus["rotation_number"])
        assert abs(runs[w]["rotation_number"] - rho) < 1e-3
    # the section spread of zs against the long DOP853 runs of the example
    for w in (75.8, 77.0):
        assert runs[w]["spread_zs"] == pytest.approx(NS["torus_spread_zs"][w], rel=2e-2)
    assert rep.sections[0].error is None
