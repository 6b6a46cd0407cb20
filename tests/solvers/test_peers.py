"""Peer solvers ``ortools-routing`` and ``pyvrp``: budgets after integer scaling, every robot used,
optimal on small instances, and a clear error when the optional extra is missing."""

from __future__ import annotations

import importlib.util
import sys

import numpy as np
import pytest
from helpers import euclidean, uniform

from mrta_opt import solve
from mrta_opt.errors import SolverError
from mrta_opt.result import Status
from mrta_opt.solvers.ortools_routing import scaled, scaled_budgets

HAS_PYVRP = importlib.util.find_spec("pyvrp") is not None
needs_pyvrp = pytest.mark.skipif(
    not HAS_PYVRP, reason="pyvrp is not installed (optional extra: pip install mrta-opt[peers])"
)
PEERS = ["ortools-routing", pytest.param("pyvrp", marks=needs_pyvrp)]


def test_scaling_is_conservative_for_budgets():
    length = np.array([[0.0, 1.0004, 2.0000000000001]])
    assert scaled(length, 1000, up=True).tolist() == [[0, 1001, 2000]]
    assert scaled(np.array([1.0004, 1.0006]), 1000).tolist() == [1000, 1001]
    assert scaled_budgets(np.array([3.9999, np.inf, 1e30]), 1000, cap=10**9) == [3999, 10**9, 10**9]


def test_pyvrp_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyvrp", None)  # makes `import pyvrp` fail
    with pytest.raises(SolverError, match=r"pyvrp: not installed; pip install mrta-opt\[peers\]"):
        solve(uniform(5, 0, n_robots=2), solver="pyvrp", time_limit=1)


@pytest.mark.parametrize("name", PEERS)
def test_every_robot_is_used_where_one_tour_would_be_cheapest(name):
    # a tight cluster far from the depot: min-sum with idle robots is one tour, but every robot
    # must serve a site
    rng = np.random.default_rng(0)
    pts = np.vstack([[0, 0], 50 + rng.uniform(0, 5, (8, 2))])
    inst = euclidean(pts, n_robots=3)
    res = solve(inst, solver=name, time_limit=1)
    assert res.status in (Status.FEASIBLE, Status.TIME_LIMIT) and all(res.solution.routes)
    idle = solve(inst.with_fleet(allow_idle=True), solver=name, time_limit=1)
    assert idle.solution.robots_used == 1 and idle.total_cost < res.total_cost


@pytest.mark.parametrize("name", PEERS)
def test_optimal_on_a_small_instance_with_a_binding_budget(name):
    inst = uniform(12, 0, n_robots=3, budgets=300)
    exact = solve(inst, solver="milp", time_limit=60)
    assert exact.status is Status.OPTIMAL
    res = solve(inst, solver=name, time_limit=1)
    assert res.total_cost == pytest.approx(exact.total_cost, rel=1e-3)
    assert max(res.metrics.route_lengths) <= 300 + 1e-9


@pytest.mark.parametrize("name", PEERS)
def test_budget_met_exactly_is_feasible(name):
    # the only solution: each robot goes out 1 and back (length 2 == budget)
    inst = euclidean([[0, 0], [1, 0], [-1, 0]], n_robots=2, budgets=2)
    res = solve(inst, solver=name, time_limit=1)
    assert res.status in (Status.FEASIBLE, Status.TIME_LIMIT) and res.total_cost == pytest.approx(4)


@pytest.mark.parametrize("name", PEERS)
def test_per_robot_budgets_and_service_times(name):
    inst = uniform(10, 3, n_robots=3, budgets=[400, 250, 300], service_times=[0] + [5] * 10)
    res = solve(inst, solver=name, time_limit=1)
    assert res.solution is not None
    assert all(
        L <= b + 1e-9 for L, b in zip(res.metrics.route_lengths, [400, 250, 300], strict=True)
    )


@needs_pyvrp
def test_pyvrp_with_iteration_limit_is_reproducible():
    inst = uniform(20, 1, n_robots=3, budgets=300)
    a = solve(inst, solver="pyvrp", seed=4, time_limit=30, max_iterations=200)
    b = solve(inst, solver="pyvrp", seed=4, time_limit=30, max_iterations=200)
    assert a.solution == b.solution


def test_ortools_rejects_a_bad_strategy():
    with pytest.raises(SolverError, match="first_solution"):
        solve(uniform(5, 0, n_robots=2), solver="ortools-routing", first_solution="NOPE")


def test_routing_status_in_words():
    """OR-Tools' numeric search status is told in words (issue 8: 'routing status 4')."""
    from mrta_opt.solvers.ortools_routing import routing_status

    assert routing_status(4) == "the time limit ran out before any solution was found"
    assert "unknown" in routing_status(42)
