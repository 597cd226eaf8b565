"""Shared fixtures: the presets are the canonical example systems of the test suite."""

import os
import sys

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


DRIFT_TEST = "test_every_committed_module_is_regenerated_byte_for_byte_under_two_hash_seeds"


def pytest_collection_finish(session):
    """When the drift test is to run, regenerate generated/ for it in the background from the
    start (about a CPU-minute of SymPy on the core the serial suite leaves idle). Not in a
    pytest-xdist worker: every worker collects every test, and the other worker already keeps
    the second core busy; there the drift test regenerates when it runs (tests/regeneration.py)."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    if not session.config.option.collectonly and any(item.name == DRIFT_TEST for item in session.items):
        import regeneration

        regeneration.start_in_background()


def pytest_sessionfinish(session):
    regeneration = sys.modules.get("regeneration")
    if regeneration is not None:
        regeneration.stop_background()


def pytest_runtest_teardown(item):
    regeneration = sys.modules.get("regeneration")
    if regeneration is not None:
        regeneration.advance_background()
