"""The independent validator: it accepts a right solution and rejects every kind of wrong one."""

from __future__ import annotations

import math

import pytest
from helpers import euclidean

from mrta_opt.errors import ValidationError
from mrta_opt.solution import Solution, problems, validate

SQRT2 = math.sqrt(2)


def test_from_indices_costs_follow_the_matrix(square):
    sol = Solution.from_indices(square, [[1, 2], [3, 4]])
    # depot -> (1,1) -> (-1,1) -> depot: sqrt2 + 2 + sqrt2
    assert sol.route_costs == pytest.approx((2 + 2 * SQRT2, 2 + 2 * SQRT2))
    assert sol.total_cost == pytest.approx(4 + 4 * SQRT2)
    assert sol.routes == ((1, 2), (3, 4))  # matrix indices
    assert sol.node_id_routes(square) == [[2, 3], [4, 5]]  # file ids, 1-based
    assert validate(square, sol) is sol


def _sol(routes, costs=None, total=None):
    costs = tuple(costs) if costs is not None else tuple(0.0 for _ in routes)
    return Solution(tuple(map(tuple, routes)), costs, sum(costs) if total is None else total)


def _right(inst, id_routes):
    idx = [[inst.index_of(v) for v in r] for r in id_routes]
    good = Solution.from_indices(inst, idx)
    return good


def test_rejects_missing_site(square):
    sol = _right(square, [[2, 3], [4]])
    with pytest.raises(ValidationError, match="not served: 5"):
        validate(square, sol)


def test_rejects_duplicate_site(square):
    sol = _right(square, [[2, 3, 4], [4, 5]])
    with pytest.raises(ValidationError, match="site 4 is served twice"):
        validate(square, sol)


def test_rejects_route_over_budget():
    inst = euclidean([[0, 0], [1, 1], [-1, 1], [-1, -1], [1, -1]], n_robots=2, budgets=5.0)
    ok = _right(inst, [[2, 3], [4, 5]])  # each route 2 + 2*sqrt2 = 4.83
    assert problems(inst, ok) == []
    bad = _right(inst, [[2, 3, 4], [5]])  # 2*sqrt2 + 4 = 6.83 > 5
    with pytest.raises(ValidationError, match="route 0 has length .* over its budget 5"):
        validate(inst, bad)


def test_rejects_wrong_reported_costs(square):
    good = _right(square, [[2, 3], [4, 5]])
    wrong_route = Solution(
        good.routes, (good.route_costs[0] + 1, good.route_costs[1]), good.total_cost + 1
    )
    with pytest.raises(ValidationError, match="route 0 cost reported"):
        validate(square, wrong_route)
    wrong_total = Solution(good.routes, good.route_costs, good.total_cost * 0.9)
    with pytest.raises(ValidationError, match="total cost reported"):
        validate(square, wrong_total)


def test_rejects_idle_robot_unless_allowed(square):
    sol = _right(square, [[2, 3, 4, 5], []])
    with pytest.raises(ValidationError, match="robot 1 serves no site"):
        validate(square, sol)
    assert problems(square.with_fleet(allow_idle=True), sol) == []


def test_rejects_wrong_route_count_depot_and_unknown_nodes(square):
    assert any(
        "3 routes for 2 robots" in p for p in problems(square, _right(square, [[2], [3], [4, 5]]))
    )
    assert any(
        "visits the depot" in p for p in problems(square, _right(square, [[2, 3, 1], [4, 5]]))
    )
    unknown = _sol([[1, 2, 99], [3, 4]], costs=[0, 0])  # matrix indices: 99 is none
    assert any("visits 99, not a node index of 0..4" in p for p in problems(square, unknown))
    assert any("visits 1.0" in p for p in problems(square, _sol([[1.0], [2, 3, 4]])))


def test_service_time_counts_against_budget_not_cost():
    pts = [[0, 0], [3, 0], [0, 4]]
    inst = euclidean(pts, n_robots=1, budgets=13.0, service_times=[0, 1, 1])
    sol = _right(inst, [[2, 3]])  # cost 3 + 5 + 4 = 12, length 14
    assert sol.total_cost == pytest.approx(12)
    assert inst.route_length([1, 2]) == pytest.approx(14)
    with pytest.raises(ValidationError, match="over its budget"):
        validate(inst, sol)


def test_summary_counts_sites_in_words():
    from mrta_opt import solve

    inst = euclidean([[0, 0], [1, 0], [5, 5], [5, 6]], n_robots=2)
    res = solve(inst, "milp", seed=0)
    text = res.summary(inst)
    assert "robot 0: 1 site, cost" in text or "robot 1: 1 site, cost" in text
    assert "2 sites, cost" in text and "1 sites" not in text
