"""Fixtures for every test. The helper modules beside this file (``grid_cases``,
``reference_dijkstra``, ``plugin_dist``) import by name: pytest's ``pythonpath`` setting in
pyproject.toml puts ``tests/`` on the path.

Tests that take more than 5 s on their own are marked ``slow``: ``pytest -m "not slow"`` is the
quick loop while working; CI (``pytest``) runs every test and prints the 20 slowest."""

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
