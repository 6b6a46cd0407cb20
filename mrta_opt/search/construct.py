"""Building blocks shared by the solvers: routes through the depot, the budget repair, idle
robots given a site, and the nearest-site greedy construction.

Every block honours the instance's fleet: each robot's own costs and lengths
(:meth:`~mrta_opt.Instance.costs_of`, :meth:`~mrta_opt.Instance.lengths_of`), its budget and
its sensors (:meth:`~mrta_opt.Instance.may_serve`). Routes are lists of matrix indices, one per
robot, the depot left out.

* :func:`route_through_depot`: nearest neighbour, then 2-opt, from and to the depot.
* :func:`assign_to_budgets`: longest routes to the largest budgets.
* :func:`repair_budgets`: sites move out of over-budget routes by cheapest feasible insertion.
* :func:`fill_idle_robots`: a robot without a site takes the one that costs least to move.
* :func:`dissolve_route`: a route's sites go to the other routes by cheapest feasible insertion.
* :func:`greedy_routes`, :func:`greedy_plan`: the nearest-task greedy (the ``greedy`` solver,
  and a start for the peers), by the rule of the instance's objective:

  Min-sum
      The robots take turns; on its turn a robot moves from where it stands to the nearest
      unassigned site it may serve (its sensors carry the site's types) and can still leave for
      the depot within its budget. A robot with no such site goes home.
  Makespan
      Each robot proposes its nearest such site; the proposal whose route, closed at the depot,
      stays shortest is taken (ties to the lower robot). The longest route grows as little as
      the nearest-site rule lets it, and loads even out. Where every robot must be used, the
      robots first take one site each in turn, as in min-sum (else one robot may chain a whole
      cluster far from the depot while the others' round trips to it stay longer).

  "Nearest" and "shortest" are in each robot's own costs, its budget in its own lengths; ties
  go to the lower matrix index.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..instance import Instance
from ..objective import Objective
from .two_opt import nearest_neighbour_tour, two_opt


def route_through_depot(
    instance: Instance,
    nodes: np.ndarray,
    *,
    trace: dict | None = None,
    key: str = "two_opt_cost",
    stop: Callable[[], bool] | None = None,
    cost: np.ndarray | None = None,
) -> np.ndarray:
    """Closed tour from and to the depot through ``nodes``: nearest neighbour, then 2-opt
    (until ``stop()`` is true, if given: a clock), in ``cost`` (default ``instance.cost``; a
    robot's own matrix, :meth:`~mrta_opt.Instance.costs_of`, where robots travel differently)."""
    cost = instance.cost if cost is None else cost
    tour = nearest_neighbour_tour(instance.depot, nodes, cost)
    if trace is None:
        return two_opt(tour, cost, stop=stop)
    series = trace.setdefault(key, [float(cost[tour[:-1], tour[1:]].sum())])
    return two_opt(tour, cost, on_improve=series.append, stop=stop)


def assign_to_budgets(
    instance: Instance, routes: list[list[int]], robots: np.ndarray | None = None
) -> list[list[int]]:
    """Give the longest routes to the robots with the largest budgets (``routes`` are for
    ``robots``, default every robot, in order; the robots travel alike)."""
    robots = np.arange(instance.n_robots) if robots is None else np.asarray(robots)
    budgets = instance.budgets[robots]
    if np.unique(budgets).size == 1:
        return routes
    k0 = int(robots[0])
    by_length = sorted(routes, key=lambda r: instance.route_length(r, k0), reverse=True)
    out: list[list[int]] = [[] for _ in routes]
    for k, route in zip(np.argsort(-budgets, kind="stable"), by_length, strict=True):
        out[int(k)] = route
    return out


def _cheapest_move_out(
    instance: Instance, routes: list[list[int]], k: int, length_of: Callable[[int], float]
) -> tuple[float, int, int, int] | None:
    """:func:`repair_budgets`' step: ``(extra cost, position on k, receiving robot, position
    there)`` of the move of a site out of route ``k`` that adds the least total cost, to a
    robot that may serve it and has the budget for it (the first such in the order of ``k``'s
    sites, then of the robots, then of the positions); ``None`` if there is none. A site's
    saving is ``k``'s cost less the cost of its route without it."""
    route = routes[k]
    if len(route) == 1 and not instance.allow_idle:
        return None
    sites = np.asarray(route, dtype=np.int64)
    here = instance.route_cost(route, k)
    saving = np.array([here - instance.route_cost(route[:p] + route[p + 1 :], k)
                       for p in range(len(route))])  # fmt: skip
    extra = np.full((len(route), len(routes)), np.inf)
    where = np.zeros((len(route), len(routes)), dtype=np.int64)
    allowed = instance.allowed
    for q, target in enumerate(routes):
        if q == k:
            continue
        tour = np.array([instance.depot, *target, instance.depot])
        length = instance.lengths_of(q)
        # add[i, j]: site j inserted after position i of q's tour
        add = (length[np.ix_(tour[:-1], sites)] + length[np.ix_(sites, tour[1:])].T
               - length[tour[:-1], tour[1:]][:, None])  # fmt: skip
        fits = instance.fits(length_of(q) + add, q)
        masked = np.where(fits, add, np.inf)
        at = np.argmin(masked, axis=0)
        ok = fits.any(axis=0)
        if allowed is not None:
            ok &= allowed[q, sites]
        extra[:, q] = np.where(ok, masked[at, np.arange(len(route))] - saving, np.inf)
        where[:, q] = at
    if not np.isfinite(extra).any():
        return None
    pos, q = divmod(int(np.argmin(extra)), len(routes))
    return float(extra[pos, q]), pos, q, int(where[pos, q])


def repair_budgets(
    instance: Instance, routes: list[list[int]], *, stop: Callable[[], bool] | None = None
) -> tuple[list[list[int]] | None, str]:
    """Move sites out of over-budget routes until every route fits.

    Each step takes the over-budget route's site whose move to another route (cheapest insertion
    that keeps the receiving route within budget, to a robot that may serve the site) adds the
    least total cost, then re-optimises both routes by 2-opt; each robot's lengths and costs
    are its own. Returns ``(routes, message)``, routes ``None`` when stuck, or when ``stop()``
    (a clock) turns true before every route fits.
    """
    budgets = instance.budgets
    moved = 0

    def length_of(q: int) -> float:
        return instance.route_length(routes[q], q)

    for _ in range(instance.n_sites * instance.n_robots + 1):
        over = [k for k in range(len(routes)) if not instance.fits(length_of(k), k)]
        if not over:
            msg = f"budget repair moved {moved} site(s) between clusters" if moved else ""
            return routes, msg
        if stop is not None and stop():
            return None, (
                f"budget: time limit reached during budget repair ({moved} site(s) moved, "
                f"{len(over)} route(s) still over budget)"
            )
        k = max(over, key=lambda q: length_of(q) - budgets[q])
        best = _cheapest_move_out(instance, routes, k, length_of)
        if best is None:
            return None, (
                f"budget: robot {k}'s route needs length {length_of(k):.6g} "
                f"> budget {budgets[k]:.6g}, and no site can move to a robot with budget to spare"
                + (" that may serve it" if instance.has_task_types else "")
            )
        _, pos, q, at = best
        site = routes[k].pop(pos)
        routes[q].insert(at, site)
        for r in (k, q):  # 2-opt from the current order never lengthens a route
            tour = np.array([instance.depot, *routes[r], instance.depot])
            routes[r] = [int(v) for v in two_opt(tour, instance.costs_of(r), stop=stop)[1:-1]]
        moved += 1
    return None, "budget: repair did not converge"


def fill_idle_robots(
    instance: Instance, routes: list[list[int]], message: str = ""
) -> tuple[list[list[int]] | None, str]:
    """Give every robot without a site one, when every robot must be used: the site it may
    serve, on a route of two or more, whose move (alone on the idle robot's route, within its
    budget) adds the least cost. Returns ``(routes, message)``; routes ``None`` (and why) if some
    idle robot can take no site. Nothing to do when idle robots are allowed, or none is idle."""
    if instance.allow_idle:
        return routes, message
    moved = 0
    depot, allowed = instance.depot, instance.allowed
    for k in range(len(routes)):
        if routes[k]:
            continue
        alone = instance.costs_of(k)
        best = None  # (added cost, robot, position): the least, then the first robot and site
        for q, route in enumerate(routes):
            if len(route) < 2:
                continue
            sites = np.asarray(route, dtype=np.int64)
            tour = np.concatenate(([depot], sites, [depot]))
            cost = instance.costs_of(q)
            # what taking each site out of q's route saves, and its cost alone on k's
            saved = cost[tour[:-2], sites] + cost[sites, tour[2:]] - cost[tour[:-2], tour[2:]]
            single = alone[depot, sites] + alone[sites, depot]
            ok = instance.fits(single + instance.service_times[sites], k)
            if allowed is not None:
                ok &= allowed[k, sites]
            if not ok.any():
                continue
            extra = np.where(ok, single - saved, np.inf)
            least = float(extra.min())
            tie = 1e-9 * max(1.0, abs(least))  # equal sums in another order: the first
            if best is None or least < best[0] - tie:
                best = (least, q, int(np.argmax(extra <= least + tie)))
        if best is None:
            return None, (
                f"robots: robot {k} got no cluster and can take no site from another robot "
                "(its sensors or its budget), but every robot must be used"
            )
        _, q, pos = best
        routes[k] = [routes[q].pop(pos)]
        moved += 1
    if moved:
        message = "; ".join(
            m for m in (message, f"{moved} idle robot(s) given a site of another's") if m
        )
    return routes, message


def dissolve_route(instance: Instance, routes: list[list[int]], r: int) -> list[list[int]] | None:
    """``routes`` with robot ``r``'s sites moved to the other robots', one by one in route
    order, each to its cheapest insertion (in the receiving robot's costs) that keeps that
    route within its budget, on a robot that may serve it; the sites that fit nowhere stay on
    ``r`` in their order, and an emptied ``r`` takes a site again where every robot must be
    used (:func:`fill_idle_robots`). Returns ``None`` if no site moved, if ``r``'s remaining
    route exceeds its budget (costs off the triangle inequality), or if ``r`` can take no site.

    A plan whose budgets bind can be a local optimum of every move between two routes while a
    cheaper plan serves the same sites with one long route fewer (min-sum optima with every
    robot used often keep a robot on one site near the depot): getting there takes the whole
    route's sites moved at once, which this does (``cluster-ls`` restarts from it).
    """
    out = [list(route) for route in routes]
    limits, allowed = instance.budget_limits, instance.allowed
    lengths = np.array([instance.route_length(route, q) for q, route in enumerate(out)])
    served = bool(instance.service_times.any())  # else a length is the cost, bit for bit
    others = [q for q in range(len(out)) if q != r]
    groups = [_Legs(instance, robots, out, served) for robots in _classes_of(instance, others)]
    kept: list[int] = []
    for site in out[r]:
        best = None  # (added cost, robot, leg, group, growth): the least, then the first robot
        for g in groups:
            add = g.through(g.cost, site) - g.costs
            grow = g.through(g.length, site) - g.lengths if served else add
            ok = lengths[g.owner] + grow <= limits[g.owner]
            if allowed is not None:
                ok &= allowed[g.owner, site]
            if not ok.any():
                continue
            masked = np.where(ok, add, np.inf)
            i = int(np.argmin(masked))
            q = int(g.owner[i])
            if best is None or (masked[i], q) < (best[0], best[1]):
                best = (float(masked[i]), q, i, g, float(grow[i]))
        if best is None:
            kept.append(site)
            continue
        _, q, i, g, grow_q = best
        out[q].insert(i - g.first(q), site)
        g.insert(i, site)
        lengths[q] += grow_q
    if len(kept) == len(out[r]):
        return None
    out[r] = kept
    if not instance.fits(instance.route_length(kept, r), r):
        return None
    out, _ = fill_idle_robots(instance, out)
    return out


def _classes_of(instance: Instance, robots: list[int]) -> list[list[int]]:
    """``robots`` grouped by cost class, each group in robot order."""
    groups: dict[int, list[int]] = {}
    for q in robots:
        groups.setdefault(int(instance.robot_class[q]), []).append(q)
    return list(groups.values())


class _Legs:
    """The legs of some robots' routes (one cost class, robots in ascending order), route after
    route, kept up to date as sites are inserted: ``before[i] -> after[i]`` is leg ``i``, on
    robot ``owner[i]``, at cost ``costs[i]`` and length ``lengths[i]`` (with service times)."""

    def __init__(
        self, instance: Instance, robots: list[int], routes: list[list[int]], served: bool
    ):
        tours = [np.array([instance.depot, *routes[q], instance.depot]) for q in robots]
        self.before = np.concatenate([t[:-1] for t in tours])
        self.after = np.concatenate([t[1:] for t in tours])
        self.owner = np.repeat(robots, [len(t) - 1 for t in tours])
        self.cost, self.length = instance.costs_of(robots[0]), instance.lengths_of(robots[0])
        self.costs = self.cost[self.before, self.after]
        self.served = served
        self.lengths = self.length[self.before, self.after] if served else self.costs
        # rows for columns: the same numbers where the matrices are symmetric, read faster
        self.rows = bool(instance.symmetric)

    def through(self, matrix: np.ndarray, site: int) -> np.ndarray:
        """``matrix[a, site] + matrix[site, b]`` for every leg ``a -> b``."""
        row = matrix[site]
        into = row[self.before] if self.rows else matrix[self.before, site]
        return into + row[self.after]

    def first(self, q: int) -> int:
        """Robot ``q``'s first leg."""
        return int(np.searchsorted(self.owner, q))

    def insert(self, i: int, site: int) -> None:
        """``site`` into leg ``i``: ``a -> b`` becomes ``a -> site -> b``."""
        a, b = int(self.before[i]), int(self.after[i])
        self.before = np.insert(self.before, i + 1, site)
        self.after[i] = site
        self.after = np.insert(self.after, i + 1, b)
        self.owner = np.insert(self.owner, i + 1, self.owner[i])
        self.costs[i] = self.cost[a, site]
        self.costs = np.insert(self.costs, i + 1, self.cost[site, b])
        if self.served:
            self.lengths[i] = self.length[a, site]
            self.lengths = np.insert(self.lengths, i + 1, self.length[site, b])
        else:
            self.lengths = self.costs


def greedy_plan(
    instance: Instance, stop: Callable[[], bool] | None = None
) -> list[list[int]] | None:
    """The :func:`greedy_routes` when they are a plan (every site served and, unless idle
    robots are allowed, every robot used; budgets and sensors hold by construction), else
    ``None``: a start for the peers' searches."""
    routes = greedy_routes(instance, stop=stop)
    if sum(map(len, routes)) < instance.n_sites:
        return None
    if not instance.allow_idle and not all(routes):
        return None
    return routes


def greedy_routes(instance: Instance, stop: Callable[[], bool] | None = None) -> list[list[int]]:
    """Routes (matrix indices) built by the nearest-site rule of the instance's objective
    (until ``stop()``, a clock read once per round of turns, is true: then some sites are left
    unassigned)."""
    if instance.objective is Objective.MAKESPAN:
        return _shortest_route_first(instance, stop)
    return _turns(instance, stop)


def _homes(instance: Instance) -> np.ndarray:
    """``(C, n)``: per cost class, the length from every node back to the depot (a column of
    each length matrix, read once rather than every turn)."""
    return np.array(instance.class_lengths[:, :, instance.depot])


def _turns(instance: Instance, stop: Callable[[], bool] | None) -> list[list[int]]:
    costs, lengths, depot = instance.cost_classes, instance.class_lengths, instance.depot
    of, allowed, limits = instance.robot_class, instance.allowed, instance.budget_limits
    homes = _homes(instance)
    m = instance.n_robots
    free = np.ones(instance.n_nodes, dtype=bool)
    free[depot] = False
    at = np.full(m, depot)
    used = np.zeros(m)
    active = np.ones(m, dtype=bool)
    routes: list[list[int]] = [[] for _ in range(m)]
    while free.any() and active.any():
        if stop is not None and stop():
            break
        for k in np.flatnonzero(active):
            if not free.any():
                break
            c = of[k]
            length = lengths[c]
            ok = free & (used[k] + length[at[k]] + homes[c] <= limits[k])
            if allowed is not None:
                ok &= allowed[k]
            if not ok.any():
                active[k] = False
                continue
            site = int(np.argmin(np.where(ok, costs[c][at[k]], np.inf)))
            routes[k].append(site)
            used[k] += length[at[k], site]
            at[k] = site
            free[site] = False
    return routes


def _shortest_route_first(instance: Instance, stop: Callable[[], bool] | None) -> list[list[int]]:
    costs, lengths, depot = instance.cost_classes, instance.class_lengths, instance.depot
    of, allowed, limits = instance.robot_class, instance.allowed, instance.budget_limits
    homes = _homes(instance)
    m = instance.n_robots
    free = np.ones(instance.n_nodes, dtype=bool)
    free[depot] = False
    at = np.full(m, depot)
    used = np.zeros(m)  # length so far, as the budget counts it
    spent = np.zeros(m)  # cost so far, as the objective counts it
    active = np.ones(m, dtype=bool)
    routes: list[list[int]] = [[] for _ in range(m)]

    def take(k: int, site: int) -> None:
        c = of[k]
        routes[k].append(site)
        used[k] += lengths[c][at[k], site]
        spent[k] += costs[c][at[k], site]
        at[k] = site
        free[site] = False

    if not instance.allow_idle:  # one site each first, nearest in turn
        for k in range(m):
            c = of[k]
            ok = free & (lengths[c][depot] + homes[c] <= limits[k])
            if allowed is not None:
                ok &= allowed[k]
            if ok.any():
                take(k, int(np.argmin(np.where(ok, costs[c][depot], np.inf))))
    step = 0
    while free.any() and active.any():
        if stop is not None and step % m == 0 and stop():  # once per m assignments
            break
        step += 1
        best: tuple[float, int, int] | None = None
        for k in np.flatnonzero(active):
            c = of[k]
            ok = free & (used[k] + lengths[c][at[k]] + homes[c] <= limits[k])
            if allowed is not None:
                ok &= allowed[k]
            if not ok.any():
                active[k] = False
                continue
            row = np.where(ok, costs[c][at[k]], np.inf)
            site = int(np.argmin(row))
            closed = spent[k] + row[site] + costs[c][site, depot]
            if best is None or closed < best[0]:
                best = (float(closed), int(k), site)
        if best is None:
            break
        take(best[1], best[2])
    return routes
