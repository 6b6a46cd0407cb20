"""``cluster-2opt``: the paper's method, K-means spatial clustering + 2-opt routing (Alg. 1, 2).

1. scikit-learn ``KMeans`` on the site coordinates (depot excluded), one cluster per robot, random
   initial centroids, at most ``max_iter`` iterations, tolerance ``tol`` (the paper: 100, 1e-4).
2. Per cluster, a route from and to the depot: nearest neighbour, then 2-opt to a local optimum
   with the depot in the tour.
3. Budgets: clusters go to robots longest route to largest budget. If a route still breaks its
   budget, sites move to other routes (cheapest feasible insertion, both routes re-optimised by
   2-opt) until every route fits. If no move helps, the result has no solution and says why;
   never an over-budget answer.

Under a time limit the clock is read before every 2-opt move: when it runs out, the 2-opt in
progress stops and the remaining clusters keep their nearest-neighbour routes (status
``TIME_LIMIT``; the routes so far are returned, or none if a budget repair was cut short).
Without one the 2-opt runs to its local optimum, as the paper's.

Without coordinates (an EXPLICIT matrix), K-means runs on a classical multidimensional scaling
embedding of the cost matrix.
"""

from __future__ import annotations

import contextlib
import io
import re
import sys
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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
    """The paper's method: K-means clusters (one per robot) + 2-opt route per cluster.

    Parameters
    ----------
    max_iter
        K-means iterations at most (the paper: 100).
    tol
        K-means tolerance on the change of the centroids (the paper: 1e-4).
    init
        Initial centroids: ``"random"`` sites (the paper's) or ``"k-means++"``.
    n_init
        K-means runs from different initial centroids; the best clustering is kept.
    """

    max_iter: int = 100
    tol: float = 1e-4
    init: str = "random"
    n_init: int = 1

    name = "cluster-2opt"
    uses_every_robot = True  # one cluster per robot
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

    def prepare(self) -> None:
        load_kmeans()

    def _solve(self, instance: Instance, ctx: Context) -> Result:
        labels, inertia = self.cluster(instance, ctx.seed)
        trace: dict[str, list] = {"kmeans_inertia": inertia}
        clusters = [instance.sites[labels == c] for c in range(labels.max() + 1)]
        stopped = []  # the clock stopped a 2-opt or the repair (true once stop() said so)

        def clock() -> bool:
            if ctx.expired():
                stopped.append(True)
                return True
            return False

        stop = clock if ctx.time_limit is not None else None
        tours = [
            route_through_depot(instance, c, trace=trace, key=f"two_opt_cost_{k}", stop=stop)
            for k, c in enumerate(clusters)
        ]
        routes = [[int(v) for v in t[1:-1]] for t in tours]
        routes += [[] for _ in range(instance.n_robots - len(routes))]  # idle robots, if allowed
        routes = assign_to_budgets(instance, routes)
        routes, message = repair_budgets(instance, routes, stop=stop)
        timed_out = bool(stopped)
        if timed_out:
            note = (
                f"time limit: 2-opt stopped at {ctx.time_limit:.3g} s, routes not all at a "
                "2-opt local optimum"
            )
            message = "; ".join(m for m in (note, message) if m)
        status = Status.TIME_LIMIT if timed_out else Status.FEASIBLE
        if routes is None:
            return Result(
                None, status if timed_out else Status.NO_SOLUTION, trace=trace, message=message
            )
        solution = Solution.from_indices(instance, routes)
        ctx.report(best_cost=solution.total_cost)
        return Result(solution, status, trace=trace, message=message)

    def cluster(self, instance: Instance, seed: int) -> tuple[np.ndarray, list[float]]:
        """K-means labels of the sites (``labels[i]`` for ``instance.sites[i]``) and the
        within-cluster sum of squares per iteration (scikit-learn's own figures)."""
        # scikit-learn takes about 1 s to import: only solves that cluster pay for it
        from sklearn.cluster import KMeans
        from sklearn.exceptions import ConvergenceWarning
        from threadpoolctl import threadpool_limits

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
        # one thread: OpenMP threads on clustering this small only contend (10x slower on a
        # busy 2-core machine, measured)
        with _captured_stdout() as out, warnings.catch_warnings(), threadpool_limits(1):
            warnings.simplefilter("ignore", ConvergenceWarning)
            labels = km.fit_predict(points)
        inertia = [float(v) for _, v in _ITERATION.findall(out.getvalue())] or [float(km.inertia_)]
        # relabel clusters in order of first appearance, so output does not depend on sklearn ids
        ids, first = np.unique(labels, return_index=True)
        relabel = np.empty(int(labels.max()) + 1, dtype=np.int64)
        relabel[ids[np.argsort(first)]] = np.arange(len(ids))
        return _fill_empty_clusters(relabel[labels], k), inertia


class _PerThreadStdout(io.TextIOBase):
    """``sys.stdout`` while some thread reads scikit-learn's verbose K-means log: writes from a
    capturing thread go to its own buffer, every other write to the stream it replaced.
    (``contextlib.redirect_stdout`` swaps the one global stream: two threads clustering at once
    lose each other's output and can leave ``sys.stdout`` pointing at a buffer.)"""

    def __init__(self, target) -> None:
        self.target = target
        self.local = threading.local()

    def _stream(self):
        return getattr(self.local, "buffer", None) or self.target

    def write(self, text: str) -> int:
        return self._stream().write(text)

    def flush(self) -> None:
        self._stream().flush()

    def isatty(self) -> bool:
        return bool(getattr(self.target, "isatty", lambda: False)())


_stdout_lock = threading.Lock()
_stdout_users = 0


@contextlib.contextmanager
def _captured_stdout():
    """This thread's prints, into a fresh buffer, for the duration; other threads unaffected."""
    global _stdout_users
    with _stdout_lock:
        if not isinstance(sys.stdout, _PerThreadStdout):
            sys.stdout = _PerThreadStdout(sys.stdout)
        proxy = sys.stdout
        _stdout_users += 1
    buffer = io.StringIO()
    proxy.local.buffer = buffer
    try:
        yield buffer
    finally:
        proxy.local.buffer = None
        with _stdout_lock:
            _stdout_users -= 1
            if not _stdout_users and sys.stdout is proxy:
                sys.stdout = proxy.target


def _fill_empty_clusters(labels: np.ndarray, k: int) -> np.ndarray:
    """``k`` non-empty clusters: K-means leaves clusters empty when sites coincide (fewer
    distinct points than robots); each empty one takes the last site of the largest cluster."""
    labels = labels.copy()
    for c in range(int(labels.max()) + 1 if labels.size else 0, k):
        sizes = np.bincount(labels, minlength=c)
        labels[np.flatnonzero(labels == int(np.argmax(sizes)))[-1]] = c
    return labels


_kmeans_loaded = False


def load_kmeans() -> None:
    """Import scikit-learn and run one tiny K-means (thread pools, first-call set-up), once per
    process: the loading :meth:`ClusterTwoOpt.prepare` does before the clock starts."""
    global _kmeans_loaded
    if not _kmeans_loaded:
        from ..search.local_search import tiny_instance

        ClusterTwoOpt().cluster(tiny_instance(), 0)
        _kmeans_loaded = True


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
    instance: Instance,
    nodes: np.ndarray,
    *,
    trace: dict | None = None,
    key: str = "two_opt_cost",
    stop: Callable[[], bool] | None = None,
) -> np.ndarray:
    """Closed tour from and to the depot through ``nodes``: nearest neighbour, then 2-opt
    (until ``stop()`` is true, if given: a clock)."""
    tour = nearest_neighbour_tour(instance.depot, nodes, instance.cost)
    if trace is None:
        return two_opt(tour, instance.cost, stop=stop)
    series = trace.setdefault(key, [float(instance.cost[tour[:-1], tour[1:]].sum())])
    return two_opt(tour, instance.cost, on_improve=series.append, stop=stop)


def descended_start(
    instance: Instance, seed: int, stop: Callable[[], bool] | None = None
) -> list[list[int]] | None:
    """A quick, good start for a time-limited search (the peers' warm start): the paper's
    K-means clusters, each routed by nearest neighbour, budgets repaired, then the shared local
    search to a local optimum (until ``stop()``, a clock). ``None`` if the repair fails."""
    from ..search.local_search import LocalSearch

    labels, _ = ClusterTwoOpt().cluster(instance, seed)
    routes = []
    for c in range(labels.max() + 1):
        tour = nearest_neighbour_tour(instance.depot, instance.sites[labels == c], instance.cost)
        routes.append([int(v) for v in tour[1:-1]])
    routes += [[] for _ in range(instance.n_robots - len(routes))]
    routes, _ = repair_budgets(instance, assign_to_budgets(instance, routes), stop=stop)
    if routes is None:
        return None
    ls = LocalSearch(instance, routes)
    ls.descend(stop=stop)
    return ls.routes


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
    instance: Instance, routes: list[list[int]], *, stop: Callable[[], bool] | None = None
) -> tuple[list[list[int]] | None, str]:
    """Move sites out of over-budget routes until every route fits.

    Each step takes the over-budget route's site whose move to another route (cheapest insertion
    that keeps the receiving route within budget) adds the least total cost, then re-optimises
    both routes by 2-opt. Returns ``(routes, message)``, routes ``None`` when stuck, or when
    ``stop()`` (a clock) turns true before every route fits.
    """
    length, budgets = instance.length, instance.budgets
    moved = 0
    for _ in range(instance.n_sites * instance.n_robots + 1):
        over = [k for k, r in enumerate(routes) if not instance.fits(instance.route_length(r), k)]
        if not over:
            msg = f"budget repair moved {moved} site(s) between clusters" if moved else ""
            return routes, msg
        if stop is not None and stop():
            return None, (
                f"budget: time limit reached during budget repair ({moved} site(s) moved, "
                f"{len(over)} route(s) still over budget)"
            )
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
                fits = instance.fits(instance.route_length(target) + add, q)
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
            routes[r] = [int(v) for v in two_opt(tour, instance.cost, stop=stop)[1:-1]]
        moved += 1
    return None, "budget: repair did not converge"
