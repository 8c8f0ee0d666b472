"""Shared test fixtures."""

import pytest


@pytest.fixture(scope="session")
def fmu_cache_dir(tmp_path_factory: pytest.TempPathFactory):
    """One unit cache for the whole test session: each toy unit is compiled once."""
    return tmp_path_factory.mktemp("fmu-cache")
