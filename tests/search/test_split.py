"""Prins' split: optimal against brute force over all cut points, budgets, fleet, idle robots."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from helpers import euclidean, uniform

from mrta_opt.search.split import giant_tour, split


def brute_force(inst, tour):
    """Cheapest cut of ``tour`` into consecutive routes, robot k taking the k-th piece."""
    n, m = len(tour), inst.n_robots
    best, best_routes = np.inf, []
    counts = range(1, m + 1) if inst.allow_idle else [m]
    for k in counts:
        for cuts in itertools.combinations(range(1, n), k - 1):
            b = [0, *cuts, n]
            routes = [list(tour[b[q] : b[q + 1]]) for q in range(k)] + [[]] * (m - k)
            if all(inst.route_length(r) <= inst.budgets[q] for q, r in enumerate(routes)):
                c = sum(inst.route_cost(r) for r in routes)
                if c < best:
                    best, best_routes = c, routes
    return best, best_routes


@pytest.mark.parametrize("seed", range(25))
def test_split_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    budgets = [None, 260, [300, 220, 260]][seed % 3]
    inst = uniform(9, seed, n_robots=3, budgets=budgets, allow_idle=seed % 4 == 0)
    tour = rng.permutation(inst.sites)
    value, routes = split(inst, tour)
    expected, _ = brute_force(inst, tour)
    if np.isinf(expected):
        assert np.isinf(value) and routes == []
        return
    assert value == pytest.approx(expected)
    assert len(routes) == 3
    assert giant_tour(routes).tolist() == tour.tolist()  # pieces in tour order
    assert sum(inst.route_cost(r) for r in routes) == pytest.approx(value)
    assert all(inst.route_length(r) <= inst.budgets[k] + 1e-9 for k, r in enumerate(routes))
    if not inst.allow_idle:
        assert all(routes)


def test_split_cuts_a_line_at_the_depot():
    # sites at x = -2, -1, 1, 2 around a depot at 0: the tour -2 -1 1 2 is cut between -1 and 1
    inst = euclidean([[0, 0], [-2, 0], [-1, 0], [1, 0], [2, 0]], n_robots=2)
    value, routes = split(inst, np.array([1, 2, 3, 4]))
    assert routes == [[1, 2], [3, 4]] and value == pytest.approx(8.0)


def test_split_respects_service_times_in_budgets():
    # route length counts service time: both sites on one robot would need 2 + 2 + 2 * 5 > 10
    inst = euclidean([[0, 0], [1, 0], [-1, 0]], n_robots=1, budgets=10, service_times=[0, 5, 5])
    value, routes = split(inst, np.array([1, 2]))
    assert np.isinf(value) and routes == []


def test_every_robot_gets_a_site_unless_idle_allowed():
    inst = euclidean([[0, 0], [1, 0], [1.1, 0]], n_robots=2)
    _, routes = split(inst, np.array([1, 2]))
    assert routes == [[1], [2]]
    _, routes = split(inst.with_fleet(allow_idle=True), np.array([1, 2]))
    assert routes == [[1, 2], []]


def test_no_feasible_split_is_infinite():
    inst = euclidean([[0, 0], [10, 0], [-10, 0], [0, 10]], n_robots=2, budgets=21)
    value, routes = split(inst, np.array([1, 2, 3]))
    assert np.isinf(value) and routes == []
