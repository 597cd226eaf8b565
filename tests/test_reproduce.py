"""`qvsym reproduce --quick`: every section and figure exists, the phenomena table is filled."""

import re

import pytest

from qvsym.cli import main
from qvsym.studies.reproduce import SECTIONS


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    code = main(["reproduce", "--out", str(out), "--quick", "--quiet"])
    return out, code


def test_quick_report_has_every_section_and_figure(report):
    out, code = report
    assert code == 0
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    assert "section failed" not in md.lower()
    headings = re.findall(r"^## (.+)$", md, flags=re.M)
    assert len(headings) == len(SECTIONS) + 1  # + the phenomena table
    figures = re.findall(r"!\[[^\]]*\]\(figures/([^)]+)\.png\)", md)
    assert len(figures) >= 12
    for stem in figures:
        assert (out / "figures" / f"{stem}.png").stat().st_size > 5000
        assert (out / "figures" / f"{stem}.pdf").stat().st_size > 5000
    assert html.count("data:image/png;base64,") == len(figures)
    assert "model section is lost" in md and "reconstruction" in md


def test_quick_report_lists_the_papers_phenomena(report):
    out, _ = report
    md = (out / "report.md").read_text()
    table = md.split("## Phenomena found", 1)[1]
    rows = [r for r in table.splitlines() if r.startswith("| ") and not r.startswith("| phenomenon")]
    assert len(rows) >= 8
    text = table.lower()
    for phenomenon in ("multi-valued hardening resonance with jumps", "super-harmonic resonance",
                       "period-doubling", "quasi-periodic", "ihbm verified by newmark", "coexisting"):
        assert phenomenon in text, phenomenon
