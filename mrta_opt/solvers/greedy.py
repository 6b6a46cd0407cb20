"""``greedy``: nearest unassigned site, robot by robot (after Guo & Yu).

The robots take turns; on its turn a robot moves from where it stands to the nearest unassigned
site it can still serve and then return to the depot within its budget. A robot with no such
site goes home. Deterministic: ties go to the lower matrix index, and the seed is unused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..instance import Instance
from ..result import Result, Status
from ..solution import Solution
from .base import BaseSolver, Context
from .registry import register


@register("greedy")
@dataclass
class Greedy(BaseSolver):
    """Nearest-task greedy: robots in turn take their nearest feasible unassigned site."""

    name = "greedy"
    uses_every_robot = True  # robots take turns: idle only when no site is left in budget
    description = (
        "nearest-task greedy: robots in turn move to the nearest unassigned site in budget"
    )

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        routes = greedy_routes(instance, stop=ctx.expired if ctx.time_limit is not None else None)
        left = instance.n_sites - sum(map(len, routes))
        if left and ctx.time_limit is not None and ctx.expired():
            return Result(
                None,
                Status.TIME_LIMIT,
                message=f"time limit: greedy stopped with {left} site(s) not yet assigned",
            )
        if left:
            return Result(
                None,
                Status.NO_SOLUTION,
                message=f"budget: greedy left {left} site(s) unserved within the budgets",
            )
        idle = [k for k, r in enumerate(routes) if not r]
        if idle and not instance.allow_idle:
            return Result(
                None,
                Status.NO_SOLUTION,
                message=f"budget: greedy found no site in budget for robot(s) {idle}",
            )
        solution = Solution.from_indices(instance, routes)
        ctx.report(best_cost=solution.total_cost)
        return Result(solution, Status.FEASIBLE)


def greedy_routes(instance: Instance, stop: Callable[[], bool] | None = None) -> list[list[int]]:
    """Routes (matrix indices) built by the turn-taking nearest-site rule (until ``stop()``,
    a clock read once per round of turns, is true: then some sites are left unassigned)."""
    cost, length, depot = instance.cost, instance.length, instance.depot
    home = np.array(length[:, depot])  # a column of the matrix: read it once, not every turn
    m = instance.n_robots
    free = np.ones(instance.n_nodes, dtype=bool)
    free[depot] = False
    at = np.full(m, depot)
    used = np.zeros(m)
    active = np.ones(m, dtype=bool)
    routes: list[list[int]] = [[] for _ in range(m)]
    while free.any() and active.any():
        if stop is not None and stop():
            break
        for k in np.flatnonzero(active):
            if not free.any():
                break
            reach = used[k] + length[at[k]] + home <= instance.budget_limits[k]
            ok = free & reach
            if not ok.any():
                active[k] = False
                continue
            site = int(np.argmin(np.where(ok, cost[at[k]], np.inf)))
            routes[k].append(site)
            used[k] += length[at[k], site]
            at[k] = site
            free[site] = False
    return routes
