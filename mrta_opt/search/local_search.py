"""Budget-feasible local search over all robots' routes, shared by every solver that improves
routes.

Moves (each creates an arc between a site ``u`` and one of its ``k`` nearest sites ``v``, so one
pass costs about ``O(n k)``):

* intra-route **2-opt** (reverse a stretch of a route);
* **relocate / or-opt**: a segment of 1-3 sites moves next to ``v``, in its own or another
  route, in either orientation;
* **swap** of ``u`` with the site before or after ``v`` in another route;
* **2-opt\\*** between two routes: exchange their tails (arc ``u -> v``), or the variant that
  joins ``u``'s head to ``v``'s reversed head and the two reversed/forward tails.

Every move is priced exactly from prefix sums forward *and* backward along each route, so
asymmetric cost matrices are handled correctly (a reversed stretch is priced by its reversed
arcs). A move is applied only if it lowers the total cost (``instance.cost``), keeps each
changed route's length (``instance.length``: cost plus service times) within its robot's budget
(or, for a route already over it, no longer than before), and leaves no route empty unless
``instance.allow_idle``. So from a budget-feasible solution the result is budget-feasible and
never costlier.

:class:`LocalSearch` also offers :meth:`LocalSearch.perturb`, iterated ruin-and-recreate with
simulated-annealing acceptance, which ``cluster-ls`` uses.

One descent is a queue of sites (don't-look bits): all sites at first, then only the sites next
to arcs a move changed. Each site's moves cost ``O(k)`` evaluations of ``O(1)`` each (prefix
sums); applying a move rebuilds the one or two routes it changes, ``O(route length)``, reading
the cost matrix only at the new arcs. Memory beyond the cost matrix is ``O(m n)`` (route arrays
sized for the worst case) plus ``O(n k)`` for the neighbour lists.

The kernels are compiled with numba (:mod:`mrta_opt.search._kernels`); a cold first call
compiles them once (some seconds) and caches them on disk (``__pycache__``); in a new process,
loading them from that cache still takes a fraction of a second. :func:`load_kernels` does
either up front, so that it is not charged to a search's time limit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from .._jit import lazy_module
from ..instance import Instance

K = lazy_module("mrta_opt.search._kernels")  # imports numba on first use, not at import time

#: Default number of nearest neighbours per site.
NEIGHBOURS = 16
#: Moves between two reads of a descent's ``stop`` clock (a few milliseconds at 10,000 sites).
MOVES_PER_CHECK = 500


def neighbour_lists(instance: Instance, k: int = NEIGHBOURS) -> np.ndarray:
    """``(n_nodes, k)`` array: row ``u`` holds the ``k`` sites nearest to ``u`` by
    ``instance.cost[u, :]``, nearest first (``-1``-padded when there are fewer sites)."""
    k = max(1, min(int(k), instance.n_sites))
    return K.nearest(_frozen(instance.cost), np.array(instance.sites, dtype=np.int64), k)


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only C-contiguous float view (a copy only if needed). The kernels see one array
    type whatever the instance holds, so numba compiles (and caches) them once."""
    a = np.ascontiguousarray(a, dtype=float)
    if a.flags.writeable:
        a = a.view()
        a.setflags(write=False)
    return a


class LocalSearch:
    """The search state of one solution: flat route arrays the compiled kernels work on.

    Parameters
    ----------
    instance
        The instance.
    routes
        A budget-feasible solution: one list of site matrix indices per robot.
    neighbours
        ``k``, the number of nearest sites each site's moves look at.
    neighbour_table
        A precomputed :func:`neighbour_lists` table (overrides ``neighbours``).
    """

    def __init__(
        self,
        instance: Instance,
        routes: Sequence[Sequence[int]],
        *,
        neighbours: int = NEIGHBOURS,
        neighbour_table: np.ndarray | None = None,
    ) -> None:
        self.instance = instance
        n, m = instance.n_nodes, instance.n_robots
        if len(routes) != m:
            raise ValueError(f"routes: need {m} routes, got {len(routes)}")
        self.nbr = (
            neighbour_lists(instance, neighbours)
            if neighbour_table is None
            else np.array(neighbour_table, dtype=np.int64)
        )
        cap = n + 2
        self.R = np.full((m, cap), instance.depot, dtype=np.int64)
        self.L = np.zeros(m, dtype=np.int64)
        self.ro = np.full(n, -1, dtype=np.int64)
        self.po = np.zeros(n, dtype=np.int64)
        self.P = np.zeros((4, m, cap))
        self.Rs = np.zeros_like(self.R)
        self.Ls = np.zeros_like(self.L)
        self.Rb = np.zeros_like(self.R)
        self.Lb = np.zeros_like(self.L)
        self.dirty = np.zeros(m, dtype=np.bool_)
        self.active = np.zeros(n, dtype=np.bool_)
        self.queue = np.zeros(n + 1, dtype=np.int64)
        self.qs = np.zeros(2, dtype=np.int64)
        self.removed = np.zeros(n, dtype=np.bool_)
        self.Ps = np.zeros_like(self.P)
        self.B = np.zeros((2, cap + 8), dtype=np.int64)
        self.BP = np.zeros((2, 4, cap + 8))
        self.segs = np.zeros((2, self.nbr.shape[1] + 8, 4), dtype=np.int64)
        self.out = np.zeros(self.nbr.shape[1] + 2, dtype=np.int64)
        self.mv = np.zeros(8, dtype=np.int64)
        self.sites = np.array(instance.sites, dtype=np.int64)
        self.cost = _frozen(instance.cost)
        self.length = self.cost if instance.length is instance.cost else _frozen(instance.length)
        self.budget = _frozen(instance.budget_limits)
        scale = float(np.mean(self.cost[instance.depot])) if n > 1 else 1.0
        self.eps = 1e-9 * max(1.0, scale)
        self.load(routes)

    # -- state ----------------------------------------------------------------------------------
    def load(self, routes: Sequence[Sequence[int]]) -> None:
        """Replace the current solution by ``routes``."""
        seen = np.zeros(self.instance.n_nodes, dtype=bool)
        for k, route in enumerate(routes):
            r = np.asarray(route, dtype=np.int64)
            if r.size and (seen[r].any() or (r == self.instance.depot).any()):
                raise ValueError("routes: a site appears twice, or the depot inside a route")
            seen[r] = True
            self.L[k] = r.size
            self.R[k, 0] = self.instance.depot
            self.R[k, 1 : r.size + 1] = r
            self.R[k, r.size + 1] = self.instance.depot
            K.refresh(k, self.R, self.L, self.ro, self.po, self.P, self.cost, self.length)
        self.dirty[:] = False
        self._best_cost: float | None = None

    @property
    def routes(self) -> list[list[int]]:
        """The current routes (site matrix indices per robot)."""
        return [self.R[k, 1 : self.L[k] + 1].tolist() for k in range(len(self.L))]

    @property
    def total_cost(self) -> float:
        return float(K.total_cost(self.R, self.L, self.P))

    # -- search ---------------------------------------------------------------------------------
    def descend(self, max_moves: int | None = None, stop: Callable[[], bool] | None = None) -> int:
        """Apply improving moves until none is left (a local optimum), ``max_moves`` were
        applied, or ``stop()`` is true (a clock, read every :data:`MOVES_PER_CHECK` moves);
        returns how many moves were applied."""
        self.active[:] = False
        self.active[self.sites] = True
        self.queue[: len(self.sites)] = self.sites
        self.qs[:] = (0, len(self.sites))
        limit = (1 << 62) if max_moves is None else int(max_moves)
        moves = 0
        while moves < limit:
            # the queue carries over between chunks: chunked, the descent is the same one
            chunk = limit - moves if stop is None else min(limit - moves, MOVES_PER_CHECK)
            done = K.descend(
                self.R, self.L, self.ro, self.po, self.P, self.cost, self.length, self.budget,
                self.nbr, self.instance.allow_idle, self.active, self.queue, self.qs, chunk,
                self.dirty, self.Rs, self.Ls, self.Ps, self.B, self.BP, self.segs, self.mv,
                self.eps,
            )  # fmt: skip
            moves += int(done)
            if done < chunk or (stop is not None and stop()):
                break
        K.drain(self.active, self.queue, self.qs)
        K.commit(self.dirty)
        return moves

    def perturb(
        self,
        iterations: int,
        *,
        seed: int,
        remove: int = 10,
        temperature: tuple[float, float] = (0.0, 0.0),
    ) -> tuple[float, np.ndarray]:
        """``iterations`` rounds of ruin-and-recreate (remove a random site and its ``remove - 1``
        nearest, reinsert each at its cheapest feasible place) followed by a descent; a round is
        kept if it improves, or by the simulated-annealing rule at a temperature falling linearly
        over the rounds from ``temperature[0]`` to ``temperature[1]`` (cost units), else undone.

        The state ends at the last accepted solution; :meth:`best_routes` is the best seen
        (including the starting one). Returns ``(best cost, best cost after each round)``.
        Deterministic for a given ``seed``.
        """
        if self._best_cost is None:
            self._best_cost = self.total_cost
            self.Rb[:] = self.R
            self.Lb[:] = self.L
        trace = np.zeros(max(0, int(iterations)))
        remove = int(max(1, min(remove, self.instance.n_sites, self.nbr.shape[1] + 1)))
        best = K.perturb_search(
            self.R, self.L, self.ro, self.po, self.P, self.cost, self.length, self.budget,
            self.nbr, self.instance.allow_idle, self.active, self.queue, self.qs,
            int(iterations), int(seed),
            remove, float(temperature[0]), float(temperature[1]), self.dirty, self.Rs, self.Ls,
            self.Ps, self.B, self.BP, self.segs, self.out, self.mv, self.eps, self.removed,
            self.sites, self.Rb, self.Lb, float(self._best_cost), trace,
        )  # fmt: skip
        self._best_cost = float(best)
        return self._best_cost, trace

    def best_routes(self) -> list[list[int]]:
        """The best solution :meth:`perturb` has seen (the current one if it never ran)."""
        if self._best_cost is None or self._best_cost > self.total_cost:
            return self.routes
        return [self.Rb[k, 1 : self.Lb[k] + 1].tolist() for k in range(len(self.Lb))]


def local_search(
    instance: Instance,
    routes: Sequence[Sequence[int]],
    *,
    neighbours: int = NEIGHBOURS,
    max_moves: int | None = None,
) -> list[list[int]]:
    """Improve a budget-feasible solution to a local optimum of the moves above.

    Parameters
    ----------
    instance
        The instance.
    routes
        One list of site matrix indices per robot, each within its budget.
    neighbours
        Nearest sites each site's moves look at.
    max_moves
        Stop after this many moves (``None``: to the local optimum).

    Returns
    -------
    New routes: the same sites, each exactly once, every route within its budget, no route
    emptied unless the instance allows idle robots, and a total cost no higher than the input's.
    """
    ls = LocalSearch(instance, routes, neighbours=neighbours)
    ls.descend(max_moves)
    return ls.routes


_kernels_loaded = False


def load_kernels() -> None:
    """Load the compiled kernels (compiling them if the disk cache is cold), once per process.

    Runs a short search on a tiny instance, so every kernel a search calls is loaded for the
    argument types it is called with (:func:`_frozen` makes those the same for every instance).
    Solvers call it in :meth:`~mrta_opt.solvers.BaseSolver.prepare`, before their clock starts.
    """
    global _kernels_loaded
    if _kernels_loaded:
        return
    ls = LocalSearch(tiny_instance(), [[1, 2, 3], [4, 5, 6]])
    ls.descend()
    ls.perturb(2, seed=0)
    ls.best_routes()
    _kernels_loaded = True


def tiny_instance() -> Instance:
    """Six sites on a circle around the depot, two robots with a budget: for loading kernels."""
    angle = np.linspace(0.0, 2 * np.pi, 6, endpoint=False)
    coords = np.vstack([[0.0, 0.0], 10 * np.column_stack([np.cos(angle), np.sin(angle)])])
    cost = np.hypot(*(coords[:, None, :] - coords[None, :, :]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=coords, n_robots=2, budgets=100.0, name="tiny")
