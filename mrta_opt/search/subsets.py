"""The exact subset dynamic programme (the ``subset-dp`` solver's, and ``milp``'s for small
instances).

Two stages, both exact for any non-negative cost matrices (asymmetric, non-metric, zeros):

1. **Held-Karp** over all subsets at once, once per cost matrix of the fleet
   (:attr:`~mrta_opt.Instance.cost_classes`: one for identical robots, one per speed or robot
   matrix otherwise): ``best_c[S]`` is the cheapest closed route from the depot through
   exactly the sites ``S`` in matrix ``c`` (direct arcs between consecutive sites, as route
   costs are defined). A route's length is its cost plus the service times of ``S``, a
   constant of ``S``, so the cheapest order of ``S`` is also its shortest: ``S`` fits robot
   ``k`` exactly when ``best_c(k)[S] + service(S) <= limit_k``, and ``S`` is open to ``k``
   only if ``k`` may serve every site of ``S`` (its sensors, :attr:`~mrta_opt.Instance.allowed`).
2. **Assignment** of disjoint subsets to robots, robot by robot, over the subsets open to each:
   ``g_k[M] = min over S ⊆ M of g_{k-1}[M \\ S] ⊕ w_k[S]`` (``S`` empty only with idle robots
   allowed), where ``⊕`` is the objective's :meth:`~mrta_opt.objective.Objective.combine`:
   ``+`` for ``sum``, ``max`` for ``makespan``. ``g_m[all sites]`` is the optimum; infinity
   proves infeasibility. The makespan's tie-break by the total is a second, min-sum pass over
   the subsets whose route costs at most the optimal makespan (a DP over ``(max, total)``
   pairs would not be exact: the best pair of a part need not extend to the best whole).

``C 2^n n^2`` steps for the first stage (``C`` cost matrices) and at most ``(m - 2) 3^n`` per
pass of the second (the first robot's table is its weights, the last needs all sites only;
robots that differ in nothing try only the subsets with the lowest site, half of them):
for ``n = 18`` sites the whole DP took (one run) 0.26 s with 2 identical robots and 0.85 s with 4,
against 0.81 and 1.74 s with ``m 3^n`` (``benchmarks/bench_subsets.py``); at 20 sites 1.6 s
and 6.4 s. The milp solver hands instances of up to 15 sites to it, and up to
:data:`DP_MAX_SITES` those its MIP proves slowly, so every such instance gets a verdict
(optimal or infeasible) in seconds, whatever its budgets.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit  # numba's, applied on the first call (numba is slow to import)
from ..errors import SolverError
from ..instance import Instance
from ..objective import Objective

#: Largest instance (sites) the DP accepts: ``3^20`` is about 3.5e9 steps per robot (20 sites x
#: 4 identical robots 6.4 s, x 2 1.6 s).
DP_MAX_SITES = 20
#: Most memory its arrays may take (20 sites: 0.19 GB per cost matrix)
DP_MAX_BYTES = 2 * 1024**3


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
def _assign(weight, allow_empty, alike):  # pragma: no cover - compiled
    """Min-cost assignment of disjoint subsets covering all sites, one per robot (row).

    The first robot's table is its weights (only the empty set is left to the others), so
    it costs ``2^n``, not ``3^n``; the last robot's is needed for all sites only. ``alike``:
    every row is the same (robots that differ in nothing), so any plan can be relabelled
    to give robot ``k`` the lowest site robots ``0..k`` cover, and idle robots the first
    numbers: only subsets that hold the lowest site of ``mask`` are tried (half of them; the
    empty one where ``mask`` is empty)."""
    m, full = weight.shape
    inf = np.inf
    choice = np.zeros((m, full), dtype=np.int32)
    g = weight[0].copy()
    if not allow_empty:
        g[0] = inf
    for mask in range(full):
        choice[0, mask] = mask
    for k in range(1, m):
        h = np.full(full, inf)
        w = weight[k]
        last_level = k == m - 1
        for mask in range(full):
            if last_level and mask != full - 1:
                continue
            low = mask & -mask if alike else 0
            rest_mask = mask ^ low
            # every submask of rest_mask, with the lowest site added where alike
            part = rest_mask
            while True:
                sub = part | low
                if (sub != 0 or allow_empty) and w[sub] < inf:
                    rest = g[mask ^ sub]
                    if rest < inf and rest + w[sub] < h[mask]:
                        h[mask] = rest + w[sub]
                        choice[k, mask] = sub
                if part == 0:
                    break
                part = (part - 1) & rest_mask
        g = h
    return g[full - 1], choice


@njit(cache=True)
def _assign_max(weight, allow_empty, alike):  # pragma: no cover - compiled
    """:func:`_assign` with ``max`` in place of ``+``: the least possible longest route."""
    m, full = weight.shape
    inf = np.inf
    choice = np.zeros((m, full), dtype=np.int32)
    g = np.maximum(weight[0], 0.0)
    if not allow_empty:
        g[0] = inf
    for mask in range(full):
        choice[0, mask] = mask
    for k in range(1, m):
        h = np.full(full, inf)
        w = weight[k]
        last_level = k == m - 1
        for mask in range(full):
            if last_level and mask != full - 1:
                continue
            low = mask & -mask if alike else 0
            rest_mask = mask ^ low
            part = rest_mask
            while True:
                sub = part | low
                if (sub != 0 or allow_empty) and w[sub] < inf:
                    rest = g[mask ^ sub]
                    val = rest if rest > w[sub] else w[sub]
                    if val < h[mask]:
                        h[mask] = val
                        choice[k, mask] = sub
                if part == 0:
                    break
                part = (part - 1) & rest_mask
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


def estimated_seconds(
    n_sites: int, n_robots: int, cost_classes: int = 1, passes: int = 1, alike: bool = False
) -> float:
    """Rough compiled run time of :func:`solve_subsets` on this kind of machine, for deciding
    up front whether it fits a limit: ``cost_classes`` Held-Karp tables of ``2^n n^2`` steps
    (memory-bound, about 3.5 ns a step), ``passes`` assignment passes (2 for the makespan) of
    ``m 2^n + (m - 2) 3^n`` steps, half the latter for robots ``alike`` (about 1.3 ns a step).
    Measured (``benchmarks/bench_subsets.py``'s instances): 20 sites x 2 identical robots
    1.6 s (estimate 1.5), x 4 6.4 s (6.0), 18 x 8 with matrices of their own 5.7 s (5.4)."""
    n, m = n_sites, min(n_robots, n_sites)
    assign = m * 2**n + max(m - 2, 0) * 3**n * (0.5 if alike else 1.0)
    return 3.5e-9 * cost_classes * 2**n * n**2 + 1.3e-9 * passes * assign


def estimated_bytes(n_sites: int, n_robots: int, cost_classes: int = 1) -> int:
    """The DP's largest arrays: per cost class the Held-Karp paths (``2^n x n`` floats and
    parents), per robot its weights, their temporaries and its choices."""
    full = 2**n_sites
    return cost_classes * full * n_sites * 9 + min(n_robots, n_sites) * full * 28


def _alike(instance: Instance) -> bool:
    """Whether the robots differ in nothing the DP sees: costs, budget and sensors."""
    return (
        len(instance.cost_classes) == 1
        and np.unique(instance.budget_limits).size == 1
        and instance.allowed is None
    )


def estimated_seconds_for(instance: Instance) -> float:
    """:func:`estimated_seconds` for ``instance`` (its cost matrices, fleet and objective)."""
    passes = 1 if instance.objective is Objective.SUM else 2
    return estimated_seconds(
        instance.n_sites, instance.n_robots, len(instance.cost_classes), passes, _alike(instance)
    )


def fits_memory(instance: Instance) -> bool:
    """Whether the DP's arrays for ``instance`` fit :data:`DP_MAX_BYTES`."""
    need = estimated_bytes(instance.n_sites, instance.n_robots, len(instance.cost_classes))
    return need <= DP_MAX_BYTES


def load_kernels() -> None:
    """Compile (or load from numba's cache) the kernels, once per process."""
    global _loaded
    if not _loaded:
        tiny = Instance(cost=np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 1.0], [2.0, 1.0, 0.0]]))
        solve_subsets(tiny)
        solve_subsets(tiny.with_objective(Objective.MAKESPAN))
        _loaded = True


def _robots(instance: Instance, n: int) -> np.ndarray:
    """The robots the assignment needs. With idle robots allowed and more robots than sites,
    at most ``n`` robots of a kind (same costs and sensors) serve a site, and the ones with the
    largest budgets can take any plan the others can: the rest stay home."""
    m = instance.n_robots
    if not (instance.allow_idle and m > n):
        return np.arange(m)
    allowed = instance.allowed
    kinds: dict[tuple, list[int]] = {}
    for k in range(m):
        key = (int(instance.robot_class[k]), None if allowed is None else allowed[k].tobytes())
        kinds.setdefault(key, []).append(k)
    keep: list[int] = []
    for members in kinds.values():
        members = np.asarray(members)
        order = np.argsort(-instance.budgets[members], kind="stable")[:n]
        keep.extend(members[order].tolist())
    return np.sort(np.asarray(keep, dtype=np.int64))


def solve_subsets(instance: Instance) -> tuple[float, list[list[int]] | None]:
    """Optimal objective value and routes (matrix indices, robot ``k`` travels ``routes[k]``),
    or ``(inf, None)`` when no plan meets the budgets (and sensors).

    For the makespan objective the routes are, among the plans of least makespan, one of
    least total cost.

    Raises :class:`~mrta_opt.errors.SolverError` above :data:`DP_MAX_SITES` sites or
    :data:`DP_MAX_BYTES` of arrays.
    """
    sites = np.asarray(instance.sites, dtype=np.int64)
    n, m = len(sites), instance.n_robots
    if n > DP_MAX_SITES:
        raise SolverError(f"subset-dp: {n} sites is more than the {DP_MAX_SITES} it can take")
    if not fits_memory(instance):
        need = estimated_bytes(n, m, len(instance.cost_classes)) / 1024**3
        raise SolverError(
            f"subset-dp: {n} sites with {len(instance.cost_classes)} cost matrices need about "
            f"{need:.1f} GiB, more than the {DP_MAX_BYTES / 1024**3:.0f} GiB it may take"
        )
    if not instance.allow_idle and m > n:
        return np.inf, None
    full = 1 << n
    masks = np.arange(full)
    service = np.zeros(full)
    for v in range(n):
        service += ((masks >> v) & 1) * instance.service_times[sites[v]]
    tables = []
    for c in range(len(instance.cost_classes)):
        cost = np.ascontiguousarray(instance.cost_classes[c], dtype=float)
        tables.append(_held_karp_all(cost, instance.depot, sites))
    robots = _robots(instance, n)
    limits = instance.budget_limits[robots]
    classes = instance.robot_class[robots]
    best = np.stack([tables[int(c)][0] for c in classes])  # (robots, full) route costs
    weight = np.where(best + service[None, :] <= limits[:, None], best, np.inf)
    if instance.allowed is not None:
        for q, k in enumerate(robots):
            banned = 0
            for v in range(n):
                if not instance.allowed[k, sites[v]]:
                    banned |= 1 << v
            weight[q, (masks & banned) != 0] = np.inf
    weight[:, 0] = 0.0
    idle = bool(instance.allow_idle)
    # robots that differ in nothing the plan sees (the same weights; :func:`_alike` says so
    # up front): their subsets may come in any order
    alike = bool((weight == weight[0]).all())
    if instance.objective is Objective.MAKESPAN:
        value, _ = _assign_max(weight, idle, alike)
        if not np.isfinite(value):
            return np.inf, None
        # the tie-break: least total over the plans whose every route costs at most that
        # (the optimum is one of the weights: exact ties are kept, nothing above them)
        weight = np.where(weight <= value, weight, np.inf)
    value, choice = _assign(weight, idle, alike)
    if not np.isfinite(value):
        return np.inf, None
    routes: list[list[int]] = [[] for _ in range(m)]
    mask = full - 1
    for q in range(len(robots) - 1, -1, -1):
        sub = int(choice[q, mask])
        _, last, parent = tables[int(classes[q])]
        routes[int(robots[q])] = _route(sub, last, parent, sites)
        mask ^= sub
    if instance.objective is Objective.SUM:
        return float(sum(instance.route_cost(r, k) for k, r in enumerate(routes))), routes
    return instance.objective_value(routes), routes
