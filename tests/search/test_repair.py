"""The budget repair's step, vectorised, against the loop it replaced (the reference here)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_fleets, uniform

from mrta_opt.search.construct import _cheapest_move_out, repair_budgets


def loop_step(instance, routes, k):
    """The step as it was written before (one site, one robot at a time)."""
    best = None
    for pos, site in enumerate(routes[k]):
        if len(routes[k]) == 1 and not instance.allow_idle:
            break
        rest = routes[k][:pos] + routes[k][pos + 1 :]
        saving = instance.route_cost(routes[k], k) - instance.route_cost(rest, k)
        for q, target in enumerate(routes):
            if q == k or not instance.may_serve(q, site):
                continue
            length = instance.lengths_of(q)
            tour = np.array([instance.depot, *target, instance.depot])
            add = length[tour[:-1], site] + length[site, tour[1:]] - length[tour[:-1], tour[1:]]
            fits = instance.fits(instance.route_length(target, q) + add, q)
            if not fits.any():
                continue
            at = int(np.argmin(np.where(fits, add, np.inf)))
            extra = float(add[at]) - saving
            if best is None or extra < best[0]:
                best = (extra, pos, q, at)
    return best


def _lengths(instance, routes):
    return lambda q: instance.route_length(routes[q], q)


@pytest.mark.parametrize("costs", ["identical", "speeds", "matrices"])
@pytest.mark.parametrize("types", [False, True])
def test_the_step_is_the_loops_on_random_fleets(costs, types):
    checked = 0
    for inst, routes in random_fleets(60, costs, types):
        for k in range(inst.n_robots):
            if not routes[k]:
                continue
            got = _cheapest_move_out(inst, routes, k, _lengths(inst, routes))
            assert got == loop_step(inst, routes, k), (routes, k)
            checked += got is not None
    assert checked > 20  # most draws have a move to compare


def test_repair_at_scale_moves_what_it_did():
    # 400 sites x 4 robots, a budget the K-means clusters break: the same moves as the loop's
    inst = uniform(400, 3, n_robots=4, budgets=480)
    rng = np.random.default_rng(0)
    owner = rng.integers(4, size=400)
    routes = [[int(s) for s, o in zip(inst.sites, owner, strict=True) if o == k] for k in range(4)]
    for k in range(4):
        assert _cheapest_move_out(inst, routes, k, _lengths(inst, routes)) == loop_step(
            inst, routes, k
        )
    fixed, _ = repair_budgets(inst, [sorted(r) for r in routes])
    assert fixed is None or all(inst.fits(inst.route_length(r, k), k) for k, r in enumerate(fixed))
