"""Chained Lin-Kernighan on one route (:mod:`mrta_opt.search.tsp`): TSPLIB optima, properties,
and what ``cluster-ls`` does with it."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

import mrta_opt
from mrta_opt.generate import paper_instance
from mrta_opt.instance import Instance
from mrta_opt.search import tsp
from mrta_opt.search.tsp import (
    CANDIDATES,
    TourImprover,
    improve_route,
    improve_routes,
    jointly,
    load_kernel,
    polish,
    worth_polishing,
)

TSPLIB = Path(__file__).resolve().parents[1] / "data" / "tsplib"


@pytest.fixture(scope="module", autouse=True)
def kernel_loaded():
    load_kernel()


def tour_cost(cost: np.ndarray, depot: int, route) -> float:
    r = [depot, *route, depot]
    return float(sum(cost[a, b] for a, b in zip(r, r[1:], strict=False)))


def euclidean(n: int, seed: int) -> np.ndarray:
    xy = np.random.default_rng(seed).uniform(0, 100, (n, 2))
    return np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))


OPTIMA = {
    r["name"]: float(r["optimal_tour_length"]) for r in csv.DictReader(open(TSPLIB / "optima.csv"))
}


@pytest.mark.parametrize(
    "name", ["eil51", "berlin52", "st70", "eil76", "pr76", "kroA100", "eil101", "ch150", "a280"]
)
def test_reaches_the_tsplib_optimum(name):
    # from the file's order, seed 0; the proven optima of TSPLIB (tests/data/tsplib/optima.csv)
    inst = mrta_opt.load_instance(TSPLIB / f"{name}.tsp", robots=1)
    route = improve_route(inst.cost, list(inst.sites), inst.depot, kicks=3000, seed=0)
    assert sorted(route) == list(inst.sites)
    assert tour_cost(inst.cost, inst.depot, route) == pytest.approx(OPTIMA[name], abs=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_a_permutation_never_costlier_and_seeded(seed):
    cost = euclidean(120, seed)
    start = list(np.random.default_rng(seed).permutation(np.arange(1, 120)))
    a = improve_route(cost, start, 0, kicks=300, seed=seed)
    b = improve_route(cost, start, 0, kicks=300, seed=seed)
    assert a == b
    assert sorted(a) == list(range(1, 120))
    assert tour_cost(cost, 0, a) < tour_cost(cost, 0, start)
    imp = TourImprover(cost, start, 0, seed=seed)
    costs = [imp.run(0)] + [imp.run(50) for _ in range(6)]
    # kicks never lose ground
    assert all(x >= y - 1e-9 for x, y in zip(costs, costs[1:], strict=False))
    assert costs[-1] == pytest.approx(tour_cost(cost, 0, imp.route))


@pytest.mark.parametrize("n", [8, 9, 13, 400])
def test_the_kicks_keep_the_cost_exact_at_every_size(n):
    # a kick is written whichever of its three forms moves the fewest nodes, and tiny tours
    # make its walks meet: the cost carried from kick to kick must still be the tour's own
    cost = euclidean(n, n)
    start = list(range(1, n))
    imp = TourImprover(cost, start, 0, seed=3)
    for _ in range(5):
        c = imp.run(200)
        assert sorted(imp.route) == start
        assert c == pytest.approx(tour_cost(cost, 0, imp.route), abs=1e-9)
        # the walk's own tour, which may be a little costlier than the best
        t = imp.nodes[imp.t]
        assert imp.work[0] == pytest.approx(float(cost[t, np.roll(t, -1)].sum()), abs=1e-9)
        assert c <= imp.work[0] + 1e-9


def test_a_walk_keeps_a_slightly_costlier_tour_and_the_best_apart():
    # with the threshold, some kicks leave the walk on a costlier tour than the best so far;
    # without it (ACCEPT = 0), the walk's tour is always the best
    cost = euclidean(300, 5)
    imp = TourImprover(cost, list(range(1, 300)), 0, seed=1)
    imp.run(0)
    apart = 0
    for _ in range(20):
        best = imp.run(100)
        apart += imp.work[0] > best + 1e-9
    assert apart > 0
    assert best == pytest.approx(tour_cost(cost, 0, imp.route), abs=1e-9)


def test_no_threshold_is_the_walk_of_applegate_et_al(monkeypatch):
    monkeypatch.setattr(tsp, "ACCEPT", 0.0)
    cost = euclidean(300, 5)
    imp = TourImprover(cost, list(range(1, 300)), 0, seed=1)
    imp.run(0)
    for _ in range(10):
        best = imp.run(100)
        assert imp.work[0] == best and np.array_equal(imp.best, imp.t)


def test_the_depot_anywhere_and_the_route_returned_from_it():
    cost = euclidean(40, 3)
    depot = 17
    sites = [v for v in range(40) if v != depot]
    route = improve_route(cost, sites, depot, kicks=200)
    assert sorted(route) == sites and depot not in route
    assert tour_cost(cost, depot, route) < tour_cost(cost, depot, sites)


def test_asymmetric_costs_and_short_routes_come_back_unchanged():
    cost = euclidean(30, 1)
    cost[0, 5] += 3.0  # one asymmetric pair on the route
    start = list(range(1, 30))
    assert improve_route(cost, start, 0, kicks=100) == start
    assert improve_route(cost, [4, 2], 0, kicks=100) == [4, 2]
    assert improve_route(cost, [], 0, kicks=100) == []
    # the asymmetric pair off the route does not matter
    assert improve_route(cost, list(range(6, 30)), 0, kicks=100) != list(range(6, 30))


def test_routes_in_their_own_costs_within_a_time_share():
    cost = euclidean(60, 2)
    other = cost * 2.0  # a robot at half the speed: same order, twice the cost
    routes = [list(range(1, 30)), list(range(30, 60)), [7], []]
    routes[0].remove(7)
    out = improve_routes([cost, other, cost, cost], routes, 0, seconds=0.2, seed=1)
    assert [sorted(r) for r in out] == [sorted(r) for r in routes]
    for c, r, o in zip([cost, other], routes[:2], out[:2], strict=True):
        assert tour_cost(c, 0, o) < tour_cost(c, 0, r)
    with pytest.raises(ValueError, match="kicks or seconds"):
        improve_routes([cost], [routes[0]], 0)


def test_cluster_ls_polish_only_improves_an_untimed_search():
    # untimed, the ruin-and-recreate rounds are the same: chained LK can only shorten routes
    inst = paper_instance(sites=150, robots=3, budget=None, seed=4)
    off = mrta_opt.solve(inst, solver="cluster-ls", seed=0, bound=None, lk_kicks=0)
    on = mrta_opt.solve(inst, solver="cluster-ls", seed=0, bound=None)
    assert on.total_cost <= off.total_cost + 1e-9


def test_worth_polishing_screens_out_asymmetric_costs():
    cost = euclidean(30, 5)
    assert worth_polishing(Instance(cost=cost, n_robots=2))
    # a robot that starts away from the depot: its depot row is its start's, not symmetric
    assert not worth_polishing(Instance(cost=cost, n_robots=2, robot_starts=[0, 7]))
    skew = cost + np.triu(np.ones_like(cost))  # asymmetric everywhere
    np.fill_diagonal(skew, 0.0)
    assert not worth_polishing(Instance(cost=skew, n_robots=2))


def giant_of(routes, depot):
    return [v for k, r in enumerate(routes) for v in ([depot] if k else []) + list(r)]


def split(giant, depot):
    out = [[]]
    for v in giant:
        out.append([]) if v == depot else out[-1].append(v)
    return out


def test_nearest_candidates_count_the_depot_copies_as_one():
    cost = euclidean(40, 6)
    routes = [list(range(1, 14)), list(range(14, 27)), list(range(27, 40))]
    nodes = np.array([0, *giant_of(routes, 0)])
    copies = np.flatnonzero(nodes == 0)
    assert copies.size == 3
    for a, row in enumerate(tsp._nearest(cost, nodes, 0)):
        row = row[row >= 0]
        listed = nodes[row]
        # nearest first, the copies side by side, and CANDIDATES distinct nodes in all
        assert np.all(np.diff(cost[nodes[a], listed]) >= 0)
        assert np.unique(listed).size == CANDIDATES
        if nodes[a] == 0:
            assert 0 not in listed  # a copy never lists a copy
        elif 0 in listed:
            assert set(copies) <= set(row.tolist())


def brute_alpha(cost: np.ndarray) -> np.ndarray:
    """alpha(i, j) from scipy's spanning tree and a search of its paths: how much the minimum
    1-tree (a spanning tree of nodes 1.., and node 0's two lightest edges) grows when it must
    hold the edge i j."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    n = cost.shape[0]
    inner = cost[1:, 1:]
    weight = inner + (1.0 - inner.min())  # the same tree; csgraph reads positive entries only
    np.fill_diagonal(weight, 0.0)
    tree = minimum_spanning_tree(weight).tocoo()
    adjacent: dict[int, list[int]] = {v: [] for v in range(1, n)}
    for a, b in zip(tree.row + 1, tree.col + 1, strict=True):
        adjacent[a].append(b)
        adjacent[b].append(a)
    alpha = np.full((n, n), np.inf)
    second = np.sort(cost[0, 1:])[1]  # node 0's second edge
    for i in range(1, n):
        alpha[0, i] = alpha[i, 0] = max(0.0, cost[0, i] - second)
        heaviest = {i: -np.inf}  # along the tree path from i, by depth-first search
        stack = [i]
        while stack:
            a = stack.pop()
            for b in adjacent[a]:
                if b not in heaviest:
                    heaviest[b] = max(heaviest[a], cost[a, b])
                    stack.append(b)
        for j in range(1, n):
            if j != i:
                alpha[i, j] = cost[i, j] - heaviest[j]
    return alpha


@pytest.mark.parametrize("seed", range(4))
def test_alpha_candidates_match_a_brute_force_alpha(seed):
    # under penalties pi (zero, then random), the k smallest alphas of the penalised costs
    rng = np.random.default_rng(seed)
    cost = euclidean(30, seed)
    pi = np.zeros(30) if seed == 0 else rng.uniform(-5, 5, 30)
    got = tsp.K.alpha_lists(cost, 6, pi)
    penalised = cost + pi[:, None] + pi[None, :]
    alpha = brute_alpha(penalised)
    for i in range(30):
        row = got[i]
        assert i not in row and np.unique(row).size == 6
        assert np.all(np.diff(alpha[i, row]) >= -1e-9)  # smallest first (ties: float noise)
        rest = np.sort(np.delete(alpha[i], [i, *row]))
        assert alpha[i, row].max() <= rest[0] + 1e-9  # and none left out smaller


def test_the_ascent_raises_the_one_tree_bound_up_to_the_optimum():
    inst = mrta_opt.load_instance(TSPLIB / "eil51.tsp", robots=1)
    nodes = np.array([inst.depot, *inst.sites])
    n = nodes.size

    D = tsp.K.local_costs(inst.cost, nodes)

    def bound(pi):
        return tsp.K._one_tree(D, pi, *tsp.K._tree_arrays(n))[0]

    # towards the file's order (3.3 x the optimum), and towards a tour as good as polish has
    far = tour_cost(inst.cost, inst.depot, inst.sites)
    near = tour_cost(inst.cost, inst.depot, improve_route(inst.cost, inst.sites, 0, kicks=100))
    assert far > 3 * OPTIMA["eil51"] and near < 1.01 * OPTIMA["eil51"]
    at_far, at_near = (bound(tsp.K.ascent(D, 100, upper)) for upper in (far, near))
    assert bound(np.zeros(n)) < at_far < at_near <= OPTIMA["eil51"]
    assert at_near > 0.99 * OPTIMA["eil51"]  # Held-Karp: 422.5


@pytest.mark.parametrize("seed", range(3))
def test_the_sparse_ascent_on_the_complete_graph_is_the_dense_one(seed):
    # Kruskal on every edge finds the tree Prim finds: the same penalties, the same lists (in
    # the same order but where two alphas tie up to float noise)
    cost = euclidean(40, seed)
    nodes = np.arange(40)
    upper = tour_cost(cost, 0, range(1, 40))
    every = np.array([[j for j in range(40) if j != i] for i in range(40)])
    dense = tsp.K.alpha_nearest(cost, nodes, 6, 100, upper)
    sparse = tsp.K.sparse_alpha_nearest(cost, nodes, every, 6, 100, upper)
    assert np.array_equal(np.sort(sparse, axis=1), np.sort(dense, axis=1))


def test_the_sparse_ascent_gives_up_on_a_graph_that_does_not_span():
    # two clusters far apart, each node's 3 nearest in its own: no tree spans both
    xy = np.random.default_rng(0).uniform(0, 1, (40, 2))
    xy[20:] += 100
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    nodes = np.arange(40)
    pool = tsp._nearest(cost, nodes, 0, 3)
    assert tsp.K.sparse_alpha_nearest(cost, nodes, pool, 3, 50, 1e3) is None
    assert (
        tsp.K.sparse_alpha_nearest(cost, nodes, tsp._nearest(cost, nodes, 0, 25), 3, 50, 1e3)
        is not None
    )


def test_long_routes_take_alpha_candidates_from_their_nearest(monkeypatch):
    monkeypatch.setattr(tsp, "ALPHA_MAX_SITES", 30)
    cost = euclidean(120, 4)
    routes = [list(range(1, 40)), list(range(40, 80)), list(range(80, 120))]
    imp = TourImprover(cost, giant_of(routes, 0), 0)
    pool = tsp._nearest(cost, imp.nodes, 0, tsp.ALPHA_POOL)
    assert not np.array_equal(imp.cand, tsp._nearest(cost, imp.nodes, 0))
    for a, row in enumerate(imp.cand):
        assert row.min() >= 0 and np.unique(row).size == tsp.ALPHA_CANDIDATES
        assert set(row.tolist()) <= set(pool[a].tolist())
        if imp.nodes[a] == 0:
            assert 0 not in imp.nodes[row]


def test_alpha_candidates_never_list_a_copy_from_a_copy():
    cost = euclidean(40, 6)
    routes = [list(range(1, 14)), list(range(14, 27)), list(range(27, 40))]
    imp = TourImprover(cost, giant_of(routes, 0), 0)
    assert imp.cand.shape[1] == tsp.ALPHA_CANDIDATES
    for a, row in enumerate(imp.cand):
        assert row.min() >= 0 and np.unique(row).size == row.size and a not in row
        if imp.nodes[a] == 0:
            assert 0 not in imp.nodes[row]


def test_a_short_clock_takes_the_nearest_candidates_instead_of_the_ascent():
    cost = euclidean(300, 1)
    nodes = np.arange(300)
    nearest = tsp._nearest(cost, nodes, 0)
    alpha = tsp._candidates(cost, nodes, 0)
    assert not np.array_equal(alpha, nearest)
    assert np.array_equal(tsp._candidates(cost, nodes, 0, seconds=1e-4), nearest)
    # enough time for the steps it needs (0.1 s here) and the ascent runs in full
    assert np.array_equal(tsp._candidates(cost, nodes, 0, seconds=100.0), alpha)


def test_start_sets_the_tour_and_keeps_the_candidates():
    cost = euclidean(40, 2)
    imp = TourImprover(cost, list(range(1, 40)), 0)
    cand = imp.cand.copy()
    other = list(np.random.default_rng(0).permutation(np.arange(1, 40)))
    imp.start(other)
    assert imp.route == other and np.array_equal(imp.cand, cand)
    assert imp.run(10) <= tour_cost(cost, 0, other) + 1e-9
    assert sorted(imp.route) == list(range(1, 40))


@pytest.mark.parametrize("seed", range(4))
def test_a_giant_tour_never_joins_two_copies_of_the_depot(seed):
    # the depot in the middle of the sites: with an edge between two copies allowed (cost 0),
    # chained LK would empty routes, since one route through every site is shorter
    xy = np.random.default_rng(seed).uniform(0, 100, (61, 2))
    xy[0] = (50, 50)
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    routes = [list(r) for r in np.array_split(np.random.default_rng(seed).permutation(60) + 1, 4)]
    start = giant_of(routes, 0)
    imp = TourImprover(cost, start, 0, seed=seed)
    c = [imp.run(0), imp.run(400)]
    out = split(imp.route, 0)
    assert len(out) == 4 and all(out)
    assert sorted(v for r in out for v in r) == list(range(1, 61))
    assert c[1] <= c[0] < tour_cost(cost, 0, start)
    assert c[1] == pytest.approx(sum(tour_cost(cost, 0, r) for r in out), abs=1e-9)


def test_jointly_only_where_one_tour_keeps_the_instances_rules():
    inst = paper_instance(sites=30, robots=3, budget=None, seed=1)
    routes = [list(r) for r in np.array_split(inst.sites, 3)]
    assert jointly(inst, routes)
    assert not jointly(inst, [*routes[:2], []])  # a route left empty
    assert not jointly(inst, [list(inst.sites)])  # one robot
    cost = inst.cost
    for other in (
        Instance(cost=cost, n_robots=3, budgets=500.0),
        Instance(cost=cost, n_robots=3, budgets=[np.inf, np.inf, 900.0]),
        Instance(cost=cost, n_robots=3, allow_idle=True),
        Instance(cost=cost, n_robots=3, objective="makespan"),
        Instance(cost=cost, n_robots=3, robot_speeds=[1.0, 1.0, 2.0]),
        Instance(cost=cost, n_robots=3, robot_starts=[0, 0, 5]),
    ):
        assert not jointly(other, routes), other
    assert jointly(Instance(cost=cost, n_robots=3), routes)


def test_polish_moves_sites_between_routes_when_jointly_allows(monkeypatch):
    # two clusters, each route visiting half of each: reordering alone keeps both routes
    # crossing between the clusters; one tour through two depot copies takes each cluster
    # to one robot
    rng = np.random.default_rng(3)
    xy = np.vstack([[0, 0], rng.normal((-40, 40), 4, (20, 2)), rng.normal((40, 40), 4, (20, 2))])
    inst = Instance(cost=np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)), n_robots=2)
    routes = [list(range(1, 11)) + list(range(21, 31)), list(range(11, 21)) + list(range(31, 41))]
    joint = polish(inst, routes, lambda r: r, kicks_per_site=5, seed=0)
    monkeypatch.setattr(tsp, "jointly", lambda *a: False)
    alone = polish(inst, routes, lambda r: r, kicks_per_site=5, seed=0)
    assert [sorted(r) for r in alone] == [sorted(r) for r in routes]
    assert sorted(v for r in joint for v in r) == list(range(1, 41)) and all(joint)
    assert sorted(sorted(r) for r in joint) == [list(range(1, 21)), list(range(21, 41))]
    total = sum(tour_cost(inst.cost, 0, r) for r in joint)
    assert total < sum(tour_cost(inst.cost, 0, r) for r in alone) - 50


def nearest(cost: np.ndarray, k: int) -> np.ndarray:
    n = cost.shape[0]
    return np.argsort(cost + np.diag(np.full(n, np.inf)), axis=1)[:, :k].astype(np.int64)


def descend(cost: np.ndarray, tour: np.ndarray, alt, k: int) -> tuple[np.ndarray, float]:
    """LK descents from every node of ``tour`` (candidates: the ``k`` nearest) until one gains
    nothing: the last one tried every move from every node of the final tour."""
    n = cost.shape[0]
    cost = np.ascontiguousarray(cost).view()
    cost.setflags(write=False)
    nodes = np.arange(n, dtype=np.int64)
    cand = nearest(cost, k)
    t = np.array(tour, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    pos[t] = np.arange(n)
    work = np.full(2, np.nan)
    best = t.copy()
    last = np.inf
    while True:
        work[:] = np.nan
        got = tsp.K.chained_lk(
            t, pos, cost, nodes, cand, 0, 0, tsp.WALK, np.array(tsp.BREADTH, dtype=np.int64),
            tsp.MAX_DEPTH, 1e-9, work, np.array(alt, dtype=np.int64),
            np.array(tsp.ALT_CONTINUE, dtype=np.int64), tsp.ACCEPT, best,
        )  # fmt: skip
        assert np.array_equal(best, t)  # no kicks: the descent's tour is the best
        assert sorted(t) == list(range(n)) and all(t[pos] == np.arange(n))
        assert got == pytest.approx(float(cost[t, np.roll(t, -1)].sum()), abs=1e-9)
        if got >= last - 1e-9:
            return t, got
        last = got


def alternate_gains(cost: np.ndarray, t: np.ndarray, cand: np.ndarray) -> list[float]:
    """The gains of every improving move of the alternate first step's kind on the cycle
    ``t``, by enumeration: from ``t1`` in either direction, remove ``t1-t2``, add ``t2-t3``
    (``t3`` two or more steps on, at a gain), remove ``t3-t4`` with ``t4`` after ``t3``, add
    ``t4-t5`` (``t5`` between ``t2`` and ``t3``, at a gain), remove ``t5-t6`` (a neighbour of
    ``t5`` there) and close with ``t6-t1``; ``t3`` among ``t2``'s candidates ``cand``, ``t5``
    among ``t4``'s."""
    n = len(t)
    out = []
    for p in range(n):
        for d in (1, -1):
            s = [int(t[(p + d * i) % n]) for i in range(n)]
            t1, t2 = s[0], s[1]
            for i3 in range(3, n - 1):
                t3, t4 = s[i3], s[i3 + 1]
                g1 = cost[t1, t2] - cost[t2, t3]
                if g1 <= 1e-9 or t3 not in cand[t2]:
                    continue
                for i5 in range(1, i3):
                    t5 = s[i5]
                    g2 = g1 + cost[t3, t4] - cost[t4, t5]
                    if g2 <= 1e-9 or t5 not in cand[t4]:
                        continue
                    for i6 in (i5 - 1, i5 + 1):
                        if 1 <= i6 <= i3:
                            t6 = s[i6]
                            gain = g2 + cost[t5, t6] - cost[t6, t1]
                            if gain > 1e-7:
                                out.append(gain)
    return out


def test_the_alternate_first_step_leaves_no_such_move_and_finds_what_flips_miss():
    missed = 0
    for seed in range(12):
        cost = euclidean(30, seed)
        start = np.random.default_rng(seed).permutation(30)
        t, _ = descend(cost, start, (0, 0), 8)
        missed += bool(alternate_gains(cost, t, nearest(cost, 8)))
        t, _ = descend(cost, start, (30, 30), 8)
        assert alternate_gains(cost, t, nearest(cost, 8)) == []
    # LK's flips alone leave such moves on some of these local optima (2 of the 12)
    assert missed >= 1


def test_the_merged_runs_after_the_first_start_from_random_orders(monkeypatch):
    cost = euclidean(tsp.MERGE_SITES + 41, 5)
    route = list(range(1, tsp.MERGE_SITES + 41))
    starts = []
    real = TourImprover.start

    def spy(self, order):
        starts.append(list(order))
        real(self, order)

    monkeypatch.setattr(TourImprover, "start", spy)
    out = improve_routes([cost], [route], 0, kicks=[100], seed=3)[0]
    assert sorted(out) == route and tour_cost(cost, 0, out) < tour_cost(cost, 0, route)
    randoms = list(starts)
    assert len(randoms) == tsp.MERGE_LINES - 1
    assert all(sorted(s) == route and s != route for s in randoms)
    assert len({tuple(s) for s in randoms}) == len(randoms)
    # seeded: the same starts again
    starts.clear()
    improve_routes([cost], [route], 0, kicks=[100], seed=3)
    assert starts == randoms
    # a giant tour through copies of the depot keeps its order (a random one could join two)
    starts.clear()
    giant = route[:120] + [0] + route[120:]
    improve_routes([cost], [giant], 0, kicks=[100], seed=3)
    assert starts == []
    # and without MERGE_FROM_RANDOM every run starts from the route's order
    monkeypatch.setattr(tsp, "MERGE_FROM_RANDOM", False)
    starts.clear()
    improve_routes([cost], [route], 0, kicks=[100], seed=3)
    assert starts == []
