"""What the package ships besides code: the API reference builds cleanly from the docstrings,
and LICENSE, CITATION.cff and CHANGELOG.md agree with pyproject.toml."""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]


def test_api_reference_builds_with_warnings_as_errors(tmp_path):
    pytest.importorskip("sphinx")
    pytest.importorskip("numpydoc")
    out = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                          str(REPO / "docs" / "api"), str(tmp_path / "html")],
                         capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-4000:]
    page = (tmp_path / "html" / "hb.html").read_text()
    for name in ("Curve", "to_dataframe", "Bifurcation", "converged", "frc"):
        assert name in page
    assert "load_model" in (tmp_path / "html" / "model.html").read_text()


def test_license_is_the_mit_license_pyproject_declares():
    assert PROJECT["license"]["text"] == "MIT"
    text = (REPO / "LICENSE").read_text()
    assert text.startswith("MIT License") and "Permission is hereby granted, free of charge" in text


def test_citation_agrees_with_pyproject():
    text = (REPO / "CITATION.cff").read_text()
    fields = dict(re.findall(r"^([a-z-]+): \"?([^\"\n]*)\"?$", text, flags=re.M))
    assert fields["cff-version"] == "1.2.0"
    assert fields["title"] == PROJECT["name"]
    assert fields["version"] == PROJECT["version"]
    assert fields["license"] == PROJECT["license"]["text"]
    assert fields["abstract"] == PROJECT["description"]
    assert "authors:" in text and PROJECT["authors"][0]["name"] in text


def test_changelog_has_an_entry_for_the_current_version():
    text = (REPO / "CHANGELOG.md").read_text()
    assert text.startswith("# Changelog")
    assert f"## [{PROJECT['version']}]" in text and "## [Unreleased]" in text


def test_every_extra_of_the_readme_exists():
    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert {"test", "docs", "notebooks", "dask", "bench"} <= set(extras)
    assert any(d.startswith("nbconvert") for d in extras["notebooks"])
    assert any(d.startswith("jupyterlab") for d in extras["notebooks"])
    for d in extras["docs"]:   # the test suite builds the docs, so it installs what they need
        assert d in extras["test"]
