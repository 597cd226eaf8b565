"""Shared fixtures: the presets are the canonical example systems of the test suite."""

import os

import numpy as np
import pytest

PRESET_NAMES = ["quarter-vehicle", "duffing", "quarter-car-2dof", "quarter-car-2dof-exciter", "half-car-4dof"]


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    """Every test gets its own generated-module cache, so user-model generation is tested
    for real and never touches the developer's cache."""
    monkeypatch.setenv("QVSYM_CACHE_DIR", str(tmp_path_factory.mktemp("qvsym-cache")))
    monkeypatch.setenv("MPLBACKEND", "Agg")


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


@pytest.fixture(params=PRESET_NAMES)
def preset(request):
    import qvsym

    return qvsym.load_model(request.param)


def pytest_report_header(config):
    import qvsym

    return f"qvsym from {os.path.dirname(qvsym.__file__)}"
