"""Chained Lin-Kernighan on one route (:mod:`mrta_opt.search.tsp`): TSPLIB optima, properties,
and what ``cluster-ls`` does with it."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import mrta_opt
from mrta_opt.generate import paper_instance
from mrta_opt.instance import Instance
from mrta_opt.search.tsp import (
    TourImprover,
    improve_route,
    improve_routes,
    load_kernel,
    worth_polishing,
)

TSPLIB = Path(__file__).resolve().parents[1] / "data" / "tsplib"


@pytest.fixture(scope="module", autouse=True)
def kernel_loaded():
    load_kernel()


def tour_cost(cost: np.ndarray, depot: int, route) -> float:
    r = [depot, *route, depot]
    return float(sum(cost[a, b] for a, b in zip(r, r[1:], strict=False)))


def euclidean(n: int, seed: int) -> np.ndarray:
    xy = np.random.default_rng(seed).uniform(0, 100, (n, 2))
    return np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))


OPTIMA = {
    r["name"]: float(r["optimal_tour_length"]) for r in csv.DictReader(open(TSPLIB / "optima.csv"))
}


@pytest.mark.parametrize(
    "name", ["eil51", "berlin52", "st70", "eil76", "pr76", "kroA100", "eil101", "ch150", "a280"]
)
def test_reaches_the_tsplib_optimum(name):
    # from the file's order, seed 0; the proven optima of TSPLIB (tests/data/tsplib/optima.csv)
    inst = mrta_opt.load_instance(TSPLIB / f"{name}.tsp", robots=1)
    route = improve_route(inst.cost, list(inst.sites), inst.depot, kicks=3000, seed=0)
    assert sorted(route) == list(inst.sites)
    assert tour_cost(inst.cost, inst.depot, route) == pytest.approx(OPTIMA[name], abs=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_a_permutation_never_costlier_and_seeded(seed):
    cost = euclidean(120, seed)
    start = list(np.random.default_rng(seed).permutation(np.arange(1, 120)))
    a = improve_route(cost, start, 0, kicks=300, seed=seed)
    b = improve_route(cost, start, 0, kicks=300, seed=seed)
    assert a == b
    assert sorted(a) == list(range(1, 120))
    assert tour_cost(cost, 0, a) < tour_cost(cost, 0, start)
    imp = TourImprover(cost, start, 0, seed=seed)
    costs = [imp.run(0)] + [imp.run(50) for _ in range(6)]
    # kicks never lose ground
    assert all(x >= y - 1e-9 for x, y in zip(costs, costs[1:], strict=False))
    assert costs[-1] == pytest.approx(tour_cost(cost, 0, imp.route))


@pytest.mark.parametrize("n", [8, 9, 13, 400])
def test_the_kicks_keep_the_cost_exact_at_every_size(n):
    # a kick is written whichever of its three forms moves the fewest nodes, and tiny tours
    # make its walks meet: the cost carried from kick to kick must still be the tour's own
    cost = euclidean(n, n)
    start = list(range(1, n))
    imp = TourImprover(cost, start, 0, seed=3)
    for _ in range(5):
        c = imp.run(200)
        assert sorted(imp.route) == start
        assert c == pytest.approx(tour_cost(cost, 0, imp.route), abs=1e-9)


def test_the_depot_anywhere_and_the_route_returned_from_it():
    cost = euclidean(40, 3)
    depot = 17
    sites = [v for v in range(40) if v != depot]
    route = improve_route(cost, sites, depot, kicks=200)
    assert sorted(route) == sites and depot not in route
    assert tour_cost(cost, depot, route) < tour_cost(cost, depot, sites)


def test_asymmetric_costs_and_short_routes_come_back_unchanged():
    cost = euclidean(30, 1)
    cost[0, 5] += 3.0  # one asymmetric pair on the route
    start = list(range(1, 30))
    assert improve_route(cost, start, 0, kicks=100) == start
    assert improve_route(cost, [4, 2], 0, kicks=100) == [4, 2]
    assert improve_route(cost, [], 0, kicks=100) == []
    # the asymmetric pair off the route does not matter
    assert improve_route(cost, list(range(6, 30)), 0, kicks=100) != list(range(6, 30))


def test_routes_in_their_own_costs_within_a_time_share():
    cost = euclidean(60, 2)
    other = cost * 2.0  # a robot at half the speed: same order, twice the cost
    routes = [list(range(1, 30)), list(range(30, 60)), [7], []]
    routes[0].remove(7)
    out = improve_routes([cost, other, cost, cost], routes, 0, seconds=0.2, seed=1)
    assert [sorted(r) for r in out] == [sorted(r) for r in routes]
    for c, r, o in zip([cost, other], routes[:2], out[:2], strict=True):
        assert tour_cost(c, 0, o) < tour_cost(c, 0, r)
    with pytest.raises(ValueError, match="kicks or seconds"):
        improve_routes([cost], [routes[0]], 0)


def test_cluster_ls_polish_only_improves_an_untimed_search():
    # untimed, the ruin-and-recreate rounds are the same: chained LK can only shorten routes
    inst = paper_instance(sites=150, robots=3, budget=None, seed=4)
    off = mrta_opt.solve(inst, solver="cluster-ls", seed=0, bound=None, lk_kicks=0)
    on = mrta_opt.solve(inst, solver="cluster-ls", seed=0, bound=None)
    assert on.total_cost <= off.total_cost + 1e-9


def test_worth_polishing_screens_out_asymmetric_costs():
    cost = euclidean(30, 5)
    assert worth_polishing(Instance(cost=cost, n_robots=2))
    # a robot that starts away from the depot: its depot row is its start's, not symmetric
    assert not worth_polishing(Instance(cost=cost, n_robots=2, robot_starts=[0, 7]))
    skew = cost + np.triu(np.ones_like(cost))  # asymmetric everywhere
    np.fill_diagonal(skew, 0.0)
    assert not worth_polishing(Instance(cost=skew, n_robots=2))
