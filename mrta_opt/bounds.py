"""Cheap lower bounds on the optimal total cost, for instances too large to prove.

Two bounds, both valid for every instance (budgets, idle robots, asymmetric costs):

- :func:`lp_bound` solves the LP relaxation of the two-index formulation (depot degree ``2m``,
  or ``2..2m`` with idle robots allowed) with GLOP, adding subtour cuts ``x(δ(S)) >= 2`` found by
  connected components and depot minimum cuts, and budget cuts ``x(δ(S)) >= 4`` for small site
  sets one robot cannot serve, round after round until none is violated or time runs out. Every
  completed LP is a valid bound: the cuts only remove points that are not solutions. Strong,
  and it sees budgets, but slow beyond a few hundred sites.
- :func:`held_karp_bound` is a Held-Karp (Lagrangian 1-tree) bound adapted to ``m`` robots
  through the depot; it ignores budgets and runs in seconds on thousands of sites.

:func:`lower_bound` computes the LP where it is cheap (at most :data:`LP_MAX_SITES` sites) and
the Held-Karp bound always, and returns the larger.

**Why the Held-Karp bound is valid.** Remove the depot from a solution with ``k`` non-empty
routes: what is left is ``k`` vertex-disjoint paths covering the sites (a spanning forest of
exactly ``k`` components, ``n - k`` edges), plus ``2k`` depot incidences, each at a path end; a
site is counted twice only if its path is that site alone, so when ``n > k`` at most ``k - 1``
sites are counted twice. Relaxing to *any* ``k``-component spanning forest plus *any* ``2k`` such
incidences gives a superset of the solutions, whose minimum splits in two: the cheapest
``k``-forest is the ``n - k`` lightest edges of a minimum spanning tree (Kruskal stopped early is
greedy on a truncated graphic matroid, and every MST has the same sorted edge weights), and the
cheapest incidences are the ``k - 1`` cheapest depot edges twice plus the next two once (all
``n`` twice when ``n = k``; doubling a cheaper edge in place of two dearer ones never costs
more). Adding ``Σ π_i (deg_i - 2)`` changes no solution's cost (every site has degree 2), so for
any penalties ``π`` the minimum of the penalised relaxation is a lower bound; subgradient ascent
only looks for good ``π``. With idle robots ``k`` ranges over ``1..m`` and the bound takes the
minimum over ``k``. The reported value is always evaluated on the *complete* graph (dense Prim),
never on the sparse candidate graph that steers the ascent (an MST of a subgraph can be heavier
than the true one, which would overstate the bound). The best ``π`` reaches the LP relaxation
with subtour cuts (the forest polytope is integral); on the paper and TSPLIB instances the two
agree to 1e-4.

Both bounds use the symmetric matrix ``min(c_ij, c_ji)`` (a directed route costs at least its
undirected copy under it) and ignore service times; the LP bounds robots with different budgets
through the largest budget. When every cost is an integer the optimum is one, so the bound is
rounded up (after subtracting ``1e-9`` relative for floating-point error).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .instance import Instance, _dijkstra_dense
from .models import TwoIndex
from .objective import Objective
from .points import PointInstance

#: :func:`lower_bound` adds the LP relaxation up to this many sites. Measured (uniform sites, 4
#: robots, no budget): 100 sites 0.2 s, 200 sites 2.2 s, 300 sites unfinished after 10 s and below
#: the Held-Karp bound (which takes 0.1-0.2 s at these sizes and equals the LP when it finishes).
LP_MAX_SITES = 200

#: Up to this many sites the Held-Karp ascent works on the complete graph; above, on the
#: ``neighbours`` nearest neighbours of each site plus every exact MST found so far.
COMPLETE_GRAPH_SITES = 40


def relaxed_instance(instance: Instance) -> Instance:
    """A symmetric, equal-budget, min-sum relaxation of ``instance`` (itself when already so).

    Robots with costs of their own are relaxed to one matrix, the cheapest robot's cost of
    every arc (each route costs at least that much, and is no longer under it, so every plan
    stays a plan); task types are dropped (fewer restrictions); the objective is the sum.
    """
    inst = min_sum_relaxation(instance)
    if not inst.symmetric or not np.allclose(inst.length, inst.length.T, atol=1e-9):
        cost = np.minimum(inst.cost, inst.cost.T)
        inst = dataclasses.replace(inst, cost=cost)
    if np.unique(inst.budgets).size != 1:
        inst = inst.with_fleet(budget=float(inst.budgets.max()))
    return inst


def min_sum_relaxation(instance: Instance) -> Instance:
    """``instance`` as identical robots (each arc at its cheapest robot's cost), without task
    types, with the min-sum objective: every plan of ``instance`` is a plan of it and costs at
    least as much in total, so any lower bound on it bounds ``instance``'s total cost."""
    inst = instance
    if (
        inst.robot_specific
        or inst.has_task_types
        or inst.robot_starts is not None  # one robot's start: no task type, no second matrix
        or inst.objective is not Objective.SUM
    ):
        inst = inst.replace(
            cost=inst.cost_classes.min(axis=0),  # started robots: their depot rows included
            robot_costs=None,
            robot_speeds=None,
            site_types=None,
            robot_sensors=None,
            robot_starts=None,  # a robot's own start site: one restriction fewer
            objective=Objective.SUM,
        )
    return inst


def fleet_budget_proof(instance: Instance, cost_bound: float) -> str:
    """A reason ``instance`` is infeasible when its fleet's budgets cannot cover a lower bound.

    Every plan's routes together are at least ``cost_bound`` long in cost, plus the service
    time of every site; the robots together may travel at most the sum of their budget limits
    (idle robots travel nothing, which only helps the inequality). So when the sum of the
    budgets is below ``cost_bound + service``, no plan exists. ``""`` when that does not prove it.
    """
    total = float(instance.budget_limits.sum())
    if not np.isfinite(total) or not np.isfinite(cost_bound):
        return ""
    need = float(cost_bound) + float(instance.service_times[instance.sites].sum())
    if total >= need:
        return ""
    return (
        f"budget: the robots' budgets add up to {float(instance.budgets.sum()):.6g}, less than "
        f"the {need:.6g} that any plan needs in all (a lower bound on the total route length)"
    )


#: :func:`budget_shortfall` bounds the routes with Held-Karp up to this many sites (its whole
#: ascent took 0.03 s at 49 sites, 0.24 s at 200 and 0.93 s at 1,000 here)
SHORTFALL_SITES = 1000
#: and with the LP relaxation up to this many sites, for at most this many seconds (its cut
#: rounds took 0.02-0.24 s on 12-49 sites here)
SHORTFALL_LP_SITES = 100
SHORTFALL_LP_S = 2.0


def budget_shortfall(instance: Instance | PointInstance, time_limit: float | None = None) -> str:
    """Why the fleet's budgets together cannot cover ``instance``, or ``""`` if that is not
    shown: :func:`fleet_budget_proof` on the Held-Karp bound (its whole ascent: a fixed number
    of steps, so that the answer does not depend on the machine's speed), for instances with a
    matrix of up to :data:`SHORTFALL_SITES` sites, then, up to :data:`SHORTFALL_LP_SITES`
    sites, on the LP relaxation with cuts (:func:`lp_bound`, which sees the budgets; at most
    :data:`SHORTFALL_LP_S` seconds). ``time_limit`` caps the seconds of both (each bound is
    valid whenever it stops, so less time only proves less).
    Solvers call it after a search that found no plan, so the work is spent only where it can
    turn "none found" into "none exists"; the service times alone are checked before any
    search (:func:`mrta_opt.solvers.base.infeasibility_proof`)."""
    if (
        not isinstance(instance, Instance)
        or instance.n_sites > SHORTFALL_SITES
        or not np.isfinite(instance.budget_limits).all()
        or (time_limit is not None and time_limit <= 0)
    ):
        return ""
    end = time.perf_counter() + (math.inf if time_limit is None else time_limit)
    bound = held_karp_bound(instance, time_limit=end - time.perf_counter())
    proof = fleet_budget_proof(instance, bound)
    left = min(SHORTFALL_LP_S, end - time.perf_counter())
    if proof or instance.n_sites > SHORTFALL_LP_SITES or left <= 0:
        return proof
    # the LP sees the budgets (its cuts on sets one robot cannot tour within them)
    return fleet_budget_proof(instance, lp_bound(min_sum_relaxation(instance), time_limit=left))


def lower_bound(
    instance: Instance,
    time_limit: float = 10.0,
    rounds: int = 200,
    upper_bound: float | None = None,
) -> float:
    """A proven lower bound on the optimal objective value of ``instance``.

    Min-sum (:func:`sum_bound`): the larger of the Held-Karp bound and, for at most
    :data:`LP_MAX_SITES` sites, the LP relaxation with cuts, on :func:`relaxed_instance`.
    Makespan (:func:`makespan_bound`): the larger of the farthest round trip and the min-sum
    bound over the robots.

    Parameters
    ----------
    instance
        Any instance.
    time_limit
        Seconds for both bounds together.
    rounds
        Most cut rounds of the LP.
    upper_bound
        The value of a known solution, if any: it sets the Held-Karp step sizes (never the
        bound); min-sum only.
    """
    if isinstance(instance, PointInstance):
        return point_bound(instance)
    if instance.objective is Objective.MAKESPAN:
        return makespan_bound(instance, time_limit=time_limit, rounds=rounds)
    return sum_bound(instance, time_limit=time_limit, rounds=rounds, upper_bound=upper_bound)


#: Distance types that grow with the Euclidean distance: a Euclidean minimum spanning tree (a
#: subgraph of the Delaunay triangulation) is a minimum spanning tree in their costs too
#: (Kruskal's order by them is an order by the Euclidean distance), so :func:`point_bound`
#: needs no matrix for them.
EUCLIDEAN_MONOTONE = frozenset({"EUC_2D", "CEIL_2D", "FLOOR_2D", "EXACT_2D", "ATT"})


def point_bound(instance: PointInstance) -> float | None:
    """A lower bound on the total cost of a :class:`~mrta_opt.points.PointInstance`, with no
    matrix: the Held-Karp relaxation above at zero penalties (the cheapest ``k``-forest of the
    sites plus ``2k`` depot incidences, ``k = m``, or the least over ``k = 1..m`` with idle
    robots), its minimum spanning tree from the Delaunay triangulation of the sites
    (``O(n log n)``: about 1 s at 100,000 sites). ``None`` for the makespan and for distance
    types that do not grow with the Euclidean distance (``GEO``, ``MAN_2D``, ``MAX_2D``), where
    the triangulation proves nothing."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree
    from scipy.spatial import Delaunay, QhullError

    if (
        instance.objective is not Objective.SUM
        or instance.edge_weight_type not in EUCLIDEAN_MONOTONE
    ):
        return None
    sites = np.asarray(instance.sites)
    n, m = len(sites), instance.n_robots
    if n < m and not instance.allow_idle:
        return None  # no plan at all
    xy, first = np.unique(instance.coords[sites], axis=0, return_index=True)
    nodes = sites[first]  # one site per distinct point: the others join it at cost 0
    u = len(nodes)
    if u >= 3:
        try:
            tri = Delaunay(xy).simplices
            pairs = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]])
        except QhullError:  # all on one line: the chain along it is the tree
            along = np.argsort(xy @ (xy[-1] - xy[0]), kind="stable")
            pairs = np.c_[along[:-1], along[1:]]
    else:
        pairs = np.array([[0, 1]]) if u == 2 else np.zeros((0, 2), dtype=np.int64)
    if len(pairs):
        pairs = np.unique(np.sort(pairs, axis=1), axis=0)
        w = instance.distances(nodes[pairs[:, 0]], nodes[pairs[:, 1]])
        # + 1 on every edge: a zero-cost edge would vanish from the sparse graph; every spanning
        # tree has u - 1 edges, so the same trees are minimal
        graph = coo_matrix((w + 1.0, (pairs[:, 0], pairs[:, 1])), shape=(u, u)).tocsr()
        tree = minimum_spanning_tree(graph).data - 1.0
    else:
        tree = np.zeros(0)
    edges = np.sort(np.concatenate([tree, np.zeros(n - u)]))  # the sites' MST, n - 1 edges
    forest = np.concatenate(([0.0], np.cumsum(edges)))
    depot = np.sort(instance.distances(np.full(n, instance.depot), sites))
    dsum = np.concatenate(([0.0], np.cumsum(depot)))
    values = []
    for k in range(1, m + 1) if instance.allow_idle else (m,):
        if k > n:
            break
        incidences = 2 * dsum[k - 1] + depot[k - 1] + depot[k] if k < n else 2 * dsum[k]
        values.append(forest[n - k] + incidences)
    bound = float(min(values))
    if instance.edge_weight_type != "EXACT_2D":  # integer costs: so is the optimum
        bound = float(math.ceil(bound - 1e-9 * max(1.0, bound)))
    return bound


def round_trip_costs(instance: Instance) -> np.ndarray:
    """Per site, the least cost of a closed walk depot -> site -> depot over the robots that may
    serve it (each in its own costs; through other sites where that is cheaper): the route
    that serves the site costs at least this."""
    best = np.full(instance.n_sites, np.inf)
    d, sites = instance.depot, instance.sites
    done: dict[int, np.ndarray] = {}
    for k in range(instance.n_robots):
        c = int(instance.robot_class[k])
        if c not in done:
            cost = instance.cost_classes[c]
            done[c] = (_dijkstra_dense(cost, d) + _dijkstra_dense(cost.T, d))[sites]
        trip = done[c]
        if instance.allowed is not None:
            trip = np.where(instance.allowed[k, sites], trip, np.inf)
        np.minimum(best, trip, out=best)
    return best


def makespan_bound(instance: Instance, time_limit: float = 10.0, rounds: int = 200) -> float:
    """A lower bound on the optimal makespan: the larger of the costliest least round trip
    (:func:`round_trip_costs`; the robot that serves that site travels at least that) and the
    min-sum bound divided by the robots (the longest of ``m`` routes is at least their mean)."""
    trip = round_trip_costs(instance)
    far = float(trip.max()) if trip.size else 0.0
    total = sum_bound(instance, time_limit=time_limit, rounds=rounds)
    bound = max(far, total / instance.n_robots)
    if _integral(instance.cost_classes.reshape(-1)) and math.isfinite(bound):
        bound = math.ceil(bound - 1e-9 * max(1.0, abs(bound)))
    return bound


def sum_bound(
    instance: Instance,
    time_limit: float = 10.0,
    rounds: int = 200,
    upper_bound: float | None = None,
) -> float:
    """A proven lower bound on the optimal total cost (Eq. 1) of ``instance``, whatever its
    objective: the larger of the Held-Karp bound and, for at most :data:`LP_MAX_SITES` sites,
    the LP relaxation with cuts, both on :func:`relaxed_instance`.

    Parameters
    ----------
    instance
        Any instance.
    time_limit
        Seconds for both bounds together.
    rounds
        Most cut rounds of the LP.
    upper_bound
        The cost of a known solution, if any: it sets the Held-Karp step sizes (never the bound).
    """
    start = time.perf_counter()
    instance = min_sum_relaxation(instance)
    use_lp = instance.n_sites <= LP_MAX_SITES
    hk_limit = min(time_limit, max(1.0, 0.25 * time_limit)) if use_lp else time_limit
    bound = held_karp_bound(instance, time_limit=hk_limit, upper_bound=upper_bound)
    if use_lp:
        left = time_limit - (time.perf_counter() - start)
        if left > 0:
            bound = max(bound, lp_bound(instance, time_limit=left, rounds=rounds))
    return bound


def lp_bound(instance: Instance, time_limit: float = 10.0, rounds: int = 200) -> float:
    """The LP relaxation of the two-index model with cut rounds (see the module docstring).

    Parameters
    ----------
    instance
        Any instance.
    time_limit
        Seconds to spend on cut rounds; the bound of the last finished LP is returned.
    rounds
        Most cut rounds.
    """
    from ortools.linear_solver import pywraplp

    start = time.perf_counter()
    inst = relaxed_instance(instance)
    form = TwoIndex(inst)
    model = form.model
    solver = pywraplp.Solver.CreateSolver("GLOP")
    inf = solver.infinity()
    xs = [solver.NumVar(lb, ub, "") for lb, ub in zip(model.lb, model.ub, strict=True)]
    obj = solver.Objective()
    for v, c in zip(xs, model.obj, strict=True):
        obj.SetCoefficient(v, float(c))
    obj.SetMinimization()

    def add(rows) -> None:
        for r in rows:
            ct = solver.RowConstraint(
                -inf if r.lo == -np.inf else r.lo, inf if r.hi == np.inf else r.hi, ""
            )
            for i, c in zip(r.index.tolist(), r.coef.tolist(), strict=True):
                ct.SetCoefficient(xs[i], ct.GetCoefficient(xs[i]) + c)

    add(model.rows)
    bound = 0.0
    for _ in range(rounds):
        left = time_limit - (time.perf_counter() - start)
        if left <= 0:
            break
        solver.SetTimeLimit(max(1, int(left * 1000)))
        if solver.Solve() != pywraplp.Solver.OPTIMAL:
            break
        bound = max(bound, obj.Value())
        x = np.array([v.solution_value() for v in xs])
        found = form.fractional_cuts(x, limit=100)
        if not found:
            break
        add(found)
    return _round_up(inst, bound)


# -- Held-Karp -----------------------------------------------------------------------------------


def held_karp_bound(
    instance: Instance,
    time_limit: float = 10.0,
    iterations: int | None = None,
    upper_bound: float | None = None,
    neighbours: int = 10,
) -> float:
    """The Held-Karp bound adapted to ``m`` robots through the depot (module docstring).

    Subgradient ascent on the site-degree penalties: with ``upper_bound`` a Polyak step
    ``λ (U - L) / |g|²`` (``λ`` halved when the bound stalls), else the ascent of LKH (step
    doubled while the bound rises, then halved period by period), both with the deflected
    direction ``0.7 g + 0.3 g_prev``.

    A bound on the total cost (Eq. 1) whatever the instance's objective; robots with costs of
    their own are bounded through :func:`min_sum_relaxation`.

    Parameters
    ----------
    instance
        Any instance; budgets and service times are ignored, costs symmetrised by ``min``.
    time_limit
        Seconds for the ascent (one exact evaluation may finish after it).
    iterations
        Most subgradient steps (default 400: the step halves every 20, which converges to
        about 0.01% of the limit on TSPLIB and uniform instances up to 10,000 sites).
    upper_bound
        Cost of a known solution; steers the step sizes only.
    neighbours
        Candidate edges per site above :data:`COMPLETE_GRAPH_SITES` sites.
    """
    start = time.perf_counter()
    instance = min_sum_relaxation(instance)  # a bound on the total cost, whatever the fleet
    hk = _HeldKarp(instance, neighbours)
    value = hk.ascent(start + time_limit, iterations, upper_bound)
    # the value sums thousands of floats: keep clear of the optimum by far more than their error
    return _round_up(instance, value - 1e-9 * max(1.0, abs(value)))


def _round_up(instance: Instance, bound: float) -> float:
    if bound > 0 and _integral(instance.cost):
        bound = math.ceil(bound - 1e-9 * max(1.0, abs(bound)))
    return float(max(bound, 0.0))


def _integral(a: np.ndarray, block: int = 1024) -> bool:
    return all(
        np.array_equal(a[i : i + block], np.round(a[i : i + block]))
        for i in range(0, a.shape[0], block)
    )


def _symmetric_cost(instance: Instance, tile: int = 512) -> np.ndarray:
    """``min(c, c.T)``, without a copy when ``c`` is already symmetric (checked tile by tile)."""
    c = instance.cost
    n = c.shape[0]
    for a in range(0, n, tile):
        for b in range(a, n, tile):
            if not np.array_equal(c[a : a + tile, b : b + tile], c[b : b + tile, a : a + tile].T):
                return np.minimum(c, c.T)
    return c


class _HeldKarp:
    """State of one ascent: costs among sites, depot costs, candidate graph, penalties."""

    def __init__(self, instance: Instance, neighbours: int) -> None:
        self.instance = instance
        self.cost = _symmetric_cost(instance)
        self.sites = instance.sites
        self.n = n = instance.n_sites
        self.depot_cost = self.cost[instance.depot, self.sites]
        m = instance.n_robots
        if instance.allow_idle:
            self.ks = np.arange(1, min(m, n) + 1)
        else:  # fewer sites than robots is infeasible; any bound is then valid
            self.ks = np.array([min(m, n)])
        self.complete = n <= max(COMPLETE_GRAPH_SITES, neighbours + 1)
        self.neighbours = neighbours
        self.edges = np.empty((0, 2), dtype=np.int64)
        if self.complete:
            self._set_edges(np.c_[np.triu_indices(n, 1)])

    # -- candidate graph -------------------------------------------------------------------------
    def _knn_edges(self, block: int = 256) -> np.ndarray:
        """Each site's ``neighbours`` nearest sites, as site-index pairs."""
        n, k, s, d = self.n, min(self.neighbours, self.n - 1), self.sites, self.instance.depot
        local = np.full(n + 1, -1, dtype=np.int64)
        local[s] = np.arange(n)
        out = []
        for a in range(0, n, block):
            rows = np.arange(a, min(n, a + block))
            dist = self.cost[s[rows]]  # whole rows: a contiguous copy
            dist[:, d] = np.inf
            dist[np.arange(len(rows)), s[rows]] = np.inf
            nb = np.argpartition(dist, k - 1, axis=1)[:, :k]
            out.append(np.c_[np.repeat(rows, k), local[nb.reshape(-1)]])
        return np.concatenate(out)

    def _set_edges(self, edges: np.ndarray) -> None:
        e = np.sort(edges, axis=1)
        e = e[e[:, 0] != e[:, 1]]
        code = np.unique(e[:, 0] * self.n + e[:, 1])
        self.edges = np.c_[code // self.n, code % self.n]
        i, j = self.edges.T
        self.edge_cost = self.cost[self.sites[i], self.sites[j]]
        indptr = np.searchsorted(i, np.arange(self.n + 1))
        from scipy.sparse import csr_matrix  # here: slow to import, and only bounds need it

        self.graph = csr_matrix((self.edge_cost.copy(), j, indptr), shape=(self.n, self.n))

    def _add_edges(self, edges: np.ndarray) -> None:
        self._set_edges(np.concatenate([self.edges, edges]))

    # -- one relaxation ---------------------------------------------------------------------------
    def _tree_sparse(self, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """An MST of the candidate graph under ``pi``: endpoints and penalised weights."""
        i, j = self.edges.T
        w = self.edge_cost + pi[i] + pi[j]
        shift = 1.0 - w.min() if w.min() <= 0 else 0.0  # csgraph reads zero weights as no edge
        self.graph.data = w + shift
        from scipy.sparse.csgraph import minimum_spanning_tree

        tree = minimum_spanning_tree(self.graph).tocoo()
        a, b = tree.row.astype(np.int64), tree.col.astype(np.int64)
        return a, b, self.cost[self.sites[a], self.sites[b]] + pi[a] + pi[b]

    def _tree_dense(self, pi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """An MST of the complete graph on the sites under ``pi`` (Prim, O(n²), no n² memory)."""
        n, s, c = self.n, self.sites, self.cost
        a = np.empty(n - 1, dtype=np.int64)
        b = np.empty(n - 1, dtype=np.int64)
        w = np.empty(n - 1)
        rem = np.arange(1, n)
        rem_node = s[rem]
        rem_pi = pi[rem].copy()
        key = c[s[0], rem_node] + pi[0] + rem_pi
        par = np.zeros(n - 1, dtype=np.int64)
        r = n - 1
        for t in range(n - 1):
            q = int(np.argmin(key[:r]))
            v = rem[q]
            a[t], b[t], w[t] = par[q], v, key[q]
            r -= 1
            for arr in (rem, rem_node, rem_pi, key, par):
                arr[q] = arr[r]
            if r == 0:
                break
            cand = c[s[v], rem_node[:r]] + (pi[v] + rem_pi[:r])
            better = cand < key[:r]
            key[:r][better] = cand[better]
            par[:r][better] = v
        return a, b, w

    def evaluate(self, pi: np.ndarray, tree) -> tuple[float, np.ndarray, np.ndarray]:
        """Lagrangian value, site degrees of a minimiser and the MST edges it used."""
        a, b, w = tree
        n = self.n
        order = np.argsort(w, kind="stable")
        a, b, w = a[order], b[order], w[order]
        fw = np.concatenate(([0.0], np.cumsum(w)))
        dv = self.depot_cost + pi
        dorder = np.argsort(dv, kind="stable")
        dsum = np.concatenate(([0.0], np.cumsum(dv[dorder])))
        ks = self.ks
        forest = fw[np.minimum(n - ks, len(w))]
        two = np.minimum(ks + 1, n)  # depot edges counted at all: k - 1 twice, two once
        depot = np.where(ks < n, 2 * dsum[ks - 1] + (dsum[two] - dsum[ks - 1]), 2 * dsum[ks])
        values = forest + depot - 2 * pi.sum()
        best = int(np.argmin(values))
        k = int(ks[best])
        deg = np.zeros(n)
        used = min(n - k, len(w))
        np.add.at(deg, a[:used], 1)
        np.add.at(deg, b[:used], 1)
        if k < n:
            deg[dorder[: k - 1]] += 2
            deg[dorder[k - 1 : k + 1]] += 1
        else:
            deg[dorder[:k]] += 2
        return float(values[best]), deg, np.c_[a, b]

    def exact(self, pi: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        if self.n == 1:
            tree = (np.empty(0, np.int64), np.empty(0, np.int64), np.empty(0))
        elif self.complete:
            tree = self._tree_sparse(pi)
        else:
            tree = self._tree_dense(pi)
        return self.evaluate(pi, tree)

    # -- subgradient ascent -----------------------------------------------------------------------
    def ascent(self, deadline: float, iterations: int | None, upper: float | None) -> float:
        """Best exact Lagrangian value found by subgradient ascent before ``deadline``."""
        n = self.n
        pi = np.zeros(n)
        t0 = time.perf_counter()
        value, deg, tree_edges = self.exact(pi)
        if not self.complete:
            self._set_edges(np.concatenate([self._knn_edges(), tree_edges]))
        dense_time = 0.0 if self.complete else time.perf_counter() - t0
        check_every = max(1, n // 1000)  # periods between exact checks: O(n²) each
        periods, recheck = 0, False
        best, self.best_pi = value, pi.copy()  # best exact value: the only kind returned
        if iterations is None:
            iterations = 400
        best_pi, best_step = pi.copy(), value  # best value of the ascent (sparse or exact)
        g = deg - 2
        g_prev = g.copy()
        scale = max(value, 1e-9) / n  # about one edge
        step = 0.01 * scale
        period = max(iterations // 20, 20)
        lam, stall = 2.0, 0
        in_period, initial = 0, True
        for _ in range(iterations):
            if not g.any() or time.perf_counter() + dense_time >= deadline:
                break  # g = 0: the relaxation's optimum is a solution (budgets aside)
            if upper is not None:
                t = lam * max(upper - best_step, 1e-6 * scale) / max(float(g @ g), 1.0)
            else:
                t = step
            pi = pi + t * (0.7 * g + 0.3 * g_prev)
            g_prev = g
            value, deg, _ = self.evaluate(pi, self._tree_sparse(pi))
            g = deg - 2
            in_period += 1
            if value > best_step + 1e-12 * abs(best_step):
                best_step, best_pi, stall = value, pi.copy(), 0
                if self.complete and value > best:
                    best, self.best_pi = value, best_pi
                if initial:
                    step *= 2
            else:
                stall += 1
                if initial and in_period > period // 2:
                    initial, in_period, step = False, 0, 0.75 * step
            if upper is not None and stall >= period:
                lam, stall = lam / 2, 0
            if not initial and in_period >= period:
                in_period, step = 0, step / 2
                periods += 1
                # an exact check now and then adds MST edges the candidate graph lacks
                if not self.complete and (periods % check_every == 0 or recheck):
                    exact_value, _, tree_edges = self.exact(best_pi)
                    recheck = exact_value < best_step - 1e-9 * abs(best_step)
                    if exact_value > best:
                        best, self.best_pi = exact_value, best_pi
                    if recheck:
                        # the sparse value was inflated: richer graph, honest reference value
                        self._add_edges(tree_edges)
                        best_step = exact_value
            if (step if upper is None else lam) < 1e-6 * (scale if upper is None else 1.0):
                break
        if not self.complete:
            exact_value = self.exact(best_pi)[0]
            if exact_value > best:
                best, self.best_pi = exact_value, best_pi
        return best
