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

The kernel is compiled with numba when it is installed (plain Python otherwise).
"""

from __future__ import annotations

import numpy as np

from ..instance import Instance

try:  # numba is a dependency; the fallback keeps the module importable in odd environments
    from numba import njit
except ImportError:  # pragma: no cover

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


#: Relative slack when comparing a route length with its budget (far inside the validator's).
BUDGET_RTOL = 1e-9


@njit(cache=True)
def _split_kernel(tour, cost, length, depot, budgets, allow_idle):  # pragma: no cover - compiled
    n = tour.shape[0]
    m = budgets.shape[0]
    inf = np.inf
    value = np.full((m + 1, n + 1), inf)
    pred = np.full((m + 1, n + 1), -1, dtype=np.int64)
    value[0, 0] = 0.0
    for k in range(1, m + 1):
        cap = budgets[k - 1] * (1.0 + 1e-9) + 1e-12
        # at least k sites before the cut, and room for the remaining robots after it
        i_hi = n - 1 if allow_idle else n - (m - k) - 1
        for i in range(k - 1, i_hi + 1):
            base = value[k - 1, i]
            if base == inf:
                continue
            first = tour[i]
            c_path = 0.0
            l_path = 0.0
            j_hi = n if allow_idle else n - (m - k)
            for j in range(i + 1, j_hi + 1):
                last = tour[j - 1]
                if j > i + 1:
                    prev = tour[j - 2]
                    c_path += cost[prev, last]
                    l_path += length[prev, last]
                route_len = length[depot, first] + l_path + length[last, depot]
                if route_len > cap:
                    break
                total = base + cost[depot, first] + c_path + cost[last, depot]
                if total < value[k, j]:
                    value[k, j] = total
                    pred[k, j] = i
    return value, pred


def split(
    instance: Instance, tour: np.ndarray, budgets: np.ndarray | None = None
) -> tuple[float, list[list[int]]]:
    """Cut a giant tour optimally into one budget-feasible route per robot.

    Parameters
    ----------
    instance
        The instance (cost and length matrices, depot, fleet, ``allow_idle``).
    tour
        The sites' matrix indices in giant-tour order (each site once, depot excluded).
    budgets
        Budget per robot, default ``instance.budgets``.

    Returns
    -------
    ``(total_cost, routes)``: ``routes`` has one list of matrix indices per robot (empty lists
    for idle robots when allowed). ``(inf, [])`` when no split fits the budgets.
    """
    tour = np.ascontiguousarray(tour, dtype=np.int64)
    b = np.ascontiguousarray(instance.budgets if budgets is None else budgets, dtype=float)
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
