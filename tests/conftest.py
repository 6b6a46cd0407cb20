"""Shared fixtures, and hypothesis's profile."""

from __future__ import annotations

import os

import pytest
from helpers import euclidean
from hypothesis import settings

from mrta_opt.instance import Instance

# CI draws the same examples at every run (HYPOTHESIS_PROFILE=ci, set by .ci/run): a submission
# is judged by its own change, not by a random draw; a plain run draws new examples each time
# (and keeps the ones that failed in .hypothesis/, to draw them first next time)
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def square() -> Instance:
    """Depot at the origin, four sites on the corners of the square [-1, 1]^2, two robots."""
    return euclidean([[0, 0], [1, 1], [-1, 1], [-1, -1], [1, -1]], n_robots=2)
