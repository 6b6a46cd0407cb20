"""dissolve_route, and cluster-ls's restarts from a plan with a route dissolved."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import euclidean, random_fleets, uniform

from mrta_opt import Instance, solve
from mrta_opt.search.construct import dissolve_route, fill_idle_robots
from mrta_opt.search.local_search import LocalSearch
from mrta_opt.solution import validate

# depot (0,0); sites 1-3 on the x axis at 10, 11, 12; site 4 at (1, 0)
LINE = [[0, 0], [10, 0], [11, 0], [12, 0], [1, 0]]


def test_a_route_goes_to_the_others_and_its_robot_takes_a_site_again():
    # routes 0->10->11->0 (22) and 0->1->12->0 (24); robot 1's sites go to robot 0 at their
    # cheapest places (site 4 at +0, site 3 at +2), then robot 1 takes back the site whose
    # move costs least: site 4 (alone 2, leaving robot 0 saves 0)
    inst = euclidean(LINE, n_robots=2, budgets=30)
    routes = dissolve_route(inst, [[1, 2], [4, 3]], 1)
    assert sorted(routes[0]) == [1, 2, 3] and routes[1] == [4]
    assert sum(inst.route_costs(routes)) == pytest.approx(26)  # from 46


def test_sites_that_fit_nowhere_stay_on_the_route():
    # budget 20: robot 0 (0->(10,0)->0, 20) takes site 2 at (1,0) on its way, not site 3 at
    # (0,10), which stays on robot 1's route alone (20)
    inst = euclidean([[0, 0], [10, 0], [1, 0], [0, 10]], n_robots=2, budgets=20)
    routes = dissolve_route(inst, [[1], [2, 3]], 1)
    assert sorted(routes[0]) == [1, 2] and routes[1] == [3]
    assert all(inst.fits(inst.route_length(r), k) for k, r in enumerate(routes))


def test_none_when_no_site_moves():
    # each route is exactly at the budget; any insertion lengthens the other route
    inst = euclidean([[0, 0], [10, 0], [0, 10]], n_robots=2, budgets=20)
    assert dissolve_route(inst, [[1], [2]], 0) is None


def test_sites_go_only_to_robots_that_may_serve_them():
    # site 3 needs sensor "b", which only robot 1 carries: it stays there; site 4 moves
    base = euclidean(LINE, n_robots=2, budgets=30)
    types = [frozenset(), frozenset(), frozenset(), frozenset({"b"}), frozenset()]
    inst = Instance(
        cost=base.cost, coords=base.coords, n_robots=2, budgets=30, site_types=types,
        robot_sensors=[frozenset(), frozenset({"b"})],
    )  # fmt: skip
    routes = dissolve_route(inst, [[1, 2], [4, 3]], 1)
    assert routes == [[4, 1, 2], [3]]


def test_load_keeps_the_best_when_asked():
    inst = uniform(30, 2, n_robots=3, budgets=400)
    ls = LocalSearch(inst, [list(range(1, 11)), list(range(11, 21)), list(range(21, 31))])
    ls.descend()
    ls.perturb(20, seed=0)
    best = ls.best_routes()
    worse = [list(range(1, 11)), list(range(11, 21)), list(range(21, 31))]
    ls.load(worse, keep_best=True)
    assert ls.best_routes() == best and ls.routes == worse
    ls.load(worse)
    assert ls.best_routes() == worse


def _tight(seed: int) -> Instance:
    # 200 sites x 4 robots, budget 450: the sum's optimum has three routes near the budget
    # and one robot on a single site near the depot
    return uniform(200, seed, n_robots=4, budgets=450)


def test_restarts_with_a_route_dissolved_leave_a_four_route_local_optimum():
    inst = _tight(0)
    plain = solve(inst, solver="cluster-ls", seed=2, dissolve=False, bound=None)
    res = solve(inst, solver="cluster-ls", seed=2, bound=None)
    validate(inst, res.solution)
    assert "with a route dissolved" in res.message
    assert "with a route dissolved" not in plain.message
    assert res.total_cost < 0.95 * plain.total_cost  # a route fewer
    assert min(len(r) for r in res.solution.routes) < min(len(r) for r in plain.solution.routes)


def test_no_dissolving_without_a_budget_for_the_makespan_or_on_small_routes():
    for inst in (
        uniform(200, 0, n_robots=4),  # no budget
        _tight(0).with_objective("makespan"),
        uniform(49, 0, n_robots=4, budgets=500),  # ~12 sites a route, a ruin removes 15
    ):
        res = solve(inst, solver="cluster-ls", seed=2, bound=None, iterations=400)
        assert "dissolved" not in res.message


def test_dissolving_is_seeded_and_never_worse_than_the_start():
    inst = _tight(3)
    a = solve(inst, solver="cluster-ls", seed=0, bound=None)
    b = solve(inst, solver="cluster-ls", seed=0, bound=None)
    assert a.solution == b.solution and a.trace["best_cost"] == b.trace["best_cost"]
    best = np.asarray(a.trace["best_cost"])
    assert np.all(np.diff(best) <= 1e-9)


def loop_dissolve(instance, routes, r):
    """dissolve_route written one robot at a time (the reference)."""
    out = [list(route) for route in routes]
    kept, depot = [], instance.depot
    lengths = [instance.route_length(route, q) for q, route in enumerate(out)]
    for site in out[r]:
        best = None
        for q, target in enumerate(out):
            if q == r or not instance.may_serve(q, site):
                continue
            tour = np.array([depot, *target, depot])
            cost, length = instance.costs_of(q), instance.lengths_of(q)
            add = cost[tour[:-1], site] + cost[site, tour[1:]] - cost[tour[:-1], tour[1:]]
            grow = length[tour[:-1], site] + length[site, tour[1:]] - length[tour[:-1], tour[1:]]
            add = np.where(instance.fits(lengths[q] + grow, q), add, np.inf)
            at = int(np.argmin(add))
            if np.isfinite(add[at]) and (best is None or add[at] < best[0]):
                best = (float(add[at]), q, at, float(grow[at]))
        if best is None:
            kept.append(site)
            continue
        out[best[1]].insert(best[2], site)
        lengths[best[1]] += best[3]
    if len(kept) == len(out[r]):
        return None
    out[r] = kept
    if not instance.fits(instance.route_length(kept, r), r):
        return None
    return fill_idle_robots(instance, out)[0]


@pytest.mark.parametrize("costs", ["identical", "speeds", "matrices"])
@pytest.mark.parametrize("types", [False, True])
@pytest.mark.parametrize("service", [False, True])
def test_dissolve_is_the_one_robot_at_a_time_loop(costs, types, service):
    moved = 0
    for inst, routes in random_fleets(50, costs, types):
        if service:  # lengths are then the costs plus service times, a matrix of their own
            times = np.random.default_rng(inst.n_nodes).uniform(0, 8, inst.n_nodes)
            inst = inst.replace(service_times=times)
        for r in range(inst.n_robots):
            got = dissolve_route(inst, routes, r)
            assert got == loop_dissolve(inst, routes, r), (routes, r)
            moved += got is not None
    assert moved > 20
