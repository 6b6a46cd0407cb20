"""Prins' split: the optimal cut of a giant tour into budget-feasible routes of a fixed fleet.

A giant tour is a permutation of the sites. :func:`split` cuts it into consecutive pieces, one
per robot, each a closed route from and to the depot, best for the instance's objective (Prins
2004, with a route-count dimension for the fixed fleet). It is a shortest path over cut points
with one layer per robot::

    V[k][j] = min over i < j of V[k-1][i] (+ or max) value(route of robot k-1 through tour[i:j])
              subject to length(tour[i:j]) <= budget of robot k-1

so the pieces go to the robots in their order: the first piece to robot 0 (or the first robot
that is not idle), the next to a later robot, and so on. Every robot gets a non-empty piece
unless ``allow_idle``.

The default instance (min-sum, robots that travel alike, no task types, and one budget for all
if idle robots are allowed) is split as it always was, idle robots (when allowed) last, in
O(n · m) (Vidal 2016's linear split, with the budget as the resource): a piece's value is a
term of its first site plus a term of its last, so each layer is a sliding-window minimum over
the starts whose piece fits. That window only moves forward when lengths obey the triangle
inequality through the depot (``length[u, depot] <= length[u, v] + length[v, depot]`` and
``length[depot, v] <= length[depot, u] + length[u, v]``, checked once per instance), or when
there is no budget. Where only the first holds, a quadratic kernel stops growing a piece at
the first length over the budget; instances with neither (rounded TSPLIB distances, explicit
matrices) take the general kernel, which assumes nothing but lengths >= 0 and gives the same
split or, where a faster kernel would have stopped too early, a better one.

In general the split is optimal among the splits that give the pieces to robots in increasing
order, any robot left idle when allowed (between busy ones too: where budgets differ, that may
be the only way to fit). A piece given to robot ``k`` is priced in ``k``'s own cost matrix
(:meth:`~mrta_opt.Instance.costs_of`), measured against ``k``'s budget in ``k``'s length
matrix, and allowed only if ``k`` may serve every site in it
(:attr:`~mrta_opt.Instance.allowed`). Every giant tour of a plan's routes in robot order
(:func:`giant_tour`) splits into that plan or a better one, so no plan is out of reach.

For the makespan objective the split is a min-max split in two passes: the first finds the
least longest route ``M`` (``max`` in place of ``+`` above), the second the least total among
the splits whose routes all cost at most ``M`` (the objective's tie-break; ``M`` plus a relative
:data:`TIE` of 1e-9, as a longest route summed in another order may differ from ``M`` in its last
bit), so the result is optimal for the key ``(longest, total)`` of
:meth:`mrta_opt.objective.Objective.key`, longest routes within that tolerance counted as equal.

Outside the default case (and in the penalised split) a piece grows only while its length fits
the budget (and, in the second min-max pass, while its cost stays within ``M``), so one split
costs O(n · m · L) for pieces of at most L sites (O(n² · m) with no budget).

The kernels are compiled with numba when it is installed (plain Python otherwise), on the first
call or by :func:`load_kernel`.
"""

from __future__ import annotations

import weakref

import numpy as np

from .._jit import njit  # numba's, applied on the first call (numba is slow to import)
from ..errors import InternalError
from ..instance import Instance
from ..objective import Objective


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
                    break  # lengths grow with j (split calls this only where they do)
                total = base + out_c[i] + c_path + in_c[j - 1]
                if over > 0:
                    total += penalty * over
                if total < value[k, j]:
                    value[k, j] = total
                    pred[k, j] = i
    return value, pred


@njit(cache=True)
def _linear_split_kernel(tour, cost, length, depot, budgets, allow_idle):  # pragma: no cover
    """The default split in O(n · m) (Vidal 2016's split for a limited fleet, with the budget
    as the resource): the value of piece ``tour[i:j]`` is ``a[i] + b[j]`` with ``a[i] =
    V[k-1][i] + c(depot, tour[i]) - C[i]`` and ``b[j] = C[j-1] + c(tour[j-1], depot)`` (``C``
    the prefix sums of the tour's arc costs), so each layer is a sliding-window minimum of
    ``a`` over the starts whose piece fits the budget, kept in a monotone deque. The window is
    an interval that only moves forward when lengths obey the triangle inequality through the
    depot (dropping a piece's first site or its last never lengthens it; :func:`split` checks
    that once per instance). Same optimum as :func:`_split_kernel`; among equal values the
    earliest start, as there (values from prefix sums, so they may differ in the last bits)."""
    n = tour.shape[0]
    m = budgets.shape[0]
    inf = np.inf
    value = np.full((m + 1, n + 1), inf)
    pred = np.full((m + 1, n + 1), -1, dtype=np.int64)
    value[0, 0] = 0.0
    C = np.zeros(n)  # C[t]: the cost of the tour's path tour[0] .. tour[t]
    D = np.zeros(n)  # its length
    out_c = np.empty(n)
    out_l = np.empty(n)
    in_c = np.empty(n)
    in_l = np.empty(n)
    for t in range(n):
        v = tour[t]
        if t > 0:
            C[t] = C[t - 1] + cost[tour[t - 1], v]
            D[t] = D[t - 1] + length[tour[t - 1], v]
        out_c[t] = cost[depot, v]
        out_l[t] = length[depot, v]
        in_c[t] = cost[v, depot]
        in_l[t] = length[v, depot]
    a = np.empty(n)
    dq = np.empty(n, dtype=np.int64)
    for k in range(1, m + 1):
        cap = budgets[k - 1]
        i_lo = k - 1
        i_hi = n - 1 if allow_idle else n - (m - k) - 1
        j_hi = n if allow_idle else n - (m - k)
        head, tail, lo = 0, 0, i_lo
        for j in range(i_lo + 1, j_hi + 1):
            i = j - 1  # the piece may now start at tour[j - 1]
            base = value[k - 1, i]
            if i <= i_hi and base < inf:
                a[i] = base + out_c[i] - C[i]
                while tail > head and a[dq[tail - 1]] > a[i]:
                    tail -= 1
                dq[tail] = i
                tail += 1
            # the first start whose piece tour[start:j] fits: all later ones fit too
            while lo < j and out_l[lo] + (D[j - 1] - D[lo]) + in_l[j - 1] > cap:
                lo += 1
            while head < tail and dq[head] < lo:
                head += 1
            if head < tail:
                i = dq[head]
                value[k, j] = a[i] + C[j - 1] + in_c[j - 1]
                pred[k, j] = i
    return value, pred


@njit(cache=True)
def _fleet_split_kernel(
    tour,
    costs,
    lengths,
    robot_class,
    allowed,
    depot,
    budgets,
    allow_idle,
    idle_last,
    penalty,
    minmax,
    cap,
):  # pragma: no cover - compiled
    """The split in general: ``costs``/``lengths`` ``(C, n, n)`` per cost class,
    ``robot_class`` ``(m,)``, ``allowed`` ``(m, n)`` (robot may serve node). ``idle_last``:
    idle robots only after the last piece (the default split's rule). ``minmax``: pieces'
    values combine by ``max``, else by ``+``. ``cap``: no piece may be worth more.
    ``pred[k, j] == j``: robot ``k - 1`` is idle. No triangle inequality is assumed."""
    n = tour.shape[0]
    m = budgets.shape[0]
    n_class = costs.shape[0]
    inf = np.inf
    value = np.full((m + 1, n + 1), inf)
    pred = np.full((m + 1, n + 1), -1, dtype=np.int64)
    value[0, 0] = 0.0
    arc_c = np.zeros((n_class, n))  # as in _split_kernel, per cost class
    arc_l = np.zeros((n_class, n))
    out_c = np.empty((n_class, n))
    out_l = np.empty((n_class, n))
    in_c = np.empty((n_class, n))
    in_l = np.empty((n_class, n))
    for c in range(n_class):
        for t in range(n):
            v = tour[t]
            if t > 0:
                arc_c[c, t] = costs[c, tour[t - 1], v]
                arc_l[c, t] = lengths[c, tour[t - 1], v]
            out_c[c, t] = costs[c, depot, v]
            out_l[c, t] = lengths[c, depot, v]
            in_c[c, t] = costs[c, v, depot]
            in_l[c, t] = lengths[c, v, depot]
    # piece tour[i:j] grows into tour[i:j + 1] by arc_l[j] + in_l[j] - in_l[j - 1] whatever i;
    # after the last place where that is negative, a piece over its budget stays over
    last_drop = np.zeros(n_class, dtype=np.int64)
    for c in range(n_class):
        for t in range(1, n):
            if arc_l[c, t] + in_l[c, t] < in_l[c, t - 1]:
                last_drop[c] = t
    free_start = allow_idle and not idle_last  # a piece may start after idle robots
    for k in range(1, m + 1):
        q = k - 1  # the robot of this layer
        c = robot_class[q]
        limit = budgets[q]
        if allow_idle:
            for j in range(n if idle_last else 0, n + 1):
                value[k, j] = value[k - 1, j]
                pred[k, j] = j
        i_hi = n - 1 if allow_idle else n - (m - k) - 1
        j_hi = n if allow_idle else n - (m - k)
        for i in range(0 if free_start else k - 1, i_hi + 1):
            base = value[k - 1, i]
            if base == inf:
                continue
            c_path = 0.0
            l_path = 0.0
            for j in range(i + 1, j_hi + 1):
                if not allowed[q, tour[j - 1]]:
                    break
                if j > i + 1:
                    c_path += arc_c[c, j - 1]
                    l_path += arc_l[c, j - 1]
                if out_c[c, i] + c_path > cap:
                    break  # costs are >= 0: every longer piece is worth more than cap too
                over = out_l[c, i] + l_path + in_l[c, j - 1] - limit
                if over > 0 and penalty == inf:
                    if j > last_drop[c] or out_l[c, i] + l_path > limit:
                        break  # every longer piece is over the budget too
                    continue
                route = out_c[c, i] + c_path + in_c[c, j - 1]
                if over > 0:
                    route += penalty * over
                if route > cap:
                    continue
                if minmax:
                    total = max(base, route)
                else:  # summed as _split_kernel sums, to the last bit
                    total = base + out_c[c, i] + c_path + in_c[c, j - 1]
                    if over > 0:
                        total += penalty * over
                if total < value[k, j]:
                    value[k, j] = total
                    pred[k, j] = i
    return value, pred


@njit(cache=True)
def _routes_grow(length, depot):  # pragma: no cover - compiled
    """``(returns, departures)``: whether ``length[u, depot] <= length[u, v] + length[v,
    depot]`` for all ``u, v`` (a route grows when a site is added at its end, as the default
    kernel assumes), and whether ``length[depot, v] <= length[depot, u] + length[u, v]`` (it
    grows when one is added at its start; with the first, the linear kernel's window)."""
    n = length.shape[0]
    returns, departs = True, True
    for u in range(n):
        back = length[u, depot]
        for v in range(n):
            if length[u, v] + length[v, depot] < back:
                returns = False
            if length[depot, u] + length[u, v] < length[depot, v]:
                departs = False
        if not (returns or departs):
            break
    return returns, departs


#: Relative tolerance within which two longest routes tie in the min-max split's second pass
TIE = 1e-9

#: Per instance: (whether it is the default case, whether its routes grow as sites are added
#: at their ends, and at their starts too), found on its first split.
_CASES: weakref.WeakKeyDictionary[Instance, tuple[bool, bool, bool]] = weakref.WeakKeyDictionary()


def _case(instance: Instance) -> tuple[bool, bool, bool]:
    try:
        return _CASES[instance]
    except KeyError:
        pass
    default = (
        instance.objective is Objective.SUM
        and not instance.robot_specific
        and instance.allowed is None
    )
    grows, both = False, False
    if default:
        returns, departs = _routes_grow(np.ascontiguousarray(instance.length), instance.depot)
        grows, both = bool(returns), bool(returns and departs)
    _CASES[instance] = default, grows, both
    return default, grows, both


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
        The instance (cost and length matrices per robot, depot, fleet, ``allow_idle``, task
        types, objective).
    tour
        The sites' matrix indices in giant-tour order (each site once, depot excluded).
    budgets
        Budget limit per robot (largest length that fits), default
        ``instance.budget_limits``.
    penalty
        Cost per unit of length over a robot's budget limit. ``inf`` (the default): pieces
        over their budget are cut off. A finite penalty lets every piece grow (O(n² · m)) and
        returns the best split for route values cost + penalty × excess (a plain GA's decoder
        for tours no split fits); the caller recomputes cost and excess from the routes. Task
        types are never relaxed.

    Returns
    -------
    ``(value, routes)``: ``routes`` has one list of matrix indices per robot, ``routes[k]``
    robot ``k``'s (empty lists for idle robots when allowed); ``value`` is the objective's value
    of the route values (their sum, or the longest for makespan). ``(inf, [])`` when no split
    fits the budgets (and task types).
    """
    tour = np.ascontiguousarray(tour, dtype=np.int64)
    b = np.ascontiguousarray(instance.budget_limits if budgets is None else budgets, dtype=float)
    m, n = len(b), len(tour)
    if n == 0:
        return (0.0, [[] for _ in range(m)]) if instance.allow_idle or m == 0 else (np.inf, [])
    penalty = float(penalty)
    default, grows, linear = _case(instance)
    if default and instance.allow_idle and b.min() < b.max():
        default = False  # robots differ in budget: one may have to stay home between busy ones
    unlimited = not np.isfinite(b).any()
    if not (default and (grows or penalty != np.inf or unlimited)):
        return _fleet_split(instance, tour, b, penalty, idle_last=default)
    args = (
        tour,
        np.ascontiguousarray(instance.cost),
        np.ascontiguousarray(instance.length),
        instance.depot,
        b,
        instance.allow_idle,
    )
    if penalty == np.inf and (linear or unlimited):
        value, pred = _linear_split_kernel(*args)
    else:
        value, pred = _split_kernel(*args, penalty)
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


def _fleet_split(
    instance: Instance, tour: np.ndarray, budgets: np.ndarray, penalty: float, idle_last: bool
) -> tuple[float, list[list[int]]]:
    """:func:`split` by the general kernel (``idle_last``: idle robots last, as the default
    split leaves them)."""
    m = len(budgets)
    allowed = instance.allowed
    if allowed is None:
        allowed = np.ones((m, instance.n_nodes), dtype=np.bool_)
        allowed.setflags(write=False)  # as the instance's: one compiled kernel for both
    args = (
        tour,
        np.ascontiguousarray(instance.cost_classes),
        np.ascontiguousarray(instance.class_lengths),
        np.ascontiguousarray(instance.robot_class, dtype=np.int64),
        np.ascontiguousarray(allowed, dtype=np.bool_),
        instance.depot,
        budgets,
        instance.allow_idle,
        idle_last,
        penalty,
    )
    n = len(tour)
    minmax = instance.objective is Objective.MAKESPAN
    value, pred = _fleet_split_kernel(*args, minmax, np.inf)
    best = float(value[m, n])
    if not np.isfinite(best):
        return np.inf, []
    if minmax:  # the least total among the splits whose longest route is the least, best
        # (within a rounding tolerance: the same longest summed in another order may come out
        # one ulp above best, and that split's total must not be lost to it)
        value, pred = _fleet_split_kernel(*args, False, best + TIE * max(1.0, abs(best)))
        if not np.isfinite(value[m, n]):  # pragma: no cover - the first pass's split fits
            raise InternalError(f"{instance.name}: the min-max split lost its own split")
    routes: list[list[int]] = [[] for _ in range(m)]
    j = n
    for k in range(m, 0, -1):
        i = int(pred[k, j])
        routes[k - 1] = [int(v) for v in tour[i:j]]
        j = i
    return best, routes


def giant_tour(routes: list[list[int]]) -> np.ndarray:
    """Concatenate routes (matrix indices) into a giant tour, the inverse of :func:`split`."""
    parts = [np.asarray(r, dtype=np.int64) for r in routes if len(r)]
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def load_kernel(fleet: bool = True) -> None:
    """Load (or compile) the split kernels now, for the argument types :func:`split` passes:
    the default instance's, and with ``fleet`` the one for robots of their own, task types and
    the makespan objective."""
    from .local_search import tiny_instance

    instance = tiny_instance()
    split(instance, np.array(instance.sites, dtype=np.int64))
    if fleet:
        split(instance.with_objective(Objective.MAKESPAN), np.array(instance.sites, dtype=np.int64))
