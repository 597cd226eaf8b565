"""Sphinx configuration of the qvsym API reference (built from the docstrings).

Build: ``sphinx-build -W -b html docs/api docs/api/_build`` (the ``docs`` extra); the test
suite builds it with warnings as errors (tests/test_docs.py).
"""

import os
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MPLBACKEND", "Agg")

_project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
project = "qvsym"
author = "The qvsym contributors"
copyright = "2026, The qvsym contributors"
release = version = _project["version"]

extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "numpydoc"]
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
autosummary_generate = False   # numpydoc loads autosummary; nothing here uses it, and its scan costs seconds
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = False
numpydoc_xref_param_type = False
suppress_warnings = ["ref.python"]
exclude_patterns = ["_build"]
html_theme = "furo"
html_title = f"qvsym {release} API reference"


_LONE_STAR = re.compile(r"(?<![*\\\w`])\*(?=\w)")


def _plain_bars(app, what, name, obj, options, lines):
    """Docstrings write |q| for magnitudes and (N, *B) for batch shapes, as in the equations;
    reST would read a substitution and an emphasis there. Before numpydoc and docutils see the
    text, the bar becomes U+2223 (one character, so simple tables keep their columns) and a
    lone star is escaped."""
    lines[:] = [_LONE_STAR.sub(r"\\*", line.replace("|", "\u2223")) for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _plain_bars, priority=100)
