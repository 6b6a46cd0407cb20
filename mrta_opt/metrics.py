"""Metrics of a solution: cost, balance, budget feasibility and collision risk (crossings).

Every figure is recomputed from the instance, never taken from the solver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InstanceError
from .instance import Instance
from .solution import Solution


@dataclass(frozen=True)
class Metrics:
    """Figures of one solution (costs in the instance's cost units).

    ``load_balance`` is the population standard deviation of the route costs (the paper's
    metric); ``crossings`` is ``None`` when the instance has no geometry. ``objective_value`` is
    what the instance's objective makes of the route costs (the total for ``sum``, the longest
    route for ``makespan``); bounds and gaps are about it.
    """

    total_cost: float
    route_costs: tuple[float, ...]
    route_lengths: tuple[float, ...]
    makespan: float
    load_balance: float
    load_max: float
    load_min: float
    robots_used: int
    budget_feasible: bool
    crossings: int | None
    objective: str = "sum"
    objective_value: float = 0.0


def evaluate(instance: Instance, solution: Solution) -> Metrics:
    """Compute the :class:`Metrics` of ``solution`` from ``instance``."""
    routes = solution.index_routes(instance)
    costs = np.array(instance.route_costs(routes))
    lengths = np.array([instance.route_length(r, k) for k, r in enumerate(routes)])
    return Metrics(
        total_cost=float(costs.sum()),
        route_costs=tuple(costs.tolist()),
        route_lengths=tuple(lengths.tolist()),
        makespan=float(costs.max()),
        load_balance=float(costs.std()),
        load_max=float(costs.max()),
        load_min=float(costs.min()),
        robots_used=int(sum(1 for r in routes if r)),
        budget_feasible=bool((lengths <= instance.budget_limits).all()),
        crossings=count_crossings(instance, routes) if instance.has_geometry else None,
        objective=instance.objective.value,
        objective_value=instance.objective.evaluate(costs.tolist()),
    )


def turning_angle(instance: Instance, routes: list[list[int]]) -> float:
    """Total absolute turning angle, in radians, of the robots' closed routes.

    A route ``depot, v1, ..., vk, depot`` (matrix indices) turns at each site ``vi`` by the
    angle in ``[0, pi]`` between the headings of the legs ``v(i-1) -> vi`` and ``vi -> v(i+1)``,
    with ``v0 = v(k+1) =`` the depot: ``0`` straight on, ``pi`` back the way it came (a route of
    one site turns ``pi``). The legs out of and back to the depot count where they meet a site;
    the depot itself (where a route starts and stops) adds nothing, and a leg of zero length has
    no heading and adds nothing. Legs are straight lines between coordinates (stored leg paths,
    e.g. grid shortest paths, are not followed).

    Raises :class:`~mrta_opt.errors.InstanceError` for an instance without coordinates.
    """
    if instance.coords is None:
        raise InstanceError(f"coords: instance {instance.name} has none; turning angles need them")
    total = 0.0
    for k, route in enumerate(routes):
        tour = instance.tour(route, k)
        if not tour:
            continue
        pts = instance.coords[tour]
        legs = np.diff(pts, axis=0)
        a, b = legs[:-1], legs[1:]
        cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        total += float(np.arctan2(np.abs(cross), (a * b).sum(axis=1)).sum())
    return total


# -- crossings ----------------------------------------------------------------------------------
def gap(cost: float, bound: float) -> float:
    """The MIP solvers' relative gap ``(cost - bound) / cost`` between a solution's cost and a
    lower bound on the optimum (``0.0`` for a zero cost, never negative): the optimum is at
    most this share of ``cost`` below it. :attr:`mrta_opt.Result.gap` is this against the run's
    own bound; :func:`excess` is the distance to a known value."""
    if cost <= 0:
        return 0.0
    return max(0.0, (cost - bound) / cost)


def excess(cost: float, reference: float) -> float:
    """How far ``cost`` lies above a reference value, ``(cost - reference) / reference``.

    The reference is a known value of the same instance: a proven optimum
    (``instances/optima.csv``) or a best-known cost (e.g. LKH-3's). ``0.0`` means equal; a
    negative excess means ``cost`` beat the reference (only possible against a best-known
    value). Not to be confused with :attr:`mrta_opt.Result.gap`, ``(cost - bound) / cost``
    against the run's own lower bound, which is the MIP solvers' meaning of "gap": a guarantee,
    where the excess is a measurement. On paper-s0, ``cluster-2opt``'s cost 995.18 has a gap of
    33% to its 664.27 bound (a share of the cost) and an excess of 38% over the 721.75 optimum
    (a share of the optimum).
    """
    if reference == 0:
        return 0.0 if cost == 0 else math.inf
    return (cost - reference) / abs(reference)


def route_segments(instance: Instance, routes: list[list[int]]):
    """Segments of every robot's closed route.

    Returns ``(p, q, robot, p_node, q_node)``: segment end points ``(S, 2)``, the robot of each
    segment, and whether each end point is a node (a site or the depot) rather than a waypoint
    inside a leg's path.
    """
    ps, qs, robot, pn, qn = [], [], [], [], []
    for k, route in enumerate(routes):
        tour = instance.tour(route, k)  # from the robot's start
        if not tour:
            continue
        if instance.paths is None:  # straight legs between nodes: one segment per leg, at once
            pts = instance.coords[tour]
            ps.append(pts[:-1])
            qs.append(pts[1:])
            robot.append(np.full(len(tour) - 1, k))
            pn.append(np.ones(len(tour) - 1, dtype=bool))
            qn.append(np.ones(len(tour) - 1, dtype=bool))
            continue
        for a, b in zip(tour[:-1], tour[1:], strict=True):
            pts = instance.leg(a, b)
            s = len(pts) - 1
            ps.append(pts[:-1])
            qs.append(pts[1:])
            robot.append(np.full(s, k))
            is_node = np.zeros(s + 1, dtype=bool)
            is_node[[0, -1]] = True
            pn.append(is_node[:-1])
            qn.append(is_node[1:])
    if not ps:
        z = np.zeros((0, 2))
        return z, z, np.zeros(0, int), np.zeros(0, bool), np.zeros(0, bool)
    return (
        np.concatenate(ps),
        np.concatenate(qs),
        np.concatenate(robot),
        np.concatenate(pn),
        np.concatenate(qn),
    )


def count_crossings(instance: Instance, routes: list[list[int]]) -> int:
    """Number of pairs of segments of different robots' closed routes that share a point other
    than a common end point (a node both segments end at, e.g. the depot).

    Segments that cross, that touch (one ends on the other's interior, such as a route passing
    through another robot's site) or that overlap along a stretch all count once per pair.
    Legs follow :meth:`Instance.leg`, so grid paths are checked segment by segment.
    """
    return len(crossing_pairs(instance, routes))


def crossing_pairs(instance: Instance, routes: list[list[int]]) -> list[tuple[int, int]]:
    """Index pairs ``(a, b)`` into :func:`route_segments` of the segments that cross."""
    p, q, robot, p_node, q_node = route_segments(instance, routes)
    a, b = _candidate_pairs(p, q, robot)
    if a.size == 0:
        return []
    scale = max(1.0, float(np.abs(np.concatenate([p, q])).max()))
    eps = 1e-9 * scale * scale  # tolerance on cross products (squared length units)

    d1 = _orient(p[b], q[b], p[a])
    d2 = _orient(p[b], q[b], q[a])
    d3 = _orient(p[a], q[a], p[b])
    d4 = _orient(p[a], q[a], q[b])
    z1, z2, z3, z4 = (np.abs(d) <= eps for d in (d1, d2, d3, d4))
    proper = (d1 * d2 < 0) & (d3 * d4 < 0) & ~(z1 | z2 | z3 | z4)
    degenerate = (z1 | z2 | z3 | z4) & ~((d1 * d2 > 0) & ~z1 & ~z2) & ~((d3 * d4 > 0) & ~z3 & ~z4)

    pairs = [(int(x), int(y)) for x, y in zip(a[proper], b[proper], strict=True)]
    tol = 1e-9 * scale
    # most touching pairs are two legs at the depot (or at one site): segments that are not
    # parallel share at most one point, and where both end at the same node that point is it,
    # a common node end point, so no crossing (the test below, in numpy at once)
    da, db = a[degenerate], b[degenerate]
    d = q[da] - p[da], q[db] - p[db]
    cross = d[0][:, 0] * d[1][:, 1] - d[0][:, 1] * d[1][:, 0]
    longer = np.maximum(np.maximum(np.hypot(*d[0].T), np.hypot(*d[1].T)), 1.0)
    common = np.zeros(da.size, dtype=bool)
    for e1, n1 in ((p[da], p_node[da]), (q[da], q_node[da])):
        for e2, n2 in ((p[db], p_node[db]), (q[db], q_node[db])):
            common |= n1 & n2 & np.all(e1 == e2, axis=1)
    left = ~(common & (np.abs(cross) > tol * longer))
    for x, y in zip(da[left], db[left], strict=True):
        if _touch_is_crossing(
            p[x], q[x], p_node[x], q_node[x], p[y], q[y], p_node[y], q_node[y], tol
        ):
            pairs.append((int(x), int(y)))
    return pairs


def crossing_points(instance: Instance, routes: list[list[int]]) -> np.ndarray:
    """One ``(x, y)`` point per crossing (the shared point, or an overlap's midpoint), for plots."""
    p, q, *_ = route_segments(instance, routes)
    points = []
    for a, b in crossing_pairs(instance, routes):
        shared = _shared_points(p[a], q[a], p[b], q[b], 1e-9 * max(1.0, float(np.abs(p).max())))
        if shared is None or isinstance(shared, str):
            ends = np.array([p[a], q[a], p[b], q[b]])
            shared = ends.mean(axis=0)
        points.append(shared)
    return np.array(points).reshape(-1, 2)


def _orient(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Cross product (q - p) x (r - p), row-wise."""
    return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])


def _candidate_pairs(p: np.ndarray, q: np.ndarray, robot: np.ndarray):
    """Segment pairs of different robots whose bounding boxes overlap (a sweep over x)."""
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    order = np.argsort(lo[:, 0], kind="stable")
    xlo, xhi = lo[order, 0], hi[order, 0]
    # partners of sorted segment i: sorted positions i+1 .. end_i-1 (start x within i's x-range)
    end = np.searchsorted(xlo, xhi, side="right")
    count = np.maximum(end - np.arange(len(order)) - 1, 0)
    first = np.repeat(np.arange(len(order)), count)
    offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    second = first + 1 + offset
    a, b = order[first], order[second]
    keep = (robot[a] != robot[b]) & (lo[a, 1] <= hi[b, 1]) & (lo[b, 1] <= hi[a, 1])
    return a[keep], b[keep]


def _touch_is_crossing(p1, q1, p1n, q1n, p2, q2, p2n, q2n, tol) -> bool:
    """Decide a pair of segments that touch or are collinear: do they share a point other than
    a common node end point?"""
    shared = _shared_points(p1, q1, p2, q2, tol)
    if shared is None:
        return False
    if isinstance(shared, str):  # overlap along a stretch
        return True
    ends1 = [e for e, is_node in ((p1, p1n), (q1, q1n)) if is_node]
    ends2 = [e for e, is_node in ((p2, p2n), (q2, q2n)) if is_node]
    common = any(np.linalg.norm(shared - e) <= tol for e in ends1) and any(
        np.linalg.norm(shared - e) <= tol for e in ends2
    )
    return not common


def _shared_points(p1, q1, p2, q2, tol):
    """``None`` if the segments are disjoint, ``"overlap"`` if they share a stretch, else the one
    shared point."""
    d1, d2 = q1 - p1, q2 - p2
    denom = d1[0] * d2[1] - d1[1] * d2[0]
    len1, len2 = np.hypot(*d1), np.hypot(*d2)
    if abs(denom) > tol * max(len1, len2, 1.0):  # not parallel: at most one point
        w = p2 - p1
        t = (w[0] * d2[1] - w[1] * d2[0]) / denom
        u = (w[0] * d1[1] - w[1] * d1[0]) / denom
        et, eu = tol / max(len1, tol), tol / max(len2, tol)
        if -et <= t <= 1 + et and -eu <= u <= 1 + eu:
            return p1 + np.clip(t, 0, 1) * d1
        return None
    # parallel: shared only if collinear
    w = p2 - p1
    if abs(d1[0] * w[1] - d1[1] * w[0]) > tol * max(len1, 1.0):
        return None
    axis = d1 / len1 if len1 > 0 else (d2 / len2 if len2 > 0 else np.array([1.0, 0.0]))
    s1 = sorted((0.0, float(d1 @ axis)))
    s2 = sorted((float((p2 - p1) @ axis), float((q2 - p1) @ axis)))
    lo, hi = max(s1[0], s2[0]), min(s1[1], s2[1])
    if lo > hi + tol:
        return None
    if hi - lo > tol:
        return "overlap"
    return p1 + lo * axis
