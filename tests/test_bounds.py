"""The cheap lower bounds: below every optimum, close on TSPs and mTSPs, fast on large instances."""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

import numpy as np
import pytest
from bruteforce import brute_force, random_instance
from scipy.sparse.csgraph import minimum_spanning_tree

import mrta_opt
from mrta_opt import bounds
from mrta_opt.bounds import held_karp_bound, lower_bound, lp_bound
from mrta_opt.instance import Instance

ROOT = Path(__file__).resolve().parents[1]
TSPLIB = Path(__file__).parent / "data" / "tsplib"

#: LKH-3 best min-sum mTSP values, every route non-empty, TSPLIB nint costs, depot = node 1
#: (shared/reference/mtsp-benchmarks/lkh3_minsum_nonempty_tsplib_int.csv), all proven optimal by
#: milp here (instances/lkh3-minsum/certified.csv): a valid bound is at most these.
LKH3_MINSUM = {
    ("eil51", 3): 443,
    ("eil51", 5): 468,
    ("eil51", 10): 577,
    ("eil51", 20): 886,
    ("berlin52", 3): 7735,
    ("berlin52", 5): 8124,
    ("berlin52", 10): 9345,
    ("berlin52", 20): 13045,
    ("eil76", 3): 555,
    ("eil76", 5): 575,
    ("eil76", 10): 660,
    ("eil76", 20): 928,
    ("rat99", 3): 1269,
    ("rat99", 5): 1355,
    ("rat99", 10): 1689,
    ("rat99", 20): 2740,
    ("kroA100", 3): 22059,
    ("kroA100", 5): 23139,
    ("kroA100", 10): 27136,
    ("kroA100", 20): 40134,
}


def euclidean(n_sites: int, seed: int, **kw) -> Instance:
    xy = np.random.default_rng(seed).uniform(0, 100, (n_sites + 1, 2))
    return Instance(cost=np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)), coords=xy, **kw)


def tsplib_optima() -> dict[str, float]:
    with open(TSPLIB / "optima.csv") as f:
        return {r["name"]: float(r["optimal_tour_length"]) for r in csv.DictReader(f)}


# -- validity against exhaustive enumeration -------------------------------------------------


@pytest.mark.parametrize("seed", range(40))
def test_held_karp_below_the_brute_force_optimum(seed):
    # m = 1..3, allow_idle on / off, budgets loose / binding, Euclidean / explicit non-metric
    inst = random_instance(seed)
    best, _ = brute_force(inst)
    bound = held_karp_bound(inst)
    assert bound >= 0
    if math.isfinite(best):
        assert bound <= best + 1e-6


@pytest.mark.parametrize("seed", range(0, 56, 3))
def test_below_the_brute_force_optimum(seed):
    inst = random_instance(seed)
    best, _ = brute_force(inst)
    bound = lower_bound(inst, time_limit=5)
    assert bound >= 0
    if math.isfinite(best):
        assert bound <= best + 1e-6


@pytest.mark.parametrize("allow_idle", [False, True])
def test_asymmetric_and_per_robot_budgets_stay_valid(allow_idle):
    rng = np.random.default_rng(4)
    for _ in range(5):
        cost = rng.integers(1, 60, size=(7, 7)).astype(float)
        for m, budgets in [(1, None), (2, [150.0, 300.0]), (3, None)]:
            inst = Instance(cost=cost, n_robots=m, budgets=budgets, allow_idle=allow_idle)
            best, _ = brute_force(inst)
            if math.isfinite(best):
                assert held_karp_bound(inst) <= best + 1e-6
                assert lower_bound(inst) <= best + 1e-6


def test_idle_robots_take_the_cheapest_fleet_size():
    # far-apart pairs: one robot per pair is cheap, a single tour is dear; with idle robots
    # allowed and non-metric costs either can win, and the bound must cover both
    rng = np.random.default_rng(7)
    for _ in range(10):
        a = rng.integers(1, 100, size=(7, 7)).astype(float)
        cost = np.triu(a, 1) + np.triu(a, 1).T
        for m in (2, 3):
            inst = Instance(cost=cost, n_robots=m, allow_idle=True)
            best, _ = brute_force(inst)
            assert held_karp_bound(inst) <= best + 1e-6


def test_degenerate_fleets_do_not_crash():
    inst = Instance(cost=[[0, 3], [3, 0]], n_robots=3, allow_idle=True)
    assert held_karp_bound(inst) == lower_bound(inst) == 6.0  # one site, out and back
    # fewer sites than robots, no idling: infeasible, any bound is valid; it must just return
    inst = Instance(cost=[[0, 3, 4], [3, 0, 5], [4, 5, 0]], n_robots=3)
    assert held_karp_bound(inst) >= 0


# -- known optima and best-known values --------------------------------------------------------


def test_held_karp_on_eil51_is_the_held_karp_bound():
    inst = mrta_opt.load_instance(TSPLIB / "eil51.tsp")
    bound = held_karp_bound(inst)
    assert 0.99 * 426 <= bound <= 426
    assert bound == 423  # the Held-Karp bound of eil51 is 422.5, rounded up: costs are integers


@pytest.mark.parametrize(
    "name",
    ["eil51", "berlin52", "st70", "eil76", "pr76", "rat99", "kroA100", "eil101", "ch150", "a280"],
)
def test_held_karp_below_tsplib_optima(name):
    optimum = tsplib_optima()[name]
    bound = held_karp_bound(mrta_opt.load_instance(TSPLIB / f"{name}.tsp"))
    assert 0.97 * optimum <= bound <= optimum  # pr76: the Held-Karp gap is 2.8%


@pytest.mark.parametrize(("name", "m"), sorted(LKH3_MINSUM))
def test_held_karp_below_lkh3_mtsp_values(name, m):
    inst = mrta_opt.load_instance(TSPLIB / f"{name}.tsp").with_fleet(robots=m)
    assert not inst.allow_idle and inst.depot == 0
    value = LKH3_MINSUM[name, m]
    bound = held_karp_bound(inst)
    assert 0.97 * value <= bound <= value


def test_paper_instances_below_proven_optima():
    with open(ROOT / "instances" / "optima.csv") as f:
        optima = {r["instance"]: float(r["value"]) for r in csv.DictReader(f)}
    for i in range(10):
        inst = mrta_opt.load_instance(ROOT / "instances" / f"paper-s{i}.vrp")
        optimum = optima[f"paper-s{i}"]
        hk, lp, best = held_karp_bound(inst), lp_bound(inst), lower_bound(inst)
        assert best == max(hk, lp)
        # budgets bind here and neither bound sees them fully: 0.92-0.98 of the optimum
        assert 0.9 * optimum <= best <= optimum + 1e-6


def test_tight_on_a_circle_tsp():
    angles = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    xy = 50 * np.c_[np.cos(angles), np.sin(angles)]
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    perimeter = 30 * cost[0, 1]
    assert lower_bound(Instance(cost=cost)) == pytest.approx(perimeter, rel=1e-6)
    assert held_karp_bound(Instance(cost=cost)) == pytest.approx(perimeter, rel=1e-6)
    assert held_karp_bound(Instance(cost=cost)) <= perimeter


def test_rounds_up_only_integer_costs():
    inst = mrta_opt.load_instance(TSPLIB / "eil51.tsp")
    assert held_karp_bound(inst) == int(held_karp_bound(inst))
    assert held_karp_bound(euclidean(30, 1)) != int(held_karp_bound(euclidean(30, 1)))


# -- the pieces of the Held-Karp bound ----------------------------------------------------------


def test_prim_matches_scipy_on_penalised_costs():
    inst = euclidean(120, 3, n_robots=2)
    hk = bounds._HeldKarp(inst, neighbours=10)
    pi = np.random.default_rng(0).normal(0, 20, inst.n_sites)  # negative weights too
    _, _, w = hk._tree_dense(pi)
    c = inst.cost[np.ix_(inst.sites, inst.sites)] + pi[:, None] + pi[None, :]
    shift = 1 - c.min()
    np.fill_diagonal(c, -shift)  # no self loops once shifted
    expected = minimum_spanning_tree(c + shift).sum() - shift * (inst.n_sites - 1)
    assert w.sum() == pytest.approx(expected, rel=1e-9)


def lagrangian(inst: Instance, pi: np.ndarray) -> float:
    """The relaxation of bounds.py written out independently: complete graph, scipy MST,
    every fleet size k allowed, depot incidences chosen by brute force."""
    s, n = inst.sites, inst.n_sites
    c = np.minimum(inst.cost, inst.cost.T)
    w = c[np.ix_(s, s)] + pi[:, None] + pi[None, :]
    shift = 1 - w.min()
    np.fill_diagonal(w, 0)
    tree = minimum_spanning_tree(np.triu(w + shift, 1)).tocoo()
    tree_w = np.sort(tree.data - shift)
    depot = np.sort(c[inst.depot, s] + pi)
    ks = range(1, inst.n_robots + 1) if inst.allow_idle else [inst.n_robots]
    values = []
    for k in ks:
        doubled = k - 1 if n > k else k  # some path has two sites when n > k
        incidences = 2 * depot[:doubled].sum() + depot[doubled : doubled + 2 * (k - doubled)].sum()
        values.append(tree_w[: n - k].sum() + incidences - 2 * pi.sum())
    return min(values)


@pytest.mark.parametrize("allow_idle", [False, True])
def test_sparse_ascent_reports_the_exact_value(allow_idle):
    # above COMPLETE_GRAPH_SITES the ascent runs on nearest neighbours; the returned value must
    # be the complete graph's Lagrangian value, whatever the candidate graph missed
    inst = euclidean(200, 5, n_robots=4, allow_idle=allow_idle)
    for neighbours in (2, 3, 10):  # 2 and 3: deliberately too few
        hk = bounds._HeldKarp(inst, neighbours=neighbours)
        assert not hk.complete
        value = hk.ascent(time.perf_counter() + 30, 200, None)
        assert value == pytest.approx(lagrangian(inst, hk.best_pi), rel=1e-9)
    # and with enough neighbours the sparse ascent loses next to nothing against the complete graph
    complete = bounds._HeldKarp(inst, neighbours=inst.n_sites)
    assert value >= 0.999 * complete.ascent(time.perf_counter() + 30, 200, None)
    rng = np.random.default_rng(1)
    for _ in range(3):
        pi = rng.normal(0, 5, inst.n_sites)
        assert bounds._HeldKarp(inst, 10).exact(pi)[0] == pytest.approx(lagrangian(inst, pi))


def test_upper_bound_steers_but_never_raises_above_it():
    inst = mrta_opt.load_instance(TSPLIB / "berlin52.tsp").with_fleet(robots=5)
    bound = held_karp_bound(inst, upper_bound=8124)
    assert 0.99 * 8124 <= bound <= 8124
    # a wrong (too low) estimate only slows the ascent: the value is still a valid bound
    assert held_karp_bound(inst, upper_bound=4000) <= 8124


# -- scale ----------------------------------------------------------------------------------


def test_large_instance_within_time():
    inst = euclidean(300, 0, n_robots=4)
    t = time.perf_counter()
    bound = lower_bound(inst, time_limit=5)
    assert time.perf_counter() - t < 5 * 1.1 + 3
    # Beardwood-Halton-Hammersley: a 300-point tour in the unit-100 square is about 0.7124 sqrt(nA)
    assert 0.8 * 0.7124 * math.sqrt(300 * 100 * 100) < bound


def test_thousand_sites_eight_robots_in_seconds():
    inst = euclidean(1000, 0, n_robots=8)
    t = time.perf_counter()
    bound = lower_bound(inst, time_limit=10)
    elapsed = time.perf_counter() - t
    assert elapsed < 5
    assert 0.95 * 0.7124 * math.sqrt(1000 * 100 * 100) < bound
    greedy = mrta_opt.solve(inst, solver="greedy", seed=0)
    assert bound <= greedy.total_cost


def test_depot_anywhere_in_the_matrix():
    inst = euclidean(60, 2, n_robots=3)  # sparse candidate graph: 60 sites
    order = np.r_[1:31, 0, 31:61]  # the same sites in the same order, the depot at index 30
    moved = Instance(cost=inst.cost[np.ix_(order, order)], depot=30, n_robots=3)
    assert held_karp_bound(moved) == pytest.approx(held_karp_bound(inst), rel=1e-12)


@pytest.mark.parametrize("n_robots", [1, 2])
def test_robot_starts_bound_below_the_optimum(n_robots):
    # one robot away from the depot has no start task type and no matrix of its own: the
    # relaxation must still drop its start, or the symmetric copy gets its depot row back
    # (lower_bound raised "two_index needs a symmetric cost matrix")
    from mrta_opt.search.subsets import solve_subsets

    rng = np.random.default_rng(29)
    xy = rng.uniform(0, 100, size=(10, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    starts = [5] if n_robots == 1 else [5, 0]
    inst = Instance(cost=cost, coords=xy, n_robots=n_robots, robot_starts=starts)
    optimum, routes = solve_subsets(inst)
    assert routes is not None
    assert 0 < lower_bound(inst, time_limit=2) <= optimum * (1 + 1e-9)
    assert 0 < lp_bound(inst, time_limit=2) <= optimum * (1 + 1e-9)
