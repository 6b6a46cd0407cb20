"""``sweep``: one angular sector around the depot per robot, each routed apart; no cost matrix
of the whole instance, so it plans 100,000 sites (``capabilities``: ``sum``, ``no-matrix``).

1. The sites are ordered by their angle around the depot (ties by distance), starting after
   the widest empty angle, and cut into ``m`` sectors of equal size (a cut moves to the nearest
   change of angle, so sites on one ray from the depot stay in one sector, unless that would
   leave a sector empty).
   Without coordinates (an ``EXPLICIT`` matrix) the angles are those of a classical
   multidimensional scaling embedding of the costs, as ``cluster-2opt`` clusters.
2. Each sector is a single-robot instance with its own cost matrix, ``(n/m + 1)^2`` entries
   (a :class:`~mrta_opt.points.PointInstance` computes it from the coordinates; an
   :class:`~mrta_opt.Instance` gives its rows and columns), solved by the registered
   ``cluster-ls`` (local search with ruin-and-recreate, then chained Lin-Kernighan;
   ``iterations`` rounds, or under a time limit an equal share of the time left each).
3. The longest routes go to the largest budgets. On an :class:`~mrta_opt.Instance` a route
   over its budget is repaired as ``cluster-2opt`` does (sites move to other routes) and the
   crossings that made are removed by :func:`~mrta_opt.search.uncross.uncross`; on a
   :class:`~mrta_opt.points.PointInstance` (no matrix to repair with) such a plan is no
   solution, and the result says which route is over.

**No crossings by construction**: when every sector spans less than half a turn, each is a
convex wedge with its apex at the depot; a route's legs join points of its wedge, so they stay
in it, and two robots' legs can meet only at the depot. (Sites on a wedge's boundary ray belong
to one sector, so no two robots share a ray.) The metrics count the crossings all the same.

Memory: the coordinates and one sector's matrix at a time, ``8 (n/m + 1)^2`` bytes (32 MB at
100,000 sites and 50 robots), against ``8 n^2`` (80 GB) for the whole instance's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..instance import Instance
from ..objective import Objective
from ..points import NO_MATRIX, PointInstance
from ..result import Result, Status
from ..search.clustering import node_points
from ..search.construct import fill_idle_robots, repair_budgets
from ..search.uncross import uncross as uncross_routes
from ..solution import Solution
from .base import BaseSolver, Context
from .common import check_int
from .registry import make, register

#: share of a time limit kept for the final validation and metrics (crossings at 100,000 sites)
_RESERVE = 0.05


def sectors(coords: np.ndarray, depot: int, sites: np.ndarray, m: int) -> list[np.ndarray]:
    """The sites cut into ``m`` angular sectors around the depot (see the module docstring):
    a list of site index arrays, in angular order, each in angular order too."""
    d = coords[sites] - coords[depot]
    angle = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((np.hypot(d[:, 0], d[:, 1]), angle))
    a = angle[order]
    n = len(order)
    if n > 1:  # start after the widest empty angle, so no sector straddles it
        gaps = np.diff(np.concatenate([a, [a[0] + 2 * math.pi]]))
        first = (int(np.argmax(gaps)) + 1) % n
        order = np.roll(order, -first)
        a = np.roll(a, -first)
    even = [round(k * n / m) for k in range(m + 1)]
    change = np.flatnonzero(np.diff(a) != 0) + 1  # where a new ray starts
    cuts = [0]
    for k in range(1, m):
        c = even[k]
        if 0 < c < n and a[c] == a[c - 1]:  # keep a ray's sites together: the nearest change
            i = int(np.searchsorted(change, c))
            near = [int(change[j]) for j in (i - 1, i) if 0 <= j < len(change)]
            near = [x for x in near if x > cuts[-1]]
            c = min(near, key=lambda x: abs(x - c)) if near else c
        cuts.append(max(c, cuts[-1]))
    cuts.append(n)
    if n >= m and any(lo == hi for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)):
        cuts = even  # rays so crowded that keeping them whole leaves a robot without a site
    return [sites[order[lo:hi]] for lo, hi in zip(cuts[:-1], cuts[1:], strict=True)]


@register("sweep")
@dataclass
class Sweep(BaseSolver):
    """Angular sectors around the depot, one per robot, each routed by ``cluster-ls``.

    Parameters
    ----------
    iterations
        Ruin-and-recreate rounds per sector without a time limit (``cluster-ls``'s
        ``iterations``); under a time limit each sector searches for an equal share of the
        time left instead.
    neighbours
        Nearest sites each site's moves look at, within its sector.
    """

    iterations: int = 1000
    neighbours: int = 16

    uses_every_robot = True  # one sector per robot
    capabilities = frozenset({Objective.SUM.value, NO_MATRIX})
    description = (
        "angular sectors around the depot (one per robot, crossing-free), each routed by "
        "cluster-ls; needs no cost matrix (100,000 sites)"
    )

    def __post_init__(self) -> None:
        check_int("iterations", self.iterations, 1)
        check_int("neighbours", self.neighbours, 1)

    def _router(self, timed: bool = False):
        rounds = None if timed else self.iterations  # under a clock, rounds until its share
        return make("cluster-ls", iterations=rounds, neighbours=self.neighbours)

    def prepare(self) -> None:
        self._router().prepare()

    def _solve(self, instance: Instance | PointInstance, ctx: Context) -> Result:
        m = instance.n_robots
        points = node_points(instance, dims=2)  # the coordinates, or an embedding of the costs
        parts = sectors(points, instance.depot, np.asarray(instance.sites), m)
        router = self._router(timed=ctx.time_limit is not None)
        routes: list[list[int]] = []
        costs: list[float] = []
        timed_out = False
        for k, part in enumerate(parts):
            if len(part) == 0:
                routes.append([])
                costs.append(0.0)
                continue
            share = None
            if ctx.time_limit is not None:
                left = ctx.time_left() - _RESERVE * ctx.time_limit
                share = max(left / (len(parts) - k), 1e-3)
            sub = _sector_instance(instance, part, k)
            res = router.solve(sub, seed=ctx.seed + k, time_limit=share)
            if res.solution is None:  # a single robot with no budget always has a route
                return Result(None, Status.NO_SOLUTION, message=f"sector {k}: {res.message}")
            timed_out |= res.status is Status.TIME_LIMIT
            routes.append([int(part[v - 1]) for v in res.solution.routes[0]])
            costs.append(res.total_cost)
        # the longest routes to the largest budgets (stable: equal budgets keep sector order)
        by_cost = np.argsort(-np.asarray(costs), kind="stable")
        by_budget = np.argsort(-np.asarray(instance.budgets), kind="stable")
        plan: list[list[int]] = [[] for _ in range(m)]
        for k, r in zip(by_budget, by_cost, strict=True):
            plan[int(k)] = routes[int(r)]
        message = ""
        over = [k for k in range(m) if not instance.fits(instance.route_length(plan[k], k), k)]
        if over:
            if isinstance(instance, PointInstance):
                k = over[0]
                return Result(
                    None,
                    Status.NO_SOLUTION,
                    message=(
                        f"budget: robot {k}'s sector needs a route of "
                        f"{instance.route_length(plan[k], k):.6g} > its budget "
                        f"{instance.budgets[k]:.6g} ({len(over)} route(s) over), and repairing "
                        "it needs the cost matrix"
                    ),
                )
            stop = ctx.expired if ctx.time_limit is not None else None
            plan, message = repair_budgets(instance, plan, stop=stop)
            if plan is None:
                return Result(None, Status.NO_SOLUTION, message=message)
            plan, message = fill_idle_robots(instance, plan, message)
            if plan is None:
                return Result(None, Status.NO_SOLUTION, message=message)
            plan, left = uncross_routes(instance, plan, stop=stop)
            if left:
                message = "; ".join(x for x in (message, f"{left} crossing(s) left") if x)
        solution = Solution.from_indices(instance, plan)
        ctx.report(best_cost=solution.total_cost)
        status = Status.TIME_LIMIT if timed_out else Status.FEASIBLE
        return Result(solution, status, message=message)


def _sector_instance(instance: Instance | PointInstance, part: np.ndarray, k: int) -> Instance:
    """Robot ``k``'s sector as a single-robot instance (node 0 the depot), no budget."""
    nodes = np.concatenate(([instance.depot], part))
    if isinstance(instance, PointInstance):
        cost = instance.submatrix(nodes)
    else:
        cost = instance.cost[np.ix_(nodes, nodes)]
    return Instance(
        cost=cost,
        depot=0,
        n_robots=1,
        coords=None if instance.coords is None else instance.coords[nodes],
        name=f"{instance.name}/sector-{k}",
        edge_weight_type=instance.edge_weight_type,
    )
