"""cluster-ls: valid, seeded, never below the optimum, never above the paper's method, options."""

from __future__ import annotations

import math
import time

import pytest
from bruteforce import brute_force, random_instance
from helpers import INSTANCES, euclidean, paper_files, stranded, uniform

from mrta_opt import load_instance, solve, solvers
from mrta_opt.errors import SolverError
from mrta_opt.io.optima import proven_optima
from mrta_opt.result import Status


@pytest.mark.parametrize("path", paper_files()[:5], ids=lambda p: p.stem)
def test_valid_and_crossing_free_on_paper_instances(path):
    inst = load_instance(path)
    seed = int(path.stem.split("-s")[1])
    res = solve(inst, solver="cluster-ls", seed=seed, iterations=100)
    assert res.status is Status.FEASIBLE and all(res.solution.routes)
    assert max(res.metrics.route_lengths) <= 500 + 1e-6
    assert res.metrics.crossings == 0 and "crossing" not in res.message
    base = solve(inst, solver="cluster-2opt", seed=seed)
    assert res.total_cost <= base.total_cost + 1e-9  # starts from the paper's solution
    best = res.trace["best_cost"]
    assert all(b <= a + 1e-9 for a, b in zip(best, best[1:], strict=False))
    assert best[-1] == pytest.approx(res.total_cost)


def test_same_seed_same_solution():
    inst = uniform(60, 3, n_robots=4, budgets=500)
    a = solve(inst, solver="cluster-ls", seed=5, iterations=150)
    b = solve(inst, solver="cluster-ls", seed=5, iterations=150)
    assert a.solution == b.solution and a.trace["best_cost"] == b.trace["best_cost"]


def test_default_stops_by_itself_quickly():
    inst = uniform(49, 0, n_robots=4, budgets=500)
    solve(inst, solver="cluster-ls", seed=0, iterations=5)  # compiled kernels loaded
    t = time.perf_counter()
    res = solve(inst, solver="cluster-ls", seed=0, bound=None)
    assert res.status is Status.FEASIBLE
    assert time.perf_counter() - t < 2.0  # about 50 ms alone; slack for a busy machine


def test_time_limit_is_honoured():
    inst = uniform(300, 1, n_robots=5)
    solve(inst, solver="cluster-ls", seed=0, iterations=5)
    res = solve(inst, solver="cluster-ls", seed=0, time_limit=0.5)
    assert res.status is Status.TIME_LIMIT and res.runtime_s < 0.5 + 0.5


@pytest.mark.parametrize("seed", [0, 1, 3, 4, 5, 6, 7, 9, 10, 12])
def test_never_below_the_brute_force_optimum(seed):
    inst = random_instance(seed)
    if not inst.allow_idle and inst.n_robots > inst.n_sites:
        pytest.skip("infeasible by robot count")
    best, _ = brute_force(inst)
    res = solve(inst, solver="cluster-ls", seed=seed, iterations=60)
    if res.solution is None:
        assert res.status in (Status.NO_SOLUTION, Status.INFEASIBLE)
        return
    assert math.isfinite(best)
    assert res.total_cost >= best - 1e-6 * max(1.0, best)
    assert res.total_cost <= best * 1.05 + 1e-9  # tiny instances: at or near the optimum


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("iterations", 0),
        ("stall", -1),
        ("neighbours", 0),
        ("remove", 1.5),
        ("temperature", -1),
        ("restart", True),
        ("uncross", "yes"),
        ("big_cluster", 0),
        ("lk_share", 1.0),
        ("lk_share", -0.1),
        ("lk_kicks", -1),
    ],
)
def test_bad_options_name_the_option(option, value):
    with pytest.raises(SolverError, match=option):
        solvers.make("cluster-ls", **{option: value})


def test_lk_share_by_default_more_where_no_budget_binds_the_sum():
    from mrta_opt.solvers.cluster_ls import LK_SHARE, LK_SHARE_FREE

    solver = solvers.make("cluster-ls")
    assert solver.share_of_lk(uniform(20, 1, n_robots=3)) == LK_SHARE_FREE
    assert solver.share_of_lk(uniform(20, 1, n_robots=3, budgets=400)) == LK_SHARE
    assert solver.share_of_lk(uniform(20, 1, n_robots=3, budgets=[400, math.inf, 400])) == LK_SHARE
    assert solver.share_of_lk(uniform(20, 1, n_robots=3, objective="makespan")) == LK_SHARE
    assert solvers.make("cluster-ls", lk_share=0.3).share_of_lk(uniform(20, 1)) == 0.3
    with pytest.raises(SolverError, match=r"lk_share: must be a finite number in \[0, 1\) or None"):
        solvers.make("cluster-ls", lk_share=1.5)
    assert LK_SHARE < LK_SHARE_FREE < 1


def test_uncross_can_be_switched_off_and_is_listed():
    assert "cluster-ls" in solvers.available()
    inst = uniform(40, 2, n_robots=3, budgets=400)
    res = solve(inst, solver="cluster-ls", seed=2, iterations=20, uncross=False)
    assert res.status is Status.FEASIBLE


def test_message_says_when_a_budget_keeps_crossings():
    # the only feasible solution crosses: robot 0 straight up to (0,10) and back, robot 1 across
    # its path; every exchange lengthens a route past its budget (tests/search/test_uncross.py)
    inst = euclidean([[0, 0], [0, 10], [-1, 5], [1, 5]], n_robots=2)
    inst = inst.with_fleet(budget=[20 + 1e-6, inst.route_length([2, 3]) + 1e-6])
    res = solve(inst, solver="cluster-ls", seed=0)
    assert res.status is Status.FEASIBLE and res.metrics.crossings == 2
    assert "2 crossing(s) left" in res.message and "budget" in res.message


def test_stuck_paper_repair_falls_back_to_other_starts():
    inst = uniform(49, 0, n_robots=4, budgets=300)
    assert solve(inst, solver="cluster-2opt", seed=0).status is Status.NO_SOLUTION
    res = solve(inst, solver="cluster-ls", seed=0, iterations=50)
    assert res.status is Status.FEASIBLE and max(res.metrics.route_lengths) <= 300 + 1e-6
    assert "start: the paper's clustering failed" in res.message


def test_no_start_is_no_solution_with_a_reason():
    res = solve(stranded(), solver="cluster-ls", seed=0)
    assert res.status is Status.NO_SOLUTION and "budget" in res.message


#: The default solve of paper-sS with seed S before issue 10 (objective model, robot costs,
#: task types): min-sum on identical robots must give these same plans.
PAPER_COSTS = {
    "cluster-2opt": [
        995.1783249687164, 990.0068322204402, 1057.051798825871, 1009.7088398332985,
        1047.3093625117012, 1053.4908790877203, 1068.150153089916, 1064.655869587751,
        998.3679949557882, 941.5459509104196,
    ],
}  # fmt: skip


@pytest.mark.parametrize("solver", sorted(PAPER_COSTS))
def test_min_sum_results_unchanged_on_the_paper_instances(solver):
    for path in paper_files():
        seed = int(path.stem.split("-s")[1])
        res = solve(load_instance(path), solver=solver, seed=seed, bound=None)
        assert res.total_cost == pytest.approx(PAPER_COSTS[solver][seed], rel=1e-12), path.stem


def test_default_solve_is_optimal_on_the_paper_instances():
    # since a ruin may empty a route (paper-s5 was 852.08 before, 0.88% over its optimum)
    best = proven_optima(INSTANCES / "optima.csv")  # six decimals
    for path in paper_files():
        seed = int(path.stem.split("-s")[1])
        res = solve(load_instance(path), solver="cluster-ls", seed=seed, bound=None)
        assert res.total_cost == pytest.approx(best[path.stem], abs=2e-6), path.stem
