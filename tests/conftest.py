"""Shared test fixtures: seeded random generators, and the loaded robots (loaded once per session)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator; every test that draws random numbers uses it (no global state)."""
    return np.random.default_rng(20221203)


@pytest.fixture(scope="session")
def ur5():
    import robots

    return robots.load("ur5")
