"""The exact subset DP: its limits (brute-force equality is in tests/test_properties.py)."""

from __future__ import annotations

import pytest
from helpers import uniform

from mrta_opt.errors import SolverError
from mrta_opt.result import Status
from mrta_opt.solvers import make
from mrta_opt.solvers.subset_dp import DP_MAX_SITES, estimated_seconds


def test_more_sites_than_it_takes_is_a_clear_error():
    with pytest.raises(SolverError, match=f"more than the {DP_MAX_SITES}"):
        make("subset-dp").solve(uniform(DP_MAX_SITES + 1, 0, n_robots=2))


def test_a_limit_it_cannot_meet_is_said_up_front():
    inst = uniform(18, 0, n_robots=8)
    assert estimated_seconds(18, 8) > 0.5
    res = make("subset-dp").solve(inst, time_limit=0.5)
    assert res.status is Status.TIME_LIMIT and res.solution is None
    assert "not started" in res.message and res.runtime_s < 0.5


def test_robots_beyond_the_sites_stay_home_with_idle_allowed():
    inst = uniform(3, 1, n_robots=6, budgets=[10, 10, 500, 10, 500, 10], allow_idle=True)
    res = make("subset-dp").solve(inst)
    assert res.status is Status.OPTIMAL
    used = [k for k, r in enumerate(res.solution.routes) if r]
    assert set(used) <= {2, 4}  # only the robots whose budget reaches the sites
