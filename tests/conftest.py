"""Shared fixtures."""

from __future__ import annotations

import pytest
from helpers import euclidean

from mrta_opt.instance import Instance


@pytest.fixture
def square() -> Instance:
    """Depot at the origin, four sites on the corners of the square [-1, 1]^2, two robots."""
    return euclidean([[0, 0], [1, 1], [-1, 1], [-1, -1], [1, -1]], n_robots=2)
