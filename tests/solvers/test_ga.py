"""The memetic GA: options, reproducibility, stopping rules, trace, quality on a paper instance."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import INSTANCES, stranded, uniform

from mrta_opt import load_instance, solve
from mrta_opt.errors import SolverError
from mrta_opt.result import Status
from mrta_opt.solvers import make
from mrta_opt.solvers.ga import _mutate, _order_crossover


@pytest.mark.parametrize(
    "option, value",
    [
        ("population_size", 1),
        ("elite", 30),
        ("elite", -1),
        ("tournament_size", 0),
        ("mutation_rate", 1.5),
        ("local_search_rate", -0.1),
        ("generations", -1),
        ("stall_generations", 0),
        ("population_size", 2.5),
    ],
)
def test_bad_options_name_the_option(option, value):
    with pytest.raises(SolverError, match=option):
        make("ga", **{option: value})


def test_order_crossover_keeps_a_slice_of_one_parent_and_the_order_of_the_other():
    rng = np.random.default_rng(0)
    p1, p2 = np.arange(1, 11), rng.permutation(np.arange(1, 11))
    for _ in range(50):
        child = _order_crossover(p1, p2, rng)
        assert sorted(child) == list(range(1, 11))

    # exact OX: segment [a, b) from p1, the rest in p2's order starting after b
    class Fixed:
        def choice(self, n, size, replace):
            return np.array([2, 5])

    p1, p2 = np.array([1, 2, 3, 4, 5, 6, 7]), np.array([7, 6, 5, 4, 3, 2, 1])
    child = _order_crossover(p1, p2, Fixed())
    # p2 from position 5 on: 2 1 7 6 5 4 3 -> without 3 4 5: 2 1 7 6 -> positions 5, 6, 0, 1
    assert child.tolist() == [7, 6, 3, 4, 5, 2, 1]


def test_mutation_is_a_permutation():
    rng = np.random.default_rng(1)
    t = np.arange(20)
    for _ in range(50):
        assert sorted(_mutate(t, rng)) == list(range(20))


def test_same_seed_same_solution_and_trace():
    inst = uniform(25, 2, n_robots=3, budgets=350)
    kw = {"generations": 15, "stall_generations": None}
    a = solve(inst, solver="ga", seed=5, **kw)
    b = solve(inst, solver="ga", seed=5, **kw)
    assert a.solution == b.solution and a.trace["best_cost"] == b.trace["best_cost"]


def test_trace_has_best_cost_per_generation_and_never_rises():
    inst = uniform(25, 1, n_robots=3)
    res = solve(inst, solver="ga", seed=0, generations=12, stall_generations=None)
    trace = res.trace["best_cost"]
    assert len(trace) == 13  # the initial population, then each generation
    assert all(b <= a + 1e-9 for a, b in zip(trace, trace[1:], strict=False))
    assert trace[-1] == pytest.approx(res.total_cost)
    assert "generations" in res.message and res.status is Status.FEASIBLE


def test_stops_on_stall():
    res = solve(uniform(10, 0, n_robots=2), solver="ga", generations=None, stall_generations=3)
    assert "stall" in res.message and len(res.trace["best_cost"]) <= 200


def test_stops_on_time_limit():
    inst = load_instance(INSTANCES / "paper-s1.vrp")
    res = solve(inst, solver="ga", time_limit=0.3, generations=None, stall_generations=None)
    assert res.status is Status.TIME_LIMIT and "time limit" in res.message
    assert res.runtime_s < 0.3 * 1.1 + 1.0


def test_progress_reports_best_cost():
    seen = []
    solve(uniform(12, 0, n_robots=2), solver="ga", generations=3, progress=seen.append)
    assert seen and all("best_cost" in s for s in seen)


def test_per_robot_budgets_and_idle_robots():
    inst = uniform(15, 4, n_robots=3, budgets=[400, 250, 300])
    res = solve(inst, solver="ga", generations=10)
    assert res.solution is not None
    assert all(
        L <= b + 1e-9 for L, b in zip(res.metrics.route_lengths, [400, 250, 300], strict=True)
    )
    idle = uniform(3, 0, n_robots=5, allow_idle=True)
    res = solve(idle, solver="ga", generations=5)
    assert res.solution is not None and len(res.solution.routes) == 5


def test_no_feasible_chromosome_is_no_solution():
    res = solve(stranded(), solver="ga", generations=5)
    assert res.status is Status.NO_SOLUTION and "budget" in res.message


def test_close_to_the_optimum_on_a_paper_instance():
    # paper-s2: best known 702.285 (PyVRP, best of two 4 s runs); the GA is within 3% in 2 s
    inst = load_instance(INSTANCES / "paper-s2.vrp")
    res = solve(inst, solver="ga", seed=0, time_limit=2.0)
    assert res.total_cost <= 702.2855 * 1.03


def test_finds_the_optimum_where_budgets_bind_hard():
    # budget 243 forces a route structure far from the unbudgeted one (optimum 422.3 without a
    # budget, 723.936 with it, proven by milp); only the insertion construction starts feasibly
    inst = uniform(12, 2, n_robots=3, budgets=243)
    res = solve(inst, solver="ga", seed=0, generations=30)
    assert res.total_cost == pytest.approx(723.9363141070139, rel=1e-6)


def test_default_instance_results_are_pinned():
    # the figures of ga before task types, robot costs and the makespan came in (issue 10): a
    # default instance must keep them to the last bit
    inst = uniform(80, 1, n_robots=5, budgets=400)
    res = solve(inst, solver="ga", seed=0, generations=6, stall_generations=None, bound=None)
    assert res.total_cost == 981.0062357166445
    assert res.trace["best_cost"][:3] == [985.6268822247094, 985.6268822247094, 981.0062357166445]


def test_budgets_no_construction_meets_start_from_the_clustered_plan():
    # case 101 of `crosscheck_exact.py --features`: 9 sites x 4 robots of their own speeds,
    # asymmetric costs, service times, a budget 1-1.3 times the farthest round trip; none of
    # the 300 constructions splits into routes within it, the clustered start does
    from helpers import benchmark_script

    from mrta_opt.search.subsets import solve_subsets

    inst, _ = benchmark_script("crosscheck_exact").draw(101, 6, 16, True)
    optimum, _ = solve_subsets(inst)
    for seed in (0, 2):
        res = make("ga").solve(inst, seed=seed, time_limit=5)
        assert res.status is Status.FEASIBLE, res.message
        assert "population from the clustered start" in res.message
        assert res.objective_value >= optimum * (1 - 1e-9)  # validated, no better than optimal
