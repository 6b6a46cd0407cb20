"""A solution and the one independent validator every solver's output passes.

A :class:`Solution` holds one route per robot as node ids (depot excluded) with the costs the
solver reported. :func:`validate` recomputes everything from the instance and raises
:class:`~mrta_opt.errors.ValidationError` on any disagreement.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ValidationError
from .instance import Instance

#: Relative tolerance for comparing reported and recomputed costs (budgets use the one budget
#: tolerance of :attr:`Instance.budget_limits`).
COST_RTOL = 1e-6


@dataclass(frozen=True)
class Solution:
    """Routes of the robots with their reported costs.

    Attributes
    ----------
    routes
        ``routes[k]`` is robot ``k``'s sequence of site ids as in the file, depot excluded; an
        empty route means the robot stays at the depot.
    route_costs
        Reported travel cost of each closed route (depot to depot).
    total_cost
        Reported objective of Eq. 1, the sum of the route costs.
    """

    routes: tuple[tuple[int, ...], ...]
    route_costs: tuple[float, ...]
    total_cost: float

    @classmethod
    def from_indices(cls, instance: Instance, routes: Sequence[Sequence[int]]) -> Solution:
        """Build a solution from routes of matrix indices, computing its costs."""
        ids = instance.node_ids
        costs = tuple(instance.route_cost(r) for r in routes)
        return cls(
            routes=tuple(tuple(ids[int(i)] for i in r) for r in routes),
            route_costs=costs,
            total_cost=float(sum(costs)),
        )

    def index_routes(self, instance: Instance) -> list[list[int]]:
        """The routes as matrix indices of ``instance``."""
        return [[instance.index_of(v) for v in r] for r in self.routes]

    @property
    def robots_used(self) -> int:
        return sum(1 for r in self.routes if r)


def problems(instance: Instance, solution: Solution) -> list[str]:
    """Everything wrong with ``solution`` for ``instance``; an empty list means valid."""
    out: list[str] = []
    m = instance.n_robots
    if len(solution.routes) != m:
        out.append(f"has {len(solution.routes)} routes for {m} robots")
    if len(solution.route_costs) != len(solution.routes):
        out.append(f"has {len(solution.route_costs)} route costs for {len(solution.routes)} routes")
    depot_id = instance.node_ids[instance.depot]
    seen: dict[int, int] = {}
    index_routes: list[list[int]] = []
    for k, route in enumerate(solution.routes):
        idx = []
        for v in route:
            if v == depot_id:
                out.append(f"route {k} visits the depot {v} inside the route")
                continue
            try:
                idx.append(instance.index_of(v))
            except ValueError:
                out.append(f"route {k} visits unknown node {v}")
                continue
            if v in seen:
                out.append(f"site {v} is served twice (routes {seen[v]} and {k})")
            seen[v] = k
        index_routes.append(idx)
        if not route and not instance.allow_idle:
            out.append(f"robot {k} serves no site but every robot must be used (allow_idle=False)")
    missing = sorted(set(instance.node_ids) - set(seen) - {depot_id})
    if missing:
        head = ", ".join(map(str, missing[:10])) + (" ..." if len(missing) > 10 else "")
        out.append(f"{len(missing)} site(s) not served: {head}")

    costs = [instance.route_cost(r) for r in index_routes]
    for k, (true, said) in enumerate(zip(costs, solution.route_costs, strict=False)):
        if not np.isclose(true, said, rtol=COST_RTOL, atol=1e-9):
            out.append(f"route {k} cost reported {said} but recomputes to {true}")
    if not np.isclose(sum(costs), solution.total_cost, rtol=COST_RTOL, atol=1e-9):
        out.append(f"total cost reported {solution.total_cost} but recomputes to {sum(costs)}")
    for k, r in enumerate(index_routes[:m]):
        length, budget = instance.route_length(r), instance.budgets[k]
        if not instance.fits(length, k):
            out.append(f"route {k} has length {length:.6g} over its budget {budget:.6g}")
    return out


def validate(instance: Instance, solution: Solution) -> Solution:
    """Return ``solution`` if it is valid for ``instance``, else raise :class:`ValidationError`.

    Checks: one route per robot; every site served exactly once; no depot or unknown node inside
    a route; every robot used unless the instance allows idle robots; each reported route cost
    and the total equal their recomputation from the cost matrix; every route within its budget.
    """
    found = problems(instance, solution)
    if found:
        raise ValidationError(f"invalid solution for {instance.name}: " + "; ".join(found))
    return solution
