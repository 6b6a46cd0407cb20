"""``subset-dp``: exact dynamic programme over site subsets, for small instances.

The programme is :func:`mrta_opt.search.subsets.solve_subsets` (Held-Karp over every subset
per cost matrix, then an assignment of disjoint subsets to robots, for either objective):
exact for any non-negative cost matrices, at most :data:`~mrta_opt.search.subsets.DP_MAX_SITES`
sites (and :data:`~mrta_opt.search.subsets.DP_MAX_BYTES` of arrays): a verdict (optimal or
infeasible) whatever the budgets, in well under a second up to 15 sites and in seconds at
18-20. ``milp`` hands it the instances of up to 15 sites, and up to 20 those its MIP proves
slowly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from ..instance import Instance
from ..objective import ROBOT_COSTS, TASK_TYPES, Objective
from ..result import Result, Status
from ..search.subsets import DP_MAX_SITES, estimated_seconds_for, load_kernels, solve_subsets
from ..solution import Solution
from .base import BaseSolver, Context
from .registry import register


@register("subset-dp")
@dataclass
class SubsetDP(BaseSolver):
    """Exact subset dynamic programme: proven optimum or infeasibility up to 20 sites, for
    both objectives, robots with costs of their own and robots with sensors."""

    description = (
        f"exact subset DP (Held-Karp + assignment): optimum or infeasible, <= {DP_MAX_SITES} sites"
    )
    capabilities: ClassVar[frozenset[str]] = frozenset(
        {Objective.SUM.value, Objective.MAKESPAN.value, ROBOT_COSTS, TASK_TYPES}
    )

    def prepare(self) -> None:
        load_kernels()

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        need = estimated_seconds_for(instance)
        if instance.n_sites <= DP_MAX_SITES and need > ctx.time_left():
            return Result(
                None,
                Status.TIME_LIMIT,
                message=f"subset-dp: not started, it needs about {need:.2g} s and the time "
                f"limit leaves {ctx.time_left():.2g} s",
            )
        value, routes = solve_subsets(instance)
        if routes is None:
            return Result(
                None,
                Status.INFEASIBLE,
                message="budget: the subset DP proved that no assignment of sites to robots "
                "meets the budgets",
            )
        solution = Solution.from_indices(instance, routes)
        if instance.objective is not Objective.SUM:
            value = instance.objective_value(solution.routes)
        else:
            value = solution.total_cost
        ctx.report(best_cost=value, bound=value)
        return Result(solution, Status.OPTIMAL, lower_bound=value)
