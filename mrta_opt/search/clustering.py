"""K-means clustering of the sites and the paper's clustered routes, shared by the solvers.

* :class:`KMeans`: scikit-learn's ``KMeans`` with the paper's settings by default (random initial
  centroids, at most 100 iterations, tolerance 1e-4), its verbose log read back for the inertia
  per iteration; :func:`load_kmeans` pays scikit-learn's start-up once, before a solver's clock.
* :func:`fleets` and :func:`fleet_sites`: robots grouped by the sensors they carry, and the
  sites each such fleet clusters.
* :func:`clustered_routes`: the paper's routes (Alg. 1, 2) before the budget repair, one per
  robot; :func:`descended_start`: those routes repaired and taken to a local optimum, the quick
  start the peers' searches warm-start from.

Without coordinates (an EXPLICIT matrix), K-means runs on a classical multidimensional scaling
embedding of the cost matrix (:func:`site_points`).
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

from ..instance import Instance
from .construct import (
    assign_to_budgets,
    fill_idle_robots,
    greedy_routes,
    repair_budgets,
    route_through_depot,
)
from .two_opt import nearest_neighbour_tour

_ITERATION = re.compile(r"^Iteration (\d+), inertia ([-+0-9.eE]+)\.$", re.MULTILINE)


@dataclass(frozen=True)
class KMeans:
    """scikit-learn's K-means with the paper's settings by default (options as
    :class:`~mrta_opt.solvers.cluster_2opt.ClusterTwoOpt`'s, which checks them)."""

    max_iter: int = 100
    tol: float = 1e-4
    init: str = "random"
    n_init: int = 1

    def cluster(self, instance: Instance, seed: int) -> tuple[np.ndarray, list[float]]:
        """K-means labels of the sites (``labels[i]`` for ``instance.sites[i]``) and the
        within-cluster sum of squares per iteration (scikit-learn's own figures)."""
        return self.cluster_points(site_points(instance), instance.n_robots, seed)

    def cluster_points(
        self, points: np.ndarray, n_clusters: int, seed: int
    ) -> tuple[np.ndarray, list[float]]:
        """K-means labels of ``points`` into ``min(n_clusters, len(points))`` non-empty clusters
        (numbered by first appearance) and the inertia per iteration."""
        # scikit-learn takes about 1 s to import: only solves that cluster pay for it
        from sklearn.cluster import KMeans
        from sklearn.exceptions import ConvergenceWarning

        k = min(n_clusters, len(points))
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
        with _captured_stdout() as out, warnings.catch_warnings(), _one_thread():
            warnings.simplefilter("ignore", ConvergenceWarning)
            labels = km.fit_predict(points)
        inertia = [float(v) for _, v in _ITERATION.findall(out.getvalue())] or [float(km.inertia_)]
        # relabel clusters in order of first appearance, so output does not depend on sklearn ids
        ids, first = np.unique(labels, return_index=True)
        relabel = np.empty(int(labels.max()) + 1, dtype=np.int64)
        relabel[ids[np.argsort(first)]] = np.arange(len(ids))
        return _fill_empty_clusters(relabel[labels], k), inertia


_pools = None


def _one_thread():
    """A context limiting the thread pools (OpenMP, BLAS) to one thread. threadpoolctl finds
    the loaded pools once, at the first fit (scikit-learn has loaded its own by then; a pool
    loaded later is not limited); ``threadpool_limits(1)`` searched for them at every call,
    about 4 ms of a 40 ms ``cluster-ls`` solve of the paper's instances."""
    global _pools
    if _pools is None:
        from threadpoolctl import ThreadpoolController

        _pools = ThreadpoolController()
    return _pools.limit(limits=1)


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
    process: the loading a clustering solver's ``prepare`` does before the clock starts."""
    global _kmeans_loaded
    if not _kmeans_loaded:
        from .local_search import tiny_instance

        KMeans().cluster(tiny_instance(), 0)
        _kmeans_loaded = True


def site_points(instance: Instance) -> np.ndarray:
    """Points to cluster: site coordinates, or a classical MDS embedding of the costs."""
    return node_points(instance)[instance.sites]


def node_points(instance: Instance, dims: int = 3) -> np.ndarray:
    """Every node's coordinates, or without them a classical multidimensional scaling
    embedding of the symmetrised costs in ``dims`` dimensions (the nodes' positions that best
    keep their distances)."""
    if instance.coords is not None:
        return instance.coords
    d = (instance.cost + instance.cost.T) / 2
    n = len(d)
    j = np.eye(n) - 1.0 / n
    b = -0.5 * j @ (d**2) @ j
    w, v = np.linalg.eigh(b)
    top = np.argsort(w)[::-1][: min(n, dims)]
    emb = v[:, top] * np.sqrt(np.maximum(w[top], 0))
    if emb.shape[1] < dims:  # fewer nodes than dimensions
        emb = np.pad(emb, ((0, 0), (0, dims - emb.shape[1])))
    return emb


def fleets(instance: Instance) -> list[np.ndarray]:
    """Robots grouped by the sites they may serve (their sensors), in order of their first
    robot; one group of every robot when every robot may serve every site."""
    if instance.allowed is None:
        return [np.arange(instance.n_robots)]
    _, first, inverse = np.unique(instance.allowed, axis=0, return_index=True, return_inverse=True)
    inverse = np.reshape(inverse, -1)
    return [np.flatnonzero(inverse == g) for g in np.argsort(first, kind="stable")]


def fleet_sites(instance: Instance, groups: list[np.ndarray]) -> list[np.ndarray]:
    """The sites each fleet clusters: a site only one fleet may serve goes to it; a site
    several may serve, in index order, to the one of them with the fewest sites per robot so
    far (ties: the first)."""
    if len(groups) == 1:
        return [instance.sites]
    allowed = instance.allowed
    may = np.array([allowed[g[0], instance.sites] for g in groups])  # (fleets, n_sites)
    count = np.zeros(len(groups))
    size = np.array([len(g) for g in groups], dtype=float)
    owner = np.full(instance.n_sites, -1)
    forced = may.sum(axis=0) == 1
    owner[forced] = np.argmax(may[:, forced], axis=0)
    np.add.at(count, owner[forced], 1)
    for j in np.flatnonzero(~forced):
        options = np.flatnonzero(may[:, j])
        g = int(options[np.argmin(count[options] / size[options])])
        owner[j] = g
        count[g] += 1
    return [instance.sites[owner == g] for g in range(len(groups))]


def clustered_routes(
    instance: Instance,
    seed: int,
    kmeans: KMeans | None = None,
    *,
    big_cluster: int | None = None,
    polish: bool = True,
    trace: dict | None = None,
    stop: Callable[[], bool] | None = None,
) -> tuple[list[list[int]], list[float]]:
    """The paper's routes before the budget repair, one per robot (matrix indices), and the
    K-means inertia: K-means clusters (per sensor-compatible fleet, see the module notes), each
    routed by nearest neighbour, then 2-opt if ``polish`` and the cluster has at most
    ``big_cluster`` sites (``None``: any size), then given to robots (longest route to largest
    budget; by a minimum-cost assignment where robots travel at different costs). ``trace``
    gets each cluster's 2-opt costs (``two_opt_cost_<cluster>``)."""
    kmeans = KMeans() if kmeans is None else kmeans
    groups = fleets(instance)
    routes: list[list[int]] = [[] for _ in range(instance.n_robots)]
    inertia: list[float] = []
    index = 0  # clusters numbered over all fleets, in order
    points = site_points(instance) if len(groups) > 1 else None
    for group, sites in zip(groups, fleet_sites(instance, groups), strict=True):
        if len(sites) == 0:
            continue
        if len(groups) == 1:
            labels, inertia = kmeans.cluster(instance, seed)
        else:
            labels, part = kmeans.cluster_points(
                points[np.searchsorted(instance.sites, sites)], len(group), seed
            )
            inertia += part
        clusters = [sites[labels == c] for c in range(labels.max() + 1)]
        classes = sorted({int(instance.robot_class[k]) for k in group})
        tours: dict[int, list[list[int]]] = {}  # per cost class, each cluster's route
        for c in classes:
            matrix = instance.cost_classes[c]
            tours[c] = []
            for j, nodes in enumerate(clusters):
                polished = polish and (big_cluster is None or len(nodes) <= big_cluster)
                if not polished:
                    tour = nearest_neighbour_tour(instance.depot, nodes, matrix)
                else:
                    keyed = trace is not None and c == classes[0]
                    tour = route_through_depot(
                        instance,
                        nodes,
                        trace=trace if keyed else None,
                        key=f"two_opt_cost_{index + j}",
                        stop=stop,
                        cost=matrix,
                    )
                tours[c].append([int(v) for v in tour[1:-1]])
        index += len(clusters)
        if len(classes) == 1:
            own = tours[classes[0]] + [[] for _ in range(len(group) - len(clusters))]
            for k, route in zip(group, assign_to_budgets(instance, own, group), strict=True):
                routes[int(k)] = route
        else:
            for k, route in _assign_by_cost(instance, group, tours, len(clusters)):
                routes[k] = route
    return routes, inertia


def _assign_by_cost(
    instance: Instance, group: np.ndarray, tours: dict[int, list[list[int]]], n_clusters: int
) -> list[tuple[int, list[int]]]:
    """Clusters to the robots of ``group`` by a minimum-cost assignment: a cluster costs a robot
    its route in the robot's own costs; a route over the robot's budget costs more than any
    route that fits (so it is taken only if nothing else fits)."""
    from scipy.optimize import linear_sum_assignment

    m = len(group)
    price = np.zeros((m, m))  # robots x (clusters, then empty slots)
    over = np.zeros((m, m), dtype=bool)
    for i, k in enumerate(group):
        tour_of = tours[int(instance.robot_class[k])]
        for j in range(n_clusters):
            route = tour_of[j]
            price[i, j] = instance.route_cost(route, int(k))
            over[i, j] = not instance.fits(instance.route_length(route, int(k)), int(k))
    price[over] += price.sum() + 1.0
    rows, cols = linear_sum_assignment(price)
    out = []
    for i, j in zip(rows, cols, strict=True):
        k = int(group[i])
        out.append((k, list(tours[int(instance.robot_class[k])][j]) if j < n_clusters else []))
    return out


#: further clustering seeds :func:`paper_start` tries when the paper's budget repair is stuck
START_RETRIES = 3
#: :func:`paper_start`'s default: clusters larger than this skip the paper's 2-opt
BIG_CLUSTER = 300


def paper_start(
    instance: Instance,
    seed: int,
    *,
    big_cluster: int | None = BIG_CLUSTER,
    stop: Callable[[], bool] | None = None,
) -> tuple[list[list[int]] | None, str]:
    """The paper's solution as a start: K-means clusters routed by nearest neighbour + 2-opt
    (:func:`clustered_routes`), with its budget repair (per sensor-compatible fleet and in
    each robot's own costs, as ``cluster-2opt`` does). If the repair is stuck, the clustering
    with the next seeds (up to :data:`START_RETRIES`), then the nearest-task greedy. Returns
    ``(routes, message)``; routes ``None`` if all of them fail, or if ``stop()`` (a clock)
    turns true before one works (the 2-opt then stops early too). ``cluster-ls`` starts
    from it, and ``ga`` where none of its constructions meets the budgets."""
    first = ""
    for attempt in range(START_RETRIES + 1):
        if attempt and stop is not None and stop():
            return None, f"time limit: reached while building a start ({first})"
        routes, _ = clustered_routes(instance, seed + attempt, big_cluster=big_cluster, stop=stop)
        routes, message = repair_budgets(instance, routes, stop=stop)
        if routes is not None:
            routes, message = fill_idle_robots(instance, routes, message)
        if routes is not None:
            if attempt:
                message = "; ".join(
                    m
                    for m in (
                        f"start: the paper's clustering failed ({first}); "
                        f"clustered with seed {seed + attempt}",
                        message,
                    )
                    if m
                )
            return routes, message
        first = first or message
    if stop is not None and stop():
        return None, f"time limit: reached while building a start ({first})"
    routes = greedy_routes(instance, stop=stop)
    if sum(map(len, routes)) == instance.n_sites and (instance.allow_idle or all(routes)):
        return routes, f"start: the paper's clustering failed ({first}); greedy start"
    return None, first


def descended_start(
    instance: Instance, seed: int, stop: Callable[[], bool] | None = None
) -> list[list[int]] | None:
    """A quick, good start for a time-limited search (the peers' warm start): the paper's
    K-means clusters, each routed by nearest neighbour, budgets repaired, then the shared local
    search to a local optimum (until ``stop()``, a clock). ``None`` if the repair fails. It
    honours the instance's robot costs, task types and objective (those of the local search).
    """
    from .local_search import LocalSearch

    routes, _ = clustered_routes(instance, seed, polish=False)
    routes, message = repair_budgets(instance, routes, stop=stop)
    if routes is not None:
        routes, _ = fill_idle_robots(instance, routes, message)
    if routes is None:
        return None
    ls = LocalSearch(instance, routes)
    ls.descend(stop=stop)
    return ls.routes
