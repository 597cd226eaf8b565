"""Fresh-start bifurcation diagrams on the sweep engine: same points as the direct path,
checkpointed and resumable."""

import json

import numpy as np

from qvsym.cli import main
from qvsym.dynamics.diagram import bifurcation_diagram
from qvsym.sweep.diagram import sweep_diagram


def test_sweep_engine_diagram_equals_the_direct_fresh_diagram_and_resumes(tmp_path):
    a = sweep_diagram("quarter-vehicle", "omega", 13.0, 17.0, 9, transient=150, samples=32, workers=1,
                      store=tmp_path / "store", chunk_size=3)
    b = bifurcation_diagram("quarter-vehicle", "omega", np.linspace(13.0, 17.0, 9), carry=False, transient=150,
                            samples=32)
    assert all(np.array_equal(x, y) for x, y in zip(a.poincare, b.poincare))
    assert list(a.period) == list(b.period) and 2 in list(a.period)      # the period-2 window of the defaults
    assert a.extra["computed"] == 3 and a.extra["reused"] == 0
    again = sweep_diagram("quarter-vehicle", "omega", 13.0, 17.0, 9, transient=150, samples=32, workers=1,
                          store=tmp_path / "store", chunk_size=3)
    assert again.extra["computed"] == 0 and again.extra["reused"] == 3
    assert all(np.array_equal(x, y) for x, y in zip(a.poincare, again.poincare))


def test_cli_store_needs_fresh(tmp_path, capsys):
    code = main(["bifurcation", "quarter-vehicle", "--range", "13:17:5", "--store", str(tmp_path / "s")])
    assert code == 2 and "--fresh" in capsys.readouterr().err
    out = tmp_path / "b.json"
    code = main(["bifurcation", "quarter-vehicle", "--range", "13:17:5", "--fresh", "--store", str(tmp_path / "s"),
                 "--transient", "100", "--samples", "16", "--workers", "1", "--json", str(out), "--quiet"])
    assert code == 0
    data = json.loads(out.read_text())
    assert len(data["values"]) == 5 and len(data["poincare"][0]) == 16


def test_study_of_bifurcation_diagrams_on_the_sweep_engine_resumes(tmp_path, capsys):
    argv = ["study", "quarter-vehicle", "--vary", "c1=250,400", "--kind", "bifurcation", "--omega", "13:17",
            "--points", "6", "--store", str(tmp_path / "st"), "--workers", "1", "--json", str(tmp_path / "s.json"),
            "--quiet", "--force"]
    assert main(argv) == 0
    first = json.loads((tmp_path / "s.json").read_text())
    assert sorted(p.name for p in (tmp_path / "st").iterdir()) == ["c1=250", "c1=400"]
    assert main(argv) == 0   # resumed from the store: the same result
    assert json.loads((tmp_path / "s.json").read_text()) == first
    assert len(first["members"]) == 2 and len(first["members"][0]["values"]) == 6
    assert main(["study", "quarter-vehicle", "--vary", "c1=250", "--store", str(tmp_path / "x")]) == 2
