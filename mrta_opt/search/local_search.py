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
arcs). Robots may travel at different costs (``instance.cost_classes``): every route keeps its
prefix sums in every robot's costs, so a stretch that moves to another robot (a relocated
segment, a 2-opt* tail, reversed or not) is priced in the costs of the robot that takes it, in
``O(1)``.

A move is applied only if it improves the instance's objective (``instance.objective``):

* **sum** (Eq. 1): it lowers the total cost;
* **makespan**: it lowers ``(longest route, total)`` lexicographically, as LKH-3 ranks its
  min-max mTSP tours (penalty = the longest route, then the cost). The longest of the routes a
  move leaves alone is read from the three costliest routes, so a move costs ``O(1)`` for any
  fleet size; when a descent's queue runs dry, the longest route's sites are queued again (a
  move that takes work off it may have become improving because another route got shorter).

It must also keep each changed route's length (robot ``k``'s own costs plus service times)
within its robot's budget (or, for a route already over it, no longer than before), give a site
only to a robot that may serve it (``instance.allowed``: its sensors), and leave no route empty
unless ``instance.allow_idle``. So from a budget-feasible, sensor-feasible solution the result
is feasible too and never worse by the objective.

:class:`LocalSearch` also offers :meth:`LocalSearch.perturb`, iterated ruin-and-recreate with
simulated-annealing acceptance, which ``cluster-ls`` uses; for the makespan its reinsertion puts
a site where the longest route stays shortest (then where it is cheapest), and half of its ruin
steps start on the longest route.

One descent is a queue of sites (don't-look bits): all sites at first, then only the sites next
to arcs a move changed. Each site's moves cost ``O(k)`` evaluations of ``O(1)`` each (prefix
sums); applying a move rebuilds the one or two routes it changes, ``O(route length)``, reading
the cost matrix only at the new arcs. Memory beyond the cost matrices is ``O(C m n)`` for ``C``
distinct robot cost matrices (route arrays sized for the worst case; ``C = 1`` when robots
travel alike), ``O(S m n)`` more for ``S`` distinct sensor sets on typed instances, plus
``O(n k)`` for the neighbour lists.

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
from ..objective import Objective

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


def _frozen(a: np.ndarray, dtype=float) -> np.ndarray:
    """A read-only C-contiguous view (a copy only if needed). The kernels see one array type
    whatever the instance holds, so numba compiles (and caches) them once."""
    a = np.ascontiguousarray(a, dtype=dtype)
    if a.flags.writeable:
        a = a.view()
        a.setflags(write=False)
    return a


class LocalSearch:
    """The search state of one solution: flat route arrays the compiled kernels work on.

    Everything comes from the instance: its objective (moves are ranked by the total for
    min-sum, by ``(longest route, total)`` for the makespan), each robot's own costs and
    budget, and which robots may serve which sites (a move never gives a site to a robot that
    lacks its sensors).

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
        classes = len(instance.cost_classes)
        cap = n + 2
        self.R = np.full((m, cap), instance.depot, dtype=np.int64)
        self.L = np.zeros(m, dtype=np.int64)
        self.ro = np.full(n, -1, dtype=np.int64)
        self.po = np.zeros(n, dtype=np.int64)
        self.P = np.zeros((classes, 4, m, cap))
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
        self.BP = np.zeros((2, classes, 4, cap + 8))
        self.segs = np.zeros((2, self.nbr.shape[1] + 8, 4), dtype=np.int64)
        self.out = np.zeros(self.nbr.shape[1] + 2, dtype=np.int64)
        self.mv = np.zeros(8, dtype=np.int64)
        self.sites = np.array(instance.sites, dtype=np.int64)
        # (C, n, n): one matrix per cost class (C = 1, cost[None], when robots travel alike)
        self.cost = _frozen(instance.cost_classes)
        self.length = (
            self.cost if not instance.service_times.any() else _frozen(instance.class_lengths)
        )
        self.robot_class = _frozen(instance.robot_class, np.int64)
        self.budget = _frozen(instance.budget_limits)
        typed = instance.allowed is not None
        if typed:  # robots with the same sensors share a row of ``allow``
            rows, of = np.unique(instance.allowed, axis=0, return_inverse=True)
        else:
            rows, of = np.ones((1, n), dtype=np.bool_), np.zeros(m, dtype=np.int64)
        self.allow = _frozen(rows, np.bool_)
        self.sensor_class = _frozen(np.reshape(of, -1), np.int64)
        # ``None`` unless the instance has the feature: the kernels are compiled without it
        self.NA = np.zeros((len(rows), m, cap), dtype=np.int64) if typed else None
        self.NAs = np.zeros_like(self.NA) if typed else None
        self.makespan = instance.objective is Objective.MAKESPAN
        self.tv = np.zeros(3) if self.makespan else None
        scale = float(np.mean(self.cost[:, instance.depot])) if n > 1 else 1.0
        self.eps = 1e-9 * max(1.0, scale)
        self.top = np.full(3, -1, dtype=np.int64)
        self.bkey = np.zeros(2)
        # the tuples the kernels take (see mrta_opt.search._kernels)
        self.dat = (
            self.cost, self.length, self.robot_class, self.budget, self.nbr, self.allow,
            self.sensor_class,
        )  # fmt: skip
        self.st = (self.R, self.L, self.ro, self.po, self.P)
        self.bk = (self.dirty, self.Rs, self.Ls, self.Ps)
        self.scr = (self.B, self.BP, self.segs, self.mv, self.top)
        self.qu = (self.active, self.queue, self.qs)
        # one symmetric matrix: the descent may skip the 2-opt(*) moves its bound rules out
        sym = classes == 1 and bool(instance.symmetric)
        self.cfg = (bool(instance.allow_idle), float(self.eps), sym)
        self.load(routes)

    # -- state ----------------------------------------------------------------------------------
    def load(self, routes: Sequence[Sequence[int]], *, keep_best: bool = False) -> None:
        """Replace the current solution by ``routes``; ``keep_best``: :meth:`best_routes` stays
        the best seen so far (else the search's best starts again from ``routes``)."""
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
            K.refresh(k, self.st, self.dat, self.NA)
        self.dirty[:] = False
        if not keep_best:
            self._best_key: tuple[float, float] | None = None

    @property
    def routes(self) -> list[list[int]]:
        """The current routes (site matrix indices per robot)."""
        return [self.R[k, 1 : self.L[k] + 1].tolist() for k in range(len(self.L))]

    @property
    def total_cost(self) -> float:
        """The sum of the route costs (each in its robot's own costs)."""
        return float(K.total_cost(self.st, self.robot_class))

    @property
    def route_costs(self) -> list[float]:
        """Each robot's route cost, in its own costs."""
        m = len(self.L)
        return [float(self.P[self.robot_class[k], 0, k, self.L[k] + 1]) for k in range(m)]

    @property
    def objective_value(self) -> float:
        """The instance's objective of the current routes: the total, or the longest route."""
        return max(self.route_costs, default=0.0) if self.makespan else self.total_cost

    @property
    def key(self) -> tuple[float, float]:
        """What solutions are ranked by, smallest best: ``(objective value, total)``."""
        return self.objective_value, self.total_cost

    def _better(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether key ``a`` is strictly better than key ``b`` (by more than rounding)."""
        if self.makespan and a[0] < b[0] - self.eps:
            return True
        return a[0] <= b[0] + (self.eps if self.makespan else 0.0) and a[1] < b[1] - self.eps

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
                self.st, self.dat, self.cfg, self.qu, self.bk, self.scr, self.NA, self.NAs,
                self.tv, chunk,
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
        weight: float | None = None,
    ) -> tuple[float, np.ndarray]:
        """``iterations`` rounds of ruin-and-recreate (remove a random site and its ``remove - 1``
        nearest, reinsert each at its best feasible place) followed by a descent; a round is
        kept if it improves the objective, or by the simulated-annealing rule at a temperature
        falling linearly over the rounds from ``temperature[0]`` to ``temperature[1]`` (cost
        units), else undone. For the makespan a worse round's change is ``d longest + weight *
        d total`` (``weight`` default ``1 / m``).

        The state ends at the last accepted solution; :meth:`best_routes` is the best seen
        (including the starting one). Returns ``(best objective value, best value after each
        round)``. Deterministic for a given ``seed``.
        """
        if self._best_key is None:
            self._best_key = self.key
            self.Rb[:] = self.R
            self.Lb[:] = self.L
        trace = np.zeros(max(0, int(iterations)))
        remove = int(max(1, min(remove, self.instance.n_sites, self.nbr.shape[1] + 1)))
        w = 1.0 / self.instance.n_robots if weight is None else float(weight)
        self.bkey[:] = self._best_key
        best = K.perturb_search(
            self.st, self.dat, self.cfg, self.qu, self.bk, self.scr, self.NA, self.NAs, self.tv,
            int(iterations), int(seed), remove, float(temperature[0]), float(temperature[1]), w,
            self.out, self.removed, self.sites, self.Rb, self.Lb, self.bkey, trace,
        )  # fmt: skip
        self._best_key = (float(self.bkey[0]), float(self.bkey[1]))
        return float(best), trace

    def best_routes(self) -> list[list[int]]:
        """The best solution :meth:`perturb` has seen (the current one if it never ran)."""
        if self._best_key is None:
            return self.routes
        if self.makespan:
            if self._better(self.key, self._best_key):
                return self.routes
        elif self._best_key[1] > self.total_cost:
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


_kernels_loaded: set[tuple[bool, bool]] = set()


def kernel_variant(instance: Instance) -> tuple[bool, bool]:
    """Which compiled variant of the kernels ``instance`` runs: ``(task types, makespan)``.
    Robot-specific costs need none of their own (the number of cost matrices is data)."""
    return instance.allowed is not None, instance.objective is Objective.MAKESPAN


def load_kernels(instance: Instance | None = None) -> None:
    """Load the compiled kernels (compiling them if the disk cache is cold), once per process.

    Runs a short search on a tiny instance, so every kernel a search calls is loaded for the
    argument types it is called with (:func:`_frozen` makes those the same for every instance).
    The kernels are compiled apart for task types and for the makespan (see
    :mod:`mrta_opt.search._kernels`): without ``instance`` the min-sum variant on identical
    robots is loaded, with it the variant ``instance`` needs (:func:`kernel_variant`).
    Solvers call it in :meth:`~mrta_opt.solvers.BaseSolver.prepare`, before their clock starts,
    and with the instance before they search it.
    """
    variant = (False, False) if instance is None else kernel_variant(instance)
    if variant in _kernels_loaded:
        return
    typed, makespan = variant
    ls = LocalSearch(tiny_instance(types=typed, makespan=makespan), [[4, 5, 6], [1, 2, 3]])
    ls.descend()
    ls.perturb(2, seed=0)
    ls.best_routes()
    _kernels_loaded.add(variant)


def tiny_instance(*, types: bool = False, makespan: bool = False) -> Instance:
    """Six sites on a circle around the depot, two robots with a budget: for loading kernels
    (with ``types``, robot 1 can serve only sites 1-3; with ``makespan``, that objective)."""
    angle = np.linspace(0.0, 2 * np.pi, 6, endpoint=False)
    coords = np.vstack([[0.0, 0.0], 10 * np.column_stack([np.cos(angle), np.sin(angle)])])
    cost = np.hypot(*(coords[:, None, :] - coords[None, :, :]).transpose(2, 0, 1))
    typed = {}
    if types:
        site_types = [frozenset()] + [frozenset({"A"})] * 3 + [frozenset({"B"})] * 3
        typed = {"site_types": site_types, "robot_sensors": [{"A", "B"}, {"A"}]}
    return Instance(
        cost=cost,
        coords=coords,
        n_robots=2,
        budgets=100.0,
        name="tiny",
        objective="makespan" if makespan else "sum",
        **typed,
    )
