"""Routing one robot's sites well: chained Lin-Kernighan on a closed route (a TSP through the
depot), for symmetric costs.

The local search's 2-opt and or-opt moves, with ruin-and-recreate, settle who serves which site
but stop short of a good order on a long route: at 1,000 sites x 8 robots the min-sum optimum
puts 993 sites on one robot, and the whole gap to LKH-3 was that route's order.
:func:`improve_route` runs chained LK (:mod:`mrta_opt.search._lk`) on it. A new order keeps
a route's sites and its service time, so a shorter route is still within its budget and
serves the same sensors: the move is feasible whatever the instance asks, and it never
lengthens a route, so neither objective gets worse. A route of :data:`MERGE_SITES` to
:data:`MERGE_MAX_SITES` sites gets :data:`MERGE_LINES` runs of chained LK, one from the route's
order and the others from random orders of its sites (:data:`MERGE_FROM_RANDOM`), and then the
best tour in the union of their edges (:func:`merge_tours`, tour merging). Each node's
candidates are its 8 alpha-nearest nodes, as in LKH (:func:`_candidates`; above
:data:`ALPHA_MAX_SITES` sites among its 16 nearest, from an ascent on the graph of those).

Where no budget, sensor, start or robot's own cost tells the robots apart and the sum is the
objective (:func:`jointly`), :func:`polish` ends with chained LK on all routes as one tour
through ``m`` copies of the depot, LKH-3's model of the min-sum mTSP: the same kernel, whose
cost between two copies is infinite, so no route gets empty. Its moves also take sites from
one route to another, which changes who serves which site where the local search had
settled it: a robot that serves one site near the depot may take a chain of them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from .._jit import lazy_module
from ..instance import Instance
from ..objective import Objective

K = lazy_module("mrta_opt.search._lk")
KS = lazy_module("mrta_opt.search._kernels")  # the local search's: its neighbour lists

#: candidates per node (its nearest nodes on the route)
CANDIDATES = 8
#: candidates per node by alpha-nearness (:func:`_candidates`); 0: nearest nodes everywhere
ALPHA_CANDIDATES = 8
#: subgradient steps of the 1-tree ascent behind the alpha values
ALPHA_STEPS = 100
#: above this many sites the ascent runs on each node's :data:`ALPHA_POOL` nearest alone (the
#: dense one is O(n²) a step), and each node's candidates are the least alphas among them
ALPHA_MAX_SITES = 2000
ALPHA_POOL = 16
#: the ascent's cost, nanoseconds per step and squared node (measured: 1.1 at 1,000 nodes, 1.7
#: at 1,500 and 2,000)
ASCENT_NS = 1.7
#: the sparse ascent's, nanoseconds per step, node and pool entry (100-150 measured at 10,000
#: nodes: 15-24 ms a step)
SPARSE_ASCENT_NS = 150.0
#: what either costs once, nanoseconds per squared node (the costs or the pool, the last 1-tree,
#: the alpha sweep: 0.5 s at 10,000 nodes)
ALPHA_FIXED_NS = 10.0
#: under a clock, the ascent takes at most this share of a route's time: fewer steps, and
#: below :data:`ALPHA_MIN_STEPS` the nearest nodes instead
ALPHA_SHARE = 0.25
ALPHA_MIN_STEPS = 50
#: alternatives tried for an LK move's first steps (backtracking), one at the deeper ones
BREADTH = (5, 3)
#: alternatives tried for the ``t3`` and the ``(t5, t6)`` of LK's alternate first step (a 3-opt
#: move, tried from a node where no LK move gains; ``(0, 0)``: none), and for each step after it
ALT_BREADTH = (4, 3)
ALT_CONTINUE = (1,)
#: flips at most in one LK move
MAX_DEPTH = 50
#: a kick's tour is kept if it costs at most this many mean edges more than the tour before it
#: (0: no costlier, the rule of Applegate et al.); the best tour is kept apart. One run of 4 s
#: on the 993-site routes of 1,000 x 8 (seeds 0-4, 8 runs each) ended 0.055% over LKH's tour
#: against 0.106% with 0, which stalls after 1-2 s; whole 5 s solves, seeds 0-19 (30 a side)
#: +0.038% against +0.049% over LKH-3; 0.2 was no better
ACCEPT = 0.1
#: random steps on the candidate graph from a kick's first node to each of its other two
WALK = 50
#: kicks per call into the kernel (the clock is read between)
_CHUNK = 200
#: a route of this many sites or more, up to :data:`MERGE_MAX_SITES`, gets several chained-LK
#: runs, then their merge
MERGE_SITES = 200
#: above this many sites a route keeps one run: at 10,000 x 20 (one route of 9,981 sites, 30 s)
#: four runs of a quarter of the time each were weaker, and their merge took 3.7 s for no gain
MERGE_MAX_SITES = 2000
#: the chained-LK runs (lines) of such a route, each with its own seed
MERGE_LINES = 4
#: whether the runs after the first start from random orders of the route's sites (the first
#: from the route's own order): their tours differ more, and the merge finds more in the union
#: of their edges (993-site routes of 1,000 x 8, 3.5 s: 0.028% over LKH's tour against 0.065%)
MERGE_FROM_RANDOM = True
#: the share of such a route's time kept for the merge (its MIP: 0.1-0.3 s at 1,000 sites)
MERGE_SHARE = 0.15
#: the share of :func:`polish`'s time for chained LK on all routes as one tour, where
#: :func:`jointly` allows it
JOINT_SHARE = 0.2
#: the merge's time limit where no clock is set (kicks instead of seconds)
MERGE_LIMIT = 10.0


class TourImprover:
    """Chained LK on one closed route, kept between calls so that it can run in slices.

    Parameters
    ----------
    cost
        The robot's ``(n, n)`` cost matrix (symmetric).
    route
        The route's sites (matrix indices), in order; the depot is added at both ends. The
        depot may appear in it too: a giant tour of several routes (:func:`polish` where
        :func:`jointly` allows it), whose copies of the depot are never joined by an edge.
    depot
        The depot's matrix index.
    seed
        Seeds the kicks.
    cand
        Candidate lists from another improver of the same ``route`` (:attr:`cand`), else
        :func:`_candidates`.
    seconds
        The route's time, of which the candidates' ascent takes at most :data:`ALPHA_SHARE`.
    """

    def __init__(
        self,
        cost: np.ndarray,
        route: Sequence[int],
        depot: int,
        *,
        seed: int = 0,
        cand: np.ndarray | None = None,
        seconds: float | None = None,
    ):
        # read-only, C-contiguous: the kernels see one array type, so they compile once
        self.cost = np.ascontiguousarray(cost, dtype=float).view()
        self.cost.setflags(write=False)
        self.depot = int(depot)
        self.nodes = np.array([depot, *route], dtype=np.int64)
        n = self.nodes.size
        self.t = np.arange(n, dtype=np.int64)
        self.pos = np.arange(n, dtype=np.int64)
        #: whether the route's costs are symmetric; chained LK runs only if they are
        self.symmetric = bool(K.is_symmetric(self.cost, self.nodes))
        if cand is None:
            if self.symmetric:
                cand = _candidates(self.cost, self.nodes, self.depot, seconds)
            else:  # no LK, no ascent
                cand = _nearest(self.cost, self.nodes, self.depot)
        self.cand = cand
        self.work = np.full(2, np.nan)  # the current tour's cost, the best's
        self.best = self.t.copy()
        self.seed = int(seed)
        self.kicks = 0
        scale = float(np.mean(self.cost[self.depot, self.nodes])) if n > 1 else 1.0
        self.eps = 1e-9 * max(1.0, scale)

    def start(self, route: Sequence[int]) -> None:
        """Start from ``route``, the same sites (and copies) in another order, keeping the
        candidate lists."""
        where: dict[int, list[int]] = {}
        for p in range(self.nodes.size - 1, 0, -1):
            where.setdefault(int(self.nodes[p]), []).append(p)
        self.t[0] = 0
        self.t[1:] = [where[int(v)].pop() for v in route]
        self.pos[self.t] = np.arange(self.nodes.size)
        self.best[:] = self.t
        self.work[:] = np.nan

    def run(self, kicks: int) -> float:
        """``kicks`` more kicks (the first call descends to an LK local optimum first); returns
        the route's cost (unchanged when its costs are not symmetric)."""
        if not self.symmetric:
            return _cost(self.cost, self.depot, self.route)
        seed = (self.seed * 1_000_003 + self.kicks * 7919 + 17) % (2**31 - 1)
        self.kicks += int(kicks)
        cost = K.chained_lk(
            self.t, self.pos, self.cost, self.nodes, self.cand, int(kicks), int(seed), WALK,
            np.array(BREADTH, dtype=np.int64), MAX_DEPTH, self.eps, self.work,
            np.array(ALT_BREADTH, dtype=np.int64), np.array(ALT_CONTINUE, dtype=np.int64),
            ACCEPT, self.best,
        )  # fmt: skip
        return float(cost)

    @property
    def route(self) -> list[int]:
        """The route's sites in the best order found (from the depot)."""
        p = int(np.flatnonzero(self.best == 0)[0])
        order = np.concatenate([self.best[p + 1 :], self.best[:p]])
        return self.nodes[order].tolist()


def _candidates(
    cost: np.ndarray, nodes: np.ndarray, depot: int, seconds: float | None = None
) -> np.ndarray:
    """Each node's candidates, by position in ``nodes``: its :data:`ALPHA_CANDIDATES`
    alpha-nearest nodes (LKH's choice, :func:`~mrta_opt.search._lk.alpha_nearest`, with
    :data:`ALPHA_STEPS` steps of ascent towards the cost of ``nodes`` as a tour). On a route of
    more than :data:`ALPHA_MAX_SITES` sites, the ascent and the alphas are those of the graph of
    each node's :data:`ALPHA_POOL` nearest (:func:`~mrta_opt.search._lk.sparse_alpha_nearest`).
    With ``seconds``, the route's time, the ascent takes at most :data:`ALPHA_SHARE` of it, by
    the estimates :data:`ASCENT_NS`, :data:`SPARSE_ASCENT_NS` and :data:`ALPHA_FIXED_NS`, with
    fewer steps; below :data:`ALPHA_MIN_STEPS` steps, and where the sparse graph does not span
    the route, the candidates are the nearest nodes (:func:`_nearest`)."""
    n = nodes.size
    if not ALPHA_CANDIDATES or ALPHA_CANDIDATES >= n - 1:
        return _nearest(cost, nodes, depot)
    dense = n <= ALPHA_MAX_SITES + 1
    per_step = ASCENT_NS * n * n if dense else SPARSE_ASCENT_NS * n * ALPHA_POOL
    steps = ALPHA_STEPS
    if seconds is not None:
        spare = ALPHA_SHARE * seconds - 1e-9 * ALPHA_FIXED_NS * n * n
        steps = min(steps, int(max(0.0, spare) / (1e-9 * per_step)))
    if steps < ALPHA_MIN_STEPS:
        return _nearest(cost, nodes, depot)
    upper = K.tour_cost(np.arange(n), cost, nodes)
    if dense:
        return K.alpha_nearest(cost, nodes, ALPHA_CANDIDATES, steps, upper)
    pool = _nearest(cost, nodes, depot, ALPHA_POOL)
    cand = K.sparse_alpha_nearest(cost, nodes, pool, ALPHA_CANDIDATES, steps, upper)
    return _nearest(cost, nodes, depot) if cand is None else cand


def _nearest(cost: np.ndarray, nodes: np.ndarray, depot: int, k: int = CANDIDATES) -> np.ndarray:
    """Each node's ``k`` nearest on the route, by position in ``nodes``, the
    depot's copies counting as one node: a site near the depot lists every copy (one of them
    is where a route ends next to it) and still its nearest sites."""
    copies = int(np.count_nonzero(nodes == depot))
    cand = KS.nearest_of(cost, nodes, nodes, k + copies - 1)
    if copies > 1:
        real = cand >= 0
        copy = real & (nodes[np.maximum(cand, 0)] == depot)
        later_copy = copy & (np.cumsum(copy, axis=1) > 1)
        distinct = np.cumsum(real & ~later_copy, axis=1)  # nodes counted so far, in order
        cand = np.where(real & (distinct <= k), cand, -1)
    return cand


def improve_route(
    cost: np.ndarray,
    route: Sequence[int],
    depot: int,
    *,
    kicks: int,
    seed: int = 0,
    stop: Callable[[], bool] | None = None,
) -> list[int]:
    """``route`` reordered by chained LK with ``kicks`` kicks, or fewer if ``stop()`` (a
    clock, read every few hundred kicks) turns true; never costlier than ``route``, and
    ``route`` itself where the costs on it are not symmetric."""
    return improve_routes([cost], [route], depot, kicks=[kicks], seed=seed, stop=stop)[0]


def improve_routes(
    costs: Sequence[np.ndarray],
    routes: Sequence[Sequence[int]],
    depot: int,
    *,
    kicks: Sequence[int] | None = None,
    seconds: float | None = None,
    seed: int = 0,
    stop: Callable[[], bool] | None = None,
    runs: int = MERGE_LINES,
) -> list[list[int]]:
    """Each route reordered by chained LK in its robot's costs ``costs[k]``: ``kicks[k]``
    kicks, or, with ``seconds``, that much time shared among the routes in proportion to
    their sizes (the time a route leaves unused goes to the next); either way no longer than
    ``stop()`` (a clock) allows. A route never gets costlier; routes of fewer than three sites,
    and routes whose costs are not symmetric, come back as they were. A route of
    :data:`MERGE_SITES` to :data:`MERGE_MAX_SITES` sites gets ``runs`` runs (1: no merging) that
    share its kicks or its time (less :data:`MERGE_SHARE` of it), the first from the route's
    order and the others, if :data:`MERGE_FROM_RANDOM` and the route holds no copy of the depot,
    from random orders of its sites (seeded by ``seed``); then :func:`merge_tours`, then, under a
    clock, chained LK from the merged tour in whatever time the merge left."""
    if kicks is None and seconds is None:
        raise ValueError("improve_routes: give kicks or seconds")
    out = [list(r) for r in routes]

    def halted() -> bool:
        return stop is not None and stop()

    order = sorted(range(len(routes)), key=lambda k: -len(routes[k]))
    todo = [k for k in order if len(routes[k]) >= 3]
    left = sum(len(routes[k]) for k in todo)
    end = None if seconds is None else time.perf_counter() + seconds
    for k in todo:
        if halted():
            break
        size = len(routes[k])
        if end is not None:  # this route's share of the time left
            until = time.perf_counter() + (end - time.perf_counter()) * size / left
        left -= size
        lines = runs if MERGE_SITES <= size <= MERGE_MAX_SITES else 1

        def cost_of(route: Sequence[int], k: int = k) -> float:
            return _cost(costs[k], depot, route)

        share = None if end is None else max(0.0, until - time.perf_counter())
        first = TourImprover(costs[k], routes[k], depot, seed=seed + k, seconds=share)
        imps = [first] + [
            TourImprover(costs[k], routes[k], depot, seed=seed + k + 7919 * i, cand=first.cand)
            for i in range(1, lines)
        ]
        if not imps[0].symmetric:
            continue
        if MERGE_FROM_RANDOM and depot not in routes[k]:
            rng = np.random.default_rng([seed % 2**32, k])
            for imp in imps[1:]:
                imp.start([routes[k][i] for i in rng.permutation(size)])
        for imp in imps:
            imp.run(0)
        # each line's kicks; the lines take turns, a chunk at a time
        cap = None if kicks is None else -(-int(kicks[k]) // lines)
        reserve = 0.0
        if lines > 1 and end is not None:
            reserve = MERGE_SHARE * max(0.0, until - time.perf_counter())
        done = np.zeros(lines, dtype=np.int64)
        turn = 0
        while True:
            if halted():
                break
            if end is not None and time.perf_counter() >= until - reserve:
                break
            open_ = np.flatnonzero(done < cap) if cap is not None else np.arange(lines)
            if not open_.size:
                break
            j = int(open_[turn % open_.size])
            turn += 1
            n = _CHUNK if cap is None else int(min(_CHUNK, cap - done[j]))
            imps[j].run(n)
            done[j] += n
        new = min((imp.route for imp in imps), key=cost_of)
        if lines > 1 and not halted():
            limit = MERGE_LIMIT if end is None else until - time.perf_counter()
            if limit > 0.02:
                merged = merge_tours(costs[k], imps[0].nodes, [imp.best for imp in imps], limit)
                if merged is not None and cost_of(merged) < cost_of(new):
                    new = merged
            if end is not None:  # the time the merge left: chained LK on from the merged tour
                imp = TourImprover(
                    costs[k], routes[k], depot, seed=seed + k + 7919 * lines, cand=first.cand
                )
                imp.start(new)
                imp.run(0)
                while time.perf_counter() < until and not halted():
                    imp.run(_CHUNK)
                if cost_of(imp.route) < cost_of(new):
                    new = imp.route
        if cost_of(new) <= cost_of(routes[k]):
            out[k] = new
    return out


def merge_tours(
    cost: np.ndarray, nodes: np.ndarray, tours: Sequence[np.ndarray], time_limit: float
) -> list[int] | None:
    """Tour merging: the shortest tour in the union of ``tours``' edges
    (:class:`~mrta_opt.models.union_tsp.UnionTSP`, solved by SCIP within ``time_limit``
    seconds, started from the best of them). Each tour is an array of positions in ``nodes``
    (``nodes[0]`` the depot, as in :class:`TourImprover`); the answer is the route's sites from
    the depot, or ``None`` if the MIP found no tour in time (or the backend failed: a merge is
    an improvement step, never a reason for a heuristic to fail). Never costlier than the best
    of ``tours`` when it returns one: SCIP starts from that tour."""
    from ..errors import SolverError
    from ..models.union_tsp import UnionTSP
    from ..solvers.milp import _MathOpt

    t0 = time.perf_counter()
    form = UnionTSP(cost, tours, nodes)
    best = min(tours, key=lambda t: float(cost[nodes[t], nodes[np.roll(t, -1)]].sum()))
    backend = _MathOpt(form.model, "scip", 0.0)
    left = time_limit - (time.perf_counter() - t0)  # building the model counts
    if left <= 0.01:
        return None
    try:
        out = backend.solve(left, hint=form.encode(best), lazy=lambda x: form.lazy_cuts(np.rint(x)))
    except SolverError:  # the backend's own failure: the runs' best tour stands
        return None
    if out.x is None:
        return None
    tour = form.tour(np.rint(out.x))
    if tour is None:  # a point SCIP kept without our lazy check: not a tour
        return None
    return nodes[tour[1:]].tolist()


def _cost(cost: np.ndarray, depot: int, route: Sequence[int]) -> float:
    r = np.array([depot, *route, depot], dtype=np.int64)
    return float(cost[r[:-1], r[1:]].sum())


def _circle(n: int) -> np.ndarray:
    """The distance matrix of ``n`` points on the unit circle (the loaders' tiny route)."""
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    xy = np.column_stack([np.cos(angle), np.sin(angle)])
    return np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))


_kernel_loaded = False


def load_kernel() -> None:
    """Compile (or load from the disk cache) the kernels, on a tiny tour; free once done (a
    solver's ``prepare`` calls it at every solve)."""
    global _kernel_loaded
    if not _kernel_loaded:
        improve_route(_circle(10), [3, 1, 2, 5, 4, 9, 7, 6, 8], 0, kicks=2)
        _kernel_loaded = True


_merge_loaded = False


def load_merge() -> None:
    """Load what :func:`merge_tours` needs (OR-Tools' MathOpt and SCIP: about 0.15 s in a fresh
    process), by merging two tours of a tiny route; free once done."""
    global _merge_loaded
    if _merge_loaded:
        return
    tours = [np.arange(6), np.array([0, 2, 1, 3, 4, 5])]
    merge_tours(_circle(6), np.arange(6), tours, MERGE_LIMIT)
    _merge_loaded = True


def worth_polishing(instance: Instance, pairs: int = 4096) -> bool:
    """Whether chained LK may reorder ``instance``'s routes: every robot's costs look symmetric
    (the depot's row and column compared in full, ``pairs`` random pairs besides). A cheap
    screen for the solvers' time split (robots that start away from the depot, asymmetric
    matrices); each route is checked exactly before LK touches it."""
    rng = np.random.default_rng(0)
    n, d = instance.n_nodes, instance.depot
    i, j = rng.integers(n, size=pairs), rng.integers(n, size=pairs)
    return all(
        np.array_equal(c[d, :], c[:, d]) and np.array_equal(c[i, j], c[j, i])
        for c in instance.cost_classes
    )


def jointly(instance: Instance, routes: Sequence[Sequence[int]]) -> bool:
    """Whether ``routes`` may be polished as one tour through ``m`` copies of the depot
    (LKH-3's transformation of the min-sum mTSP): chained LK then moves sites between routes
    as well as within them, and the tour it returns is ``m`` routes again. That holds when the
    objective is the sum of route costs, every robot starts at the depot, travels at the same
    costs and may serve every site, no budget limits a route, and every robot must be used
    (the tour never joins two copies, so no route gets empty; with idle robots allowed the
    routes are polished one by one). On 200 x 4 seed 7 (no budget, 1 s) the local search
    left one robot six sites near the depot, +0.28% over LKH-3, and this move found LKH-3's
    plan (every small route one site); on 1,000 x 8 seed 9 it took a plan from +0.28% to
    +0.04%."""
    return (
        instance.objective is Objective.SUM
        and not instance.allow_idle
        and not instance.robot_specific
        and not instance.has_task_types
        and instance.robot_starts is None
        and not instance.budgeted
        and len(routes) > 1
        and all(len(r) for r in routes)
    )


def _split(giant: Sequence[int], depot: int) -> list[list[int]]:
    """A giant tour's routes: its sites between consecutive copies of the depot."""
    out: list[list[int]] = [[]]
    for v in giant:
        if v == depot:
            out.append([])
        else:
            out[-1].append(int(v))
    return out


def polish(
    instance: Instance,
    routes: Sequence[Sequence[int]],
    descend: Callable[[list[list[int]]], list[list[int]]],
    *,
    seconds: float | None = None,
    kicks_per_site: int | None = None,
    seed: int = 0,
    stop: Callable[[], bool] | None = None,
    merge_runs: int = MERGE_LINES,
) -> list[list[int]]:
    """A solution's routes each reordered by chained LK in its robot's own costs
    (:func:`improve_routes`: ``seconds`` shared among the routes, else ``kicks_per_site`` x the
    route's sites; no longer than ``stop()``, a clock, allows); then, where :func:`jointly`
    says so, chained LK on all of them as one tour through copies of the depot, in the last
    :data:`JOINT_SHARE` of ``seconds`` (else ``kicks_per_site`` x the sites); then
    ``descend(routes)``: the local search's moves between routes
    (:class:`~mrta_opt.search.local_search.LocalSearch`).
    ``merge_runs``: chained-LK runs merged on a long route (:func:`improve_routes`' ``runs``).
    Keeps every budget and sensor and never worsens the objective."""
    t0 = time.perf_counter()
    joint = jointly(instance, routes)
    costs = [instance.costs_of(k) for k in range(instance.n_robots)]
    kicks = None if kicks_per_site is None else [kicks_per_site * len(r) for r in routes]
    out = improve_routes(
        costs,
        routes,
        instance.depot,
        kicks=kicks,
        seconds=seconds if seconds is None or not joint else seconds * (1 - JOINT_SHARE),
        seed=seed,
        stop=stop,
        runs=merge_runs,
    )
    left = None if seconds is None else seconds - (time.perf_counter() - t0)
    if joint and (left is None or left > 0.01) and not (stop is not None and stop()):
        giant = [v for k, r in enumerate(out) for v in ([instance.depot] if k else []) + r]
        [giant] = improve_routes(
            [instance.costs_of(0)],
            [giant],
            instance.depot,
            kicks=None if kicks_per_site is None else [kicks_per_site * instance.n_sites],
            seconds=left,
            seed=seed + 1,
            stop=stop,
            runs=1,
        )
        out = _split(giant, instance.depot)
    return descend(out)
