"""Giving idle robots a site, vectorised, against the loop it replaced (the reference here)."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers import euclidean, random_fleets, uniform

from mrta_opt.search.construct import fill_idle_robots


def loop_fill(instance, routes):
    """``fill_idle_robots`` as it was written before (a route's cost summed again per site;
    where two sites' moves add the same cost, rounding picked one)."""
    routes = [list(r) for r in routes]
    for k in range(len(routes)):
        if routes[k]:
            continue
        best = None
        for q, route in enumerate(routes):
            if len(route) < 2:
                continue
            here = instance.route_cost(route, q)
            for pos, site in enumerate(route):
                if not instance.may_serve(k, site):
                    continue
                if not instance.fits(instance.route_length([site], k), k):
                    continue
                rest = route[:pos] + route[pos + 1 :]
                extra = instance.route_cost([site], k) + instance.route_cost(rest, q) - here
                if best is None or extra < best[0]:
                    best = (extra, q, pos)
        if best is None:
            return None
        _, q, pos = best
        routes[k] = [routes[q].pop(pos)]
    return routes


def _idle(routes, k):
    """``routes`` with robot ``k``'s sites handed to the next robot."""
    out = [list(r) for r in routes]
    out[(k + 1) % len(out)] += out[k]
    out[k] = []
    return out


@pytest.mark.parametrize("costs", ["identical", "speeds", "matrices"])
@pytest.mark.parametrize("types", [False, True])
def test_the_fill_is_the_loops_on_random_fleets(costs, types):
    filled = refused = 0
    for inst, routes in random_fleets(120, costs, types):
        if inst.allow_idle or inst.n_robots < 2:
            continue
        for k in range(inst.n_robots):
            idle = _idle(routes, k)
            want = loop_fill(inst, idle)
            got, message = fill_idle_robots(inst, [list(r) for r in idle])
            assert (got is None) == (want is None), (idle, k)
            if got is not None:  # the same added cost (equal sums may pick another site or robot)
                assert [len(r) for r, was in zip(got, idle, strict=True) if not was] == [
                    1 for was in idle if not was
                ]
                assert sorted(sum(got, [])) == sorted(sum(idle, []))
                assert inst.objective_value(got) == pytest.approx(inst.objective_value(want))
            filled += got is not None
            refused += got is None
            if got is None:
                assert re.match(r"robots: robot \d+ got no cluster and can take no site", message)
    assert filled > 60  # most draws give the idle robot a site
    assert refused > 0  # and budgets or sensors leave some robot nothing it may take


def test_fill_at_scale_takes_what_it_did():
    # 2,000 sites on 5 robots, two of them idle: the same sites move as with the loop
    inst = uniform(2000, 1, n_robots=5, budgets=4000)
    owner = np.random.default_rng(1).integers(3, size=2000)
    routes = [[int(s) for s, o in zip(inst.sites, owner, strict=True) if o == k] for k in range(5)]
    got, message = fill_idle_robots(inst, [list(r) for r in routes])
    assert got == loop_fill(inst, routes)
    assert [len(r) for r in got[3:]] == [1, 1] and "2 idle robot(s)" in message


def test_service_time_counts_against_the_idle_robots_budget():
    # sites 1, 3, 2 at 10, 20, 30 from the depot on one route; robot 1 idle with budget 70.
    # Taking them adds 20, 40 and 40. Alone, with service: 80 and 75 exceed 70, 65 does not
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [30.0, 0.0], [20.0, 0.0]])
    inst = euclidean(xy, n_robots=2, budgets=[200, 70], service_times=[0, 60, 5, 35])
    got, _ = fill_idle_robots(inst, [[1, 3, 2], []])
    assert got == [[1, 3], [2]] == loop_fill(inst, [[1, 3, 2], []])
    free = euclidean(xy, n_robots=2, budgets=[200, 70])
    assert fill_idle_robots(free, [[1, 3, 2], []])[0] == [[3, 2], [1]]  # the cheapest, 20
