"""Prins' split: the optimal cut of a giant tour into budget-feasible routes of a fixed fleet.

A giant tour is a permutation of the sites. :func:`split` cuts it into consecutive pieces, one
per robot, each a closed route from and to the depot, minimising the total cost (Prins 2004, with
a route-count dimension for the fixed fleet). It is a shortest path over cut points with one
layer per robot::

    V[k][j] = min over i < j of V[k-1][i] + cost(route through tour[i:j])
              subject to length(tour[i:j]) <= budget of robot k-1

so the k-th piece of the tour goes to robot ``k - 1``. With equal budgets this is the optimal
split; with per-robot budgets it is optimal among splits that give the pieces to robots in
order. Every robot gets a non-empty piece unless ``allow_idle``, in which case some robots may
stay home. A piece grows only while its length fits the budget, so one split costs
O(n · m · L) for pieces of at most L sites (O(n² · m) with no budget).

The kernel is compiled with numba when it is installed (plain Python otherwise), on the first
call or by :func:`load_kernel`.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit  # numba's, applied on the first call (numba is slow to import)
from ..instance import Instance


@njit(cache=True)
def _split_kernel(
    tour, cost, length, depot, budgets, allow_idle, penalty
):  # pragma: no cover - compiled
    n = tour.shape[0]
    m = budgets.shape[0]
    inf = np.inf
    value = np.full((m + 1, n + 1), inf)
    pred = np.full((m + 1, n + 1), -1, dtype=np.int64)
    value[0, 0] = 0.0
    # the costs the loops read, gathered once in tour order: the inner loop then reads arrays
    # in sequence instead of an n x n matrix at random (30x faster at 10,000 sites, same sums)
    arc_c = np.zeros(n)  # arc_c[t]: cost of the arc tour[t - 1] -> tour[t]
    arc_l = np.zeros(n)
    out_c = np.empty(n)  # depot -> tour[t]
    out_l = np.empty(n)
    in_c = np.empty(n)  # tour[t] -> depot
    in_l = np.empty(n)
    for t in range(n):
        v = tour[t]
        if t > 0:
            arc_c[t] = cost[tour[t - 1], v]
            arc_l[t] = length[tour[t - 1], v]
        out_c[t] = cost[depot, v]
        out_l[t] = length[depot, v]
        in_c[t] = cost[v, depot]
        in_l[t] = length[v, depot]
    for k in range(1, m + 1):
        cap = budgets[k - 1]  # a budget limit: the tolerance is in it
        # at least k sites before the cut, and room for the remaining robots after it
        i_hi = n - 1 if allow_idle else n - (m - k) - 1
        for i in range(k - 1, i_hi + 1):
            base = value[k - 1, i]
            if base == inf:
                continue
            c_path = 0.0
            l_path = 0.0
            j_hi = n if allow_idle else n - (m - k)
            for j in range(i + 1, j_hi + 1):
                if j > i + 1:
                    c_path += arc_c[j - 1]
                    l_path += arc_l[j - 1]
                over = out_l[i] + l_path + in_l[j - 1] - cap
                if over > 0 and penalty == inf:
                    break
                total = base + out_c[i] + c_path + in_c[j - 1]
                if over > 0:
                    total += penalty * over
                if total < value[k, j]:
                    value[k, j] = total
                    pred[k, j] = i
    return value, pred


def split(
    instance: Instance,
    tour: np.ndarray,
    budgets: np.ndarray | None = None,
    penalty: float = np.inf,
) -> tuple[float, list[list[int]]]:
    """Cut a giant tour optimally into one budget-feasible route per robot.

    Parameters
    ----------
    instance
        The instance (cost and length matrices, depot, fleet, ``allow_idle``).
    tour
        The sites' matrix indices in giant-tour order (each site once, depot excluded).
    budgets
        Budget limit per robot (largest length that fits), default
        ``instance.budget_limits``.
    penalty
        Cost per unit of length over a robot's budget limit. ``inf`` (the default): pieces
        over their budget are cut off. A finite penalty lets every piece grow (O(n² · m)) and
        returns the least cost + penalty × excess (a plain GA's decoder for tours no split
        fits); the caller recomputes cost and excess from the routes.

    Returns
    -------
    ``(total_cost, routes)``: ``routes`` has one list of matrix indices per robot (empty lists
    for idle robots when allowed). ``(inf, [])`` when no split fits the budgets.
    """
    tour = np.ascontiguousarray(tour, dtype=np.int64)
    b = np.ascontiguousarray(instance.budget_limits if budgets is None else budgets, dtype=float)
    m, n = len(b), len(tour)
    if n == 0:
        return (0.0, [[] for _ in range(m)]) if instance.allow_idle or m == 0 else (np.inf, [])
    value, pred = _split_kernel(
        tour,
        np.ascontiguousarray(instance.cost),
        np.ascontiguousarray(instance.length),
        instance.depot,
        b,
        instance.allow_idle,
        float(penalty),
    )
    if instance.allow_idle:
        ks = np.arange(1, m + 1)
        k = int(ks[np.argmin(value[1:, n])])
    else:
        k = m
    best = float(value[k, n])
    if not np.isfinite(best):
        return np.inf, []
    routes: list[list[int]] = []
    j = n
    for q in range(k, 0, -1):
        i = int(pred[q, j])
        routes.append([int(v) for v in tour[i:j]])
        j = i
    routes.reverse()
    routes += [[] for _ in range(m - k)]
    return best, routes


def giant_tour(routes: list[list[int]]) -> np.ndarray:
    """Concatenate routes (matrix indices) into a giant tour, the inverse of :func:`split`."""
    parts = [np.asarray(r, dtype=np.int64) for r in routes if len(r)]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def load_kernel() -> None:
    """Load (or compile) the split kernel now, for the argument types :func:`split` passes."""
    from .local_search import tiny_instance

    instance = tiny_instance()
    split(instance, np.array(instance.sites, dtype=np.int64))
