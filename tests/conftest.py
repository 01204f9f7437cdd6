"""Fixtures for every test. The helper modules beside this file (``grid_cases``,
``reference_dijkstra``, ``plugin_dist``) import by name: pytest's ``pythonpath`` setting in
pyproject.toml puts ``tests/`` on the path."""

import pytest


@pytest.fixture(autouse=True)
def _fresh_registry():
    """Each test sees the installed plugins only (tests that add plugins build their own)."""
    from vegplan.registry import get_registry

    get_registry.cache_clear()
    yield
    get_registry.cache_clear()


@pytest.fixture
def out(tmp_path):
    """An output folder that does not exist yet (the benchmark tests' sweeps write there)."""
    return tmp_path / "out"
