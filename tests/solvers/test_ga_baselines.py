"""The paper's GA baselines as options of ``ga``: the plain GA (``local_search=False``, Shao's)
and the smoothness-weighted fitness (``smoothness_weight``, Duan and Luo's)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import INSTANCES, euclidean, stranded, uniform

from mrta_opt import load_instance, solve
from mrta_opt.errors import InstanceError, SolverError
from mrta_opt.instance import Instance
from mrta_opt.metrics import turning_angle
from mrta_opt.result import Status
from mrta_opt.solvers import ga, make

PLAIN = {"local_search": False, "stall_generations": None}


@pytest.fixture(scope="module")
def paper_s0() -> Instance:
    return load_instance(INSTANCES / "paper-s0.vrp")


def _angle(instance: Instance, result) -> float:
    return turning_angle(instance, result.solution.index_routes(instance))


# -- turning_angle ------------------------------------------------------------------------------
def test_turning_angle_by_hand():
    inst = euclidean([[0, 0], [1, 0], [1, 1], [2, 0]], n_robots=2)
    # 0 -> (1,0) -> (1,1) -> 0: a left turn of 90 degrees, then 135 degrees back to the depot
    assert turning_angle(inst, [[1, 2], []]) == pytest.approx(math.pi / 2 + 3 * math.pi / 4)
    # straight on through (1,0) to (2,0), then back the way it came: 0 + pi
    assert turning_angle(inst, [[1, 3], []]) == pytest.approx(math.pi)
    # one site out and back turns pi; the routes add up; the depot itself adds nothing
    assert turning_angle(inst, [[2], [1, 3]]) == pytest.approx(2 * math.pi)
    assert turning_angle(inst, [[], []]) == 0


def test_turning_angle_at_a_site_on_the_depot_is_zero():
    inst = euclidean([[0, 0], [0, 0], [1, 0]], n_robots=1)
    assert turning_angle(inst, [[1, 2]]) == pytest.approx(math.pi)  # only the turn at (1, 0)


def test_turning_angle_needs_coordinates():
    inst = Instance(cost=np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0.0]]), n_robots=1)
    with pytest.raises(InstanceError, match="coords"):
        turning_angle(inst, [[1, 2]])


# -- options ------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "option, value",
    [
        ("local_search", "no"),
        ("local_search", 0),
        ("smoothness_weight", -1.0),
        ("smoothness_weight", math.inf),
        ("smoothness_weight", math.nan),
        ("smoothness_weight", True),
        ("smoothness_weight", "1"),
    ],
)
def test_bad_options_name_the_option(option, value):
    with pytest.raises(SolverError, match=option):
        make("ga", **{option: value})


def test_smoothness_is_refused_without_coordinates():
    inst = Instance(cost=np.array([[0, 3, 4], [3, 0, 2], [4, 2, 0.0]]), n_robots=1)
    with pytest.raises(SolverError, match="smoothness_weight: needs site coordinates"):
        solve(inst, solver="ga", smoothness_weight=1.0, generations=2)
    assert solve(inst, solver="ga", local_search=False, generations=2).solution is not None


# -- the plain GA (Shao's) ----------------------------------------------------------------------
def test_plain_ga_runs_no_local_search_and_no_construction(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("the plain GA must not call this")

    monkeypatch.setattr(ga, "LocalSearch", forbidden)
    for build in ("_sweep", "_random_nearest", "_random_insertion"):
        monkeypatch.setattr(ga._Search, build, forbidden)
    inst = uniform(9, 0, n_robots=3, budgets=250)  # no random permutation fits: penalised ones
    res = solve(inst, solver="ga", seed=0, generations=30, **PLAIN)
    assert res.solution is not None and res.metrics.budget_feasible


def test_smoothness_turns_the_distance_only_local_search_off(monkeypatch):
    monkeypatch.setattr(ga, "LocalSearch", lambda *a, **k: pytest.fail("local search ran"))
    res = solve(uniform(20, 3, n_robots=3), solver="ga", smoothness_weight=5.0, generations=5)
    assert res.solution is not None


@pytest.mark.parametrize(("seed", "budget"), [(0, 250), (1, 220), (2, None)])
def test_plain_ga_is_valid_and_never_below_the_optimum(seed, budget):
    # 9 sites, 3 robots: at budget 250 (seed 0) and 220 (seed 1) at most 1% of random
    # permutations split feasibly, so the penalised chromosomes have to find the feasible ones
    inst = uniform(9, seed, n_robots=3, budgets=budget)
    optimum = solve(inst, solver="subset-dp")
    assert optimum.status is Status.OPTIMAL
    for s in (0, 1, 2):
        res = solve(inst, solver="ga", seed=s, generations=30, **PLAIN)
        assert res.status is Status.FEASIBLE and res.metrics.budget_feasible
        assert res.total_cost >= optimum.total_cost * (1 - 1e-9)


def test_plain_ga_is_reproducible_per_seed(paper_s0):
    a, b, c = (
        solve(paper_s0, solver="ga", seed=s, generations=100, **PLAIN, bound=None)
        for s in (0, 0, 1)
    )
    assert a.solution is not None and c.solution is not None  # found by generations 55 and 45
    assert a.solution == b.solution
    assert np.array_equal(a.trace["best_cost"], b.trace["best_cost"], equal_nan=True)
    assert a.solution != c.solution


def test_plain_ga_trace_has_no_cost_until_a_chromosome_is_feasible(paper_s0):
    # random permutations of paper-s0 never fit the 500 m budgets: the first generations are
    # penalised chromosomes only
    res = solve(paper_s0, solver="ga", seed=0, generations=100, **PLAIN, bound=None)
    trace = res.trace["best_cost"]
    assert len(trace) == 101 and math.isnan(trace[0]) and trace[-1] == pytest.approx(res.total_cost)
    feasible = [c for c in trace if not math.isnan(c)]
    assert all(b <= a + 1e-9 for a, b in zip(feasible, feasible[1:], strict=False))


def test_plain_ga_without_a_feasible_chromosome_is_no_solution():
    res = solve(stranded(), solver="ga", generations=5, **PLAIN)
    assert res.status is Status.NO_SOLUTION and res.solution is None
    assert "budget" in res.message and "excess" in res.message


def test_plain_ga_is_worse_than_the_memetic_ga_on_paper_s0(paper_s0):
    # 100 plain generations: about 1,500-1,900 (0.9 s); 3 memetic ones: 721.75, the optimum
    plain = solve(paper_s0, solver="ga", seed=0, generations=100, **PLAIN, bound=None)
    memetic = solve(paper_s0, solver="ga", seed=0, generations=3, bound=None)
    assert plain.total_cost > 1.2 * memetic.total_cost


@pytest.mark.parametrize("options", [PLAIN, {"smoothness_weight": 10.0, **PLAIN}])
def test_baselines_keep_the_time_limit(options):
    inst = load_instance(INSTANCES / "paper-s1.vrp")
    res = solve(inst, solver="ga", time_limit=0.3, generations=None, **options, bound=None)
    assert res.status is Status.TIME_LIMIT and "time limit" in res.message
    assert res.runtime_s < 0.3 * 1.1 + 1.0


# -- the smoothness fitness (Duan and Luo's) ----------------------------------------------------
def test_smoothness_trace_and_reported_cost(paper_s0):
    w = 10.0
    res = solve(paper_s0, solver="ga", seed=0, generations=5, smoothness_weight=w, bound=None)
    trace = res.trace
    assert len(trace["best_fitness"]) == len(trace["smoothness"]) == len(trace["best_cost"]) == 6
    # the reported cost is the distance; the fitness adds the weighted turning angle
    assert res.total_cost == pytest.approx(sum(res.route_costs))
    assert trace["best_cost"][-1] == pytest.approx(res.total_cost)
    assert trace["smoothness"][-1] == pytest.approx(_angle(paper_s0, res))
    assert trace["best_fitness"][-1] == pytest.approx(res.total_cost + w * _angle(paper_s0, res))
    fitness = trace["best_fitness"]
    assert all(b <= a + 1e-9 for a, b in zip(fitness, fitness[1:], strict=False))


def test_smoothness_is_reproducible_per_seed(paper_s0):
    kw = {"seed": 3, "generations": 10, "smoothness_weight": 10.0, "bound": None}
    a, b = (solve(paper_s0, solver="ga", **kw) for _ in range(2))
    assert a.solution is not None and a.solution == b.solution


def test_smoothness_weight_lowers_the_turning_angle(paper_s0):
    # paper-s0's sites without the budget, so every chromosome is feasible from the start and
    # 100 generations are 0.4 s a run; means over 3 seeds: about 87 rad at w = 0, 68 at w = 10
    inst = dataclasses.replace(paper_s0, budgets=None)

    def mean_angle(w: float) -> float:
        runs = [
            solve(inst, solver="ga", seed=s, generations=100, smoothness_weight=w, **PLAIN)
            for s in (0, 1, 2)
        ]
        return float(np.mean([_angle(inst, r) for r in runs]))

    assert mean_angle(10.0) < 0.9 * mean_angle(0.0)


@pytest.mark.slow
def test_smoothness_weight_lowers_the_turning_angle_within_the_budget(paper_s0):
    # the paper's instance as it is (budget 500): means over 3 seeds after 300 generations,
    # about 74 rad at w = 0 and 60 at w = 10 (5 s a setting)
    def mean_angle(w: float) -> float:
        runs = [
            solve(paper_s0, solver="ga", seed=s, generations=300, smoothness_weight=w, **PLAIN)
            for s in (0, 1, 2)
        ]
        assert all(r.solution is not None for r in runs)
        return float(np.mean([_angle(paper_s0, r) for r in runs]))

    assert mean_angle(10.0) < 0.9 * mean_angle(0.0)


def test_baseline_results_are_pinned(paper_s0):
    # the figures of both baselines before issue 10 (objectives, robot costs, task types): a
    # default instance must keep them to the last bit
    kw = {"seed": 0, "generations": 100, **PLAIN, "bound": None}
    assert solve(paper_s0, solver="ga", **kw).total_cost == 1731.7603095504242
    smooth = solve(paper_s0, solver="ga", smoothness_weight=10.0, **kw)
    assert smooth.total_cost == 1914.1127943891206
    # the same plan; its fitness holds the split's value, which the linear split sums by
    # prefix sums (2723.6416385738507 before it, 4e-13 away)
    assert smooth.trace["best_fitness"][-1] == pytest.approx(2723.6416385738507, rel=1e-14)
