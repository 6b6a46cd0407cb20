"""``cluster-2opt``: the paper's method, K-means spatial clustering + 2-opt routing (Alg. 1, 2).

1. scikit-learn ``KMeans`` on the site coordinates (depot excluded), one cluster per robot, random
   initial centroids, at most ``max_iter`` iterations, tolerance ``tol`` (the paper: 100, 1e-4).
2. Per cluster, a route from and to the depot: nearest neighbour, then 2-opt to a local optimum
   with the depot in the tour.
3. Budgets: clusters go to robots longest route to largest budget. If a route still breaks its
   budget, sites move to other routes (cheapest feasible insertion, both routes re-optimised by
   2-opt) until every route fits. If no move helps, the result has no solution and says why;
   never an over-budget answer.

Without coordinates (an EXPLICIT matrix), K-means runs on a classical multidimensional scaling
embedding of the cost matrix.
"""

from __future__ import annotations

import contextlib
import io
import re
import warnings
from dataclasses import dataclass

import numpy as np
from sklearn.cluster import KMeans
from sklearn.exceptions import ConvergenceWarning
from threadpoolctl import threadpool_limits

from ..errors import SolverError
from ..instance import Instance
from ..result import Result, Status
from ..search import nearest_neighbour_tour, two_opt
from ..solution import Solution
from .base import BaseSolver, Context
from .registry import register

_ITERATION = re.compile(r"^Iteration (\d+), inertia ([-+0-9.eE]+)\.$", re.MULTILINE)


@register("cluster-2opt")
@dataclass
class ClusterTwoOpt(BaseSolver):
    """The paper's method: K-means clusters (one per robot) + 2-opt route per cluster."""

    max_iter: int = 100
    tol: float = 1e-4
    init: str = "random"
    n_init: int = 1

    name = "cluster-2opt"
    description = "the paper's method: K-means clustering (one cluster per robot) + 2-opt routes"

    def __post_init__(self) -> None:
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise SolverError(f"max_iter: must be an integer >= 1, got {self.max_iter!r}")
        if not (isinstance(self.tol, int | float) and self.tol >= 0):
            raise SolverError(f"tol: must be >= 0, got {self.tol!r}")
        if self.init not in ("random", "k-means++"):
            raise SolverError(f"init: must be 'random' or 'k-means++', got {self.init!r}")
        if not (isinstance(self.n_init, int) and self.n_init >= 1):
            raise SolverError(f"n_init: must be an integer >= 1, got {self.n_init!r}")

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        labels, inertia = self.cluster(instance, ctx.seed)
        trace: dict[str, list] = {"kmeans_inertia": inertia}
        clusters = [instance.sites[labels == c] for c in range(labels.max() + 1)]
        tours = [
            route_through_depot(instance, c, trace=trace, key=f"two_opt_cost_{k}")
            for k, c in enumerate(clusters)
        ]
        routes = [[int(v) for v in t[1:-1]] for t in tours]
        routes += [[] for _ in range(instance.n_robots - len(routes))]  # idle robots, if allowed
        routes = assign_to_budgets(instance, routes)
        routes, message = repair_budgets(instance, routes)
        if routes is None:
            return Result(None, Status.NO_SOLUTION, trace=trace, message=message)
        solution = Solution.from_indices(instance, routes)
        ctx.report(best_cost=solution.total_cost)
        return Result(solution, Status.FEASIBLE, trace=trace, message=message)

    def cluster(self, instance: Instance, seed: int) -> tuple[np.ndarray, list[float]]:
        """K-means labels of the sites (``labels[i]`` for ``instance.sites[i]``) and the
        within-cluster sum of squares per iteration (scikit-learn's own figures)."""
        points = site_points(instance)
        k = min(instance.n_robots, len(points))
        km = KMeans(
            n_clusters=k,
            init=self.init,
            n_init=self.n_init,
            max_iter=self.max_iter,
            tol=self.tol,
            random_state=seed,
            verbose=1,
        )
        out = io.StringIO()
        # one thread: OpenMP threads on clustering this small only contend (10x slower on a
        # busy 2-core machine, measured)
        with contextlib.redirect_stdout(out), warnings.catch_warnings(), threadpool_limits(1):
            warnings.simplefilter("ignore", ConvergenceWarning)
            labels = km.fit_predict(points)
        inertia = [float(v) for _, v in _ITERATION.findall(out.getvalue())] or [float(km.inertia_)]
        # relabel clusters in order of first appearance, so output does not depend on sklearn ids
        _, first = np.unique(labels, return_index=True)
        order = np.argsort(first)
        relabel = np.empty_like(order)
        relabel[order] = np.arange(len(order))
        return relabel[labels], inertia


def site_points(instance: Instance) -> np.ndarray:
    """Points to cluster: site coordinates, or a classical MDS embedding of the costs."""
    if instance.coords is not None:
        return instance.coords[instance.sites]
    d = (instance.cost + instance.cost.T) / 2
    n = len(d)
    j = np.eye(n) - 1.0 / n
    b = -0.5 * j @ (d**2) @ j
    w, v = np.linalg.eigh(b)
    top = np.argsort(w)[::-1][: min(n, 3)]
    emb = v[:, top] * np.sqrt(np.maximum(w[top], 0))
    return emb[instance.sites]


def route_through_depot(
    instance: Instance, nodes: np.ndarray, *, trace: dict | None = None, key: str = "two_opt_cost"
) -> np.ndarray:
    """Closed tour from and to the depot through ``nodes``: nearest neighbour, then 2-opt."""
    tour = nearest_neighbour_tour(instance.depot, nodes, instance.cost)
    if trace is None:
        return two_opt(tour, instance.cost)
    series = trace.setdefault(key, [float(instance.cost[tour[:-1], tour[1:]].sum())])
    return two_opt(tour, instance.cost, on_improve=series.append)


def assign_to_budgets(instance: Instance, routes: list[list[int]]) -> list[list[int]]:
    """Give the longest routes to the robots with the largest budgets."""
    budgets = instance.budgets
    if np.unique(budgets).size == 1:
        return routes
    by_length = sorted(routes, key=instance.route_length, reverse=True)
    out: list[list[int]] = [[] for _ in routes]
    for k, route in zip(np.argsort(-budgets, kind="stable"), by_length, strict=True):
        out[int(k)] = route
    return out


def repair_budgets(
    instance: Instance, routes: list[list[int]]
) -> tuple[list[list[int]] | None, str]:
    """Move sites out of over-budget routes until every route fits.

    Each step takes the over-budget route's site whose move to another route (cheapest insertion
    that keeps the receiving route within budget) adds the least total cost, then re-optimises
    both routes by 2-opt. Returns ``(routes, message)``, routes ``None`` when stuck.
    """
    length, budgets = instance.length, instance.budgets
    moved = 0
    for _ in range(instance.n_sites * instance.n_robots + 1):
        over = [
            k for k, r in enumerate(routes) if instance.route_length(r) > budgets[k] * (1 + 1e-9)
        ]
        if not over:
            msg = f"budget repair moved {moved} site(s) between clusters" if moved else ""
            return routes, msg
        k = max(over, key=lambda q: instance.route_length(routes[q]) - budgets[q])
        best = None
        for pos, site in enumerate(routes[k]):
            if len(routes[k]) == 1 and not instance.allow_idle:
                break
            rest = routes[k][:pos] + routes[k][pos + 1 :]
            saving = instance.route_cost(routes[k]) - instance.route_cost(rest)
            for q, target in enumerate(routes):
                if q == k:
                    continue
                tour = np.array([instance.depot, *target, instance.depot])
                add = length[tour[:-1], site] + length[site, tour[1:]] - length[tour[:-1], tour[1:]]
                fits = instance.route_length(target) + add <= budgets[q] * (1 + 1e-9)
                if not fits.any():
                    continue
                at = int(np.argmin(np.where(fits, add, np.inf)))
                extra = float(add[at]) - saving
                if best is None or extra < best[0]:
                    best = (extra, pos, q, at)
        if best is None:
            return None, (
                f"budget: robot {k}'s route needs length {instance.route_length(routes[k]):.6g} "
                f"> budget {budgets[k]:.6g}, and no site can move to a robot with budget to spare"
            )
        _, pos, q, at = best
        site = routes[k].pop(pos)
        routes[q].insert(at, site)
        for r in (k, q):  # 2-opt from the current order never lengthens a route
            tour = np.array([instance.depot, *routes[r], instance.depot])
            routes[r] = [int(v) for v in two_opt(tour, instance.cost)[1:-1]]
        moved += 1
    return None, "budget: repair did not converge"
