"""Shared fixtures: the presets are the canonical example systems of the test suite."""

import os

import numpy as np
import pytest

PRESET_NAMES = ["quarter-vehicle", "duffing", "quarter-car-2dof", "quarter-car-2dof-exciter", "half-car-4dof"]


@pytest.fixture(scope="session")
def _session_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("qvsym-cache")


@pytest.fixture(autouse=True)
def _isolated_cache(_session_cache, monkeypatch):
    """The test session gets its own cache (generated modules, compiled kernels and object
    code), so user-model generation is tested for real and never touches the developer's
    cache. It is shared by the tests of the session: a model's kernels compile once per run,
    not once per test. Tests of the cache itself (what is written, rebuilt, never written)
    point QVSYM_CACHE_DIR at a folder of their own."""
    monkeypatch.setenv("QVSYM_CACHE_DIR", str(_session_cache))
    monkeypatch.delenv("QVSYM_GENERATED", raising=False)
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
