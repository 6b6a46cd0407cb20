"""Tour merging (:class:`~mrta_opt.models.union_tsp.UnionTSP`,
:func:`~mrta_opt.search.tsp.merge_tours`): the shortest tour in the union of given tours' edges,
checked by hand and against every tour of the union graph."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from mrta_opt.models.union_tsp import UnionTSP
from mrta_opt.search import tsp
from mrta_opt.search.tsp import MERGE_SITES, improve_routes, load_kernel, merge_tours


def circle(n: int) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    xy = np.column_stack([np.cos(a), np.sin(a)])
    return np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))


def cost_of(cost, nodes, route) -> float:
    r = [int(nodes[0]), *route, int(nodes[0])]
    return float(sum(cost[a, b] for a, b in zip(r, r[1:], strict=False)))


def swapped(n: int, i: int) -> np.ndarray:
    t = np.arange(n)
    t[[i, i + 1]] = t[[i + 1, i]]
    return t


def test_each_tour_right_on_one_half_merges_into_the_circle():
    # on 12 points of a circle the optimum is the circle's order; tour A swaps two neighbours
    # in the first half, tour B two in the second: each is worse than the circle, and the
    # union holds every edge of the circle, so the merge is the circle (by hand: 12 chords)
    n = 12
    c = circle(n)
    nodes = np.arange(n)
    a, b = swapped(n, 2), swapped(n, 8)
    best_input = min(cost_of(c, nodes, t[1:].tolist()) for t in (a, b))
    route = merge_tours(c, nodes, [a, b], 10.0)
    assert sorted(route) == list(range(1, n))
    assert cost_of(c, nodes, route) == pytest.approx(n * c[0, 1])
    assert cost_of(c, nodes, route) < best_input - 1e-9
    assert route in (list(range(1, n)), list(range(n - 1, 0, -1)))


def test_the_merge_is_the_best_tour_of_the_union_graph_by_enumeration():
    # 8 random points, three random tours: every Hamiltonian cycle of the union graph listed
    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 10, (8, 2))
    c = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    nodes = np.array([5, 0, 1, 2, 3, 4, 6, 7])  # the depot is node 5 of the matrix
    tours = [np.concatenate([[0], rng.permutation(np.arange(1, 8))]) for _ in range(3)]
    form = UnionTSP(c, tours, nodes)
    union = {(int(a), int(b)) for a, b in zip(form.a, form.b, strict=True)}
    best = np.inf
    for perm in itertools.permutations(range(1, 8)):
        t = (0, *perm)
        edges = {(min(u, v), max(u, v)) for u, v in zip(t, t[1:] + (0,), strict=True)}
        if edges <= union:
            best = min(best, sum(c[nodes[u], nodes[v]] for u, v in edges))
    route = merge_tours(c, nodes, tours, 10.0)
    assert sorted(route) == sorted(nodes[1:].tolist())
    assert cost_of(c, nodes, route) == pytest.approx(best)
    assert best <= min(cost_of(c, nodes, nodes[t[1:]].tolist()) for t in tours) + 1e-9


def test_encode_and_tour():
    c = circle(6)
    tours = [np.arange(6), np.array([0, 2, 1, 3, 5, 4])]
    form = UnionTSP(c, tours)
    # the circle's six edges and the second tour's four others (1-2 and 4-5 are shared)
    union = {(int(a), int(b)) for a, b in zip(form.a, form.b, strict=True)}
    assert union == {(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (0, 5), (0, 2), (1, 3), (3, 5), (0, 4)}
    x = form.encode(tours[1])
    assert x.sum() == 6 and not form.lazy_cuts(x)
    assert form.tour(x).tolist() in ([0, 2, 1, 3, 5, 4], [0, 4, 5, 3, 1, 2])
    with pytest.raises(ValueError, match="outside the union"):
        form.encode(np.array([0, 1, 2, 4, 3, 5]))  # edge 2-4
    assert form.tour(np.zeros(form.model.n_vars)) is None
    with pytest.raises(ValueError, match="each of the 6 nodes once"):
        UnionTSP(c, [np.array([0, 1, 2, 3, 4, 4])])
    with pytest.raises(ValueError, match="three nodes"):
        UnionTSP(c[:2, :2], [np.array([0, 1])])


def test_two_subtours_are_each_cut():
    # the union of the 6-cycle and 0-2-1-3-5-4 holds the triangles 0-1-2 and 3-4-5
    c = circle(6)
    form = UnionTSP(c, [np.arange(6), np.array([0, 2, 1, 3, 5, 4])])
    pos = {(int(a), int(b)): k for k, (a, b) in enumerate(zip(form.a, form.b, strict=True))}
    x = np.zeros(form.model.n_vars)
    for e in [(0, 1), (1, 2), (0, 2), (3, 4), (4, 5), (3, 5)]:
        x[pos[e]] = 1.0
    assert all(r.violation(x) == 0 for r in form.model.rows)  # every degree is 2
    assert form.tour(x) is None
    rows = form.lazy_cuts(x)
    assert len(rows) == 2
    for r in rows:
        assert (r.lo, r.hi) == (2.0, np.inf) and r.activity(x) == 0.0
        # the union's edges between the triangles, by hand
        crossing = {(int(form.a[i]), int(form.b[i])) for i in r.index}
        assert crossing == {(2, 3), (0, 5), (1, 3), (0, 4)}


def test_a_long_route_is_merged_and_never_costlier(monkeypatch):
    load_kernel()
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (MERGE_SITES + 20, 2))
    c = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    route = list(range(1, len(xy)))
    seen = []
    real = tsp.merge_tours

    def spy(cost, nodes, tours, limit):
        out = real(cost, nodes, tours, limit)
        # each tour's cost as the cycle it is (its array need not start at the depot)
        cyclic = [float(cost[nodes[t], nodes[np.roll(t, -1)]].sum()) for t in tours]
        seen.append((len(tours), cyclic, out))
        return out

    monkeypatch.setattr(tsp, "merge_tours", spy)
    for kw in ({"kicks": [200]}, {"seconds": 0.5}):
        seen.clear()
        out = improve_routes([c], [route], 0, seed=0, **kw)[0]
        assert sorted(out) == route
        assert len(seen) == 1 and seen[0][0] == tsp.MERGE_LINES
        merged = seen[0][2]
        assert merged is not None and cost_of(c, [0], merged) <= min(seen[0][1]) + 1e-9
        assert cost_of(c, [0], out) <= cost_of(c, [0], merged) + 1e-9
    # without a clock the lines run by kicks: the same seed, the same route
    assert improve_routes([c], [route], 0, seed=0, kicks=[200]) == improve_routes(
        [c], [route], 0, seed=0, kicks=[200]
    )
    # a short route is not merged, nor one above MERGE_MAX_SITES
    seen.clear()
    improve_routes([c], [route[: MERGE_SITES - 1]], 0, seed=0, kicks=[50])
    assert not seen
    monkeypatch.setattr(tsp, "MERGE_MAX_SITES", len(route) - 1)
    improve_routes([c], [route], 0, seed=0, kicks=[50])
    assert not seen


def test_the_merge_gives_up_when_building_its_model_takes_the_time():
    c = circle(12)
    assert merge_tours(c, np.arange(12), [swapped(12, 2), swapped(12, 8)], 0.0) is None


def test_a_failing_backend_leaves_the_runs_best_tour(monkeypatch):
    from mrta_opt.errors import SolverError
    from mrta_opt.solvers import milp

    def fail(self, *args, **kwargs):
        raise SolverError("backend: scip failed: injected")

    monkeypatch.setattr(milp._MathOpt, "solve", fail)
    c = circle(12)
    assert merge_tours(c, np.arange(12), [swapped(12, 2), swapped(12, 8)], 10.0) is None
    load_kernel()
    rng = np.random.default_rng(1)
    xy = rng.uniform(0, 100, (MERGE_SITES + 5, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    route = list(range(1, len(xy)))
    out = improve_routes([cost], [route], 0, seed=0, kicks=[100])[0]
    assert sorted(out) == route and cost_of(cost, [0], out) < cost_of(cost, [0], route)


@pytest.mark.parametrize("solver", ["cluster-ls", "ga"])
def test_merge_runs_is_an_option_of_the_solvers(solver, monkeypatch):
    import mrta_opt
    from mrta_opt.errors import SolverError
    from mrta_opt.generate import paper_instance
    from mrta_opt.solvers import make

    with pytest.raises(SolverError, match="^merge_runs:"):
        make(solver, merge_runs=0)
    calls = []
    real = tsp.merge_tours

    def spy(*args):
        if len(args[1]) > 6:  # not load_merge's tiny route
            calls.append(len(args[2]))
        return real(*args)

    monkeypatch.setattr(tsp, "merge_tours", spy)
    inst = paper_instance(sites=MERGE_SITES + 10, robots=2, budget=None, seed=0)
    # two robots, every one used, no budget: one route of 200 sites or more
    for runs, expect in ((1, []), (3, [3])):
        calls.clear()
        opts = {"merge_runs": runs}
        if solver == "ga":
            opts.update(generations=2, population_size=4)
        res = mrta_opt.solve(inst, solver=solver, seed=0, bound=None, **opts)
        assert max(len(r) for r in res.solution.routes) >= MERGE_SITES
        assert calls == expect
