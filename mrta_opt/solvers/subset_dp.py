"""``subset-dp``: exact dynamic programme over site subsets, for small instances.

Two stages, both exact for any non-negative cost matrix (asymmetric, non-metric, zeros):

1. **Held-Karp** over all subsets at once: ``best[S]`` is the cheapest closed route from the
   depot through exactly the sites ``S`` (direct arcs between consecutive sites, as route costs
   are defined). A route's length is its cost plus the service times of ``S``, a constant of
   ``S``, so the cheapest order of ``S`` is also its shortest: ``S`` fits robot ``k`` exactly
   when ``best[S] + service(S) <= limit_k``.
2. **Assignment** of disjoint subsets to robots, robot by robot: ``g_k[M] = min over S ⊆ M of
   g_{k-1}[M \\ S] + best[S]`` over the subsets that fit robot ``k`` (``S`` empty only with
   idle robots allowed). ``g_m[all sites]`` is the optimum; infinity proves infeasibility.

``2^n n^2`` steps for the first stage and ``m 3^n`` for the second: for ``n = 15`` sites and
4 robots about 0.05 s and 0.1 s compiled. The milp solver hands instances of at most
:data:`DP_MAX_SITES` sites to this solver, so every such instance gets a verdict (optimal or
infeasible) in well under a second, whatever its budgets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import njit  # numba's, applied on the first call (numba is slow to import)
from ..errors import SolverError
from ..instance import Instance
from ..result import Result, Status
from ..solution import Solution
from .base import BaseSolver, Context
from .registry import register

#: Largest instance (sites) the DP accepts: ``3^18`` is about 4e8 steps per robot.
DP_MAX_SITES = 18


@njit(cache=True)
def _held_karp_all(cost, depot, sites):  # pragma: no cover - compiled
    """Cheapest closed route through each subset of ``sites``, with the last site before home."""
    n = sites.shape[0]
    full = 1 << n
    inf = np.inf
    path = np.full((full, n), inf)  # cheapest path depot -> ... -> sites[v] covering mask
    parent = np.full((full, n), -1, dtype=np.int8)
    for v in range(n):
        path[1 << v, v] = cost[depot, sites[v]]
    for mask in range(1, full):
        for v in range(n):
            here = path[mask, v]
            if here == inf or not (mask >> v) & 1:
                continue
            a = sites[v]
            for w in range(n):
                if (mask >> w) & 1:
                    continue
                nxt = mask | (1 << w)
                val = here + cost[a, sites[w]]
                if val < path[nxt, w]:
                    path[nxt, w] = val
                    parent[nxt, w] = v
    best = np.full(full, inf)
    last = np.full(full, -1, dtype=np.int8)
    best[0] = 0.0
    for mask in range(1, full):
        for v in range(n):
            if (mask >> v) & 1:
                val = path[mask, v] + cost[sites[v], depot]
                if val < best[mask]:
                    best[mask] = val
                    last[mask] = v
    return best, last, parent


@njit(cache=True)
def _assign(weight, allow_empty):  # pragma: no cover - compiled
    """Min-cost assignment of disjoint subsets covering all sites, one per robot (row)."""
    m, full = weight.shape
    inf = np.inf
    g = np.full(full, inf)
    g[0] = 0.0
    choice = np.zeros((m, full), dtype=np.int32)
    for k in range(m):
        h = np.full(full, inf)
        w = weight[k]
        last_level = k == m - 1
        for mask in range(full):
            if last_level and mask != full - 1:
                continue
            # every submask S of mask, the empty one included
            sub = mask
            while True:
                if (sub != 0 or allow_empty) and w[sub] < inf:
                    rest = g[mask ^ sub]
                    if rest < inf and rest + w[sub] < h[mask]:
                        h[mask] = rest + w[sub]
                        choice[k, mask] = sub
                if sub == 0:
                    break
                sub = (sub - 1) & mask
        g = h
    return g[full - 1], choice


def _route(mask: int, last: np.ndarray, parent: np.ndarray, sites: np.ndarray) -> list[int]:
    out: list[int] = []
    v = int(last[mask])
    while mask:
        out.append(int(sites[v]))
        prev = int(parent[mask, v])
        mask ^= 1 << v
        v = prev
    return out[::-1]


_loaded = False


def estimated_seconds(n_sites: int, n_robots: int) -> float:
    """Rough compiled run time of :func:`solve_subsets` on this kind of machine (measured:
    18 sites x 8 robots 3.5 s, 15 x 4 0.09 s), for deciding up front whether it fits a limit."""
    m = min(n_robots, n_sites)
    return 1.2e-9 * (2**n_sites * n_sites**2 + m * 3**n_sites)


def load_kernels() -> None:
    """Compile (or load from numba's cache) both kernels, once per process."""
    global _loaded
    if not _loaded:
        tiny = Instance(cost=np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]]))
        solve_subsets(tiny)
        _loaded = True


def solve_subsets(instance: Instance) -> tuple[float, list[list[int]] | None]:
    """Optimal total cost and routes (matrix indices, one per robot), or ``(inf, None)``.

    Raises :class:`~mrta_opt.errors.SolverError` above :data:`DP_MAX_SITES` sites.
    """
    sites = np.asarray(instance.sites, dtype=np.int64)
    n, m = len(sites), instance.n_robots
    if n > DP_MAX_SITES:
        raise SolverError(f"subset-dp: {n} sites is more than the {DP_MAX_SITES} it can take")
    if not instance.allow_idle and m > n:
        return np.inf, None
    cost = np.ascontiguousarray(instance.cost, dtype=float)
    best, last, parent = _held_karp_all(cost, instance.depot, sites)
    full = 1 << n
    masks = np.arange(full)
    service = np.zeros(full)
    for v in range(n):
        service += ((masks >> v) & 1) * instance.service_times[sites[v]]
    length = best + service
    robots = np.arange(m)
    if instance.allow_idle and m > n:
        # at most n robots serve a site; the ones with the largest budgets can take any plan
        robots = np.sort(np.argsort(-instance.budgets, kind="stable")[:n])
    limits = instance.budget_limits[robots]
    weight = np.where(length[None, :] <= limits[:, None], best[None, :], np.inf)
    weight[:, 0] = 0.0
    value, choice = _assign(weight, bool(instance.allow_idle))
    if not np.isfinite(value):
        return np.inf, None
    routes: list[list[int]] = [[] for _ in range(m)]
    mask = full - 1
    for q in range(len(robots) - 1, -1, -1):
        sub = int(choice[q, mask])
        routes[int(robots[q])] = _route(sub, last, parent, sites)
        mask ^= sub
    return float(sum(instance.route_cost(r) for r in routes)), routes


@register("subset-dp")
@dataclass
class SubsetDP(BaseSolver):
    """Exact subset dynamic programme: proven optimum or infeasibility up to 18 sites."""

    name = "subset-dp"
    description = (
        f"exact subset DP (Held-Karp + assignment): optimum or infeasible, <= {DP_MAX_SITES} sites"
    )

    def prepare(self) -> None:
        load_kernels()

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        need = estimated_seconds(instance.n_sites, instance.n_robots)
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
        ctx.report(best_cost=solution.total_cost, bound=solution.total_cost)
        return Result(solution, Status.OPTIMAL, lower_bound=solution.total_cost)


__all__ = ["DP_MAX_SITES", "SubsetDP", "estimated_seconds", "load_kernels", "solve_subsets"]
