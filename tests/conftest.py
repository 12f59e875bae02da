"""Fixtures shared by the whole suite."""

import pytest


@pytest.fixture(scope="session")
def flow():
    """The stored flow set as noisekit sees it (checksum verified on load)."""
    from noisekit.study.flow import load_flow

    return load_flow()
