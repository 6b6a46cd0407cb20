"""cluster-2opt (the paper's method) and greedy: validity, reproducibility, budgets, traces;
greedy's rules for makespan, robot-specific costs and task types."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import INSTANCES, euclidean, paper_files, stranded, uniform

from mrta_opt import load_instance, solve
from mrta_opt.instance import Instance
from mrta_opt.io.results import JSON_KEYS, to_record
from mrta_opt.result import Status
from mrta_opt.search import two_opt
from mrta_opt.search.construct import greedy_plan, greedy_routes, repair_budgets
from mrta_opt.solvers.cluster_2opt import ClusterTwoOpt
from mrta_opt.solvers.greedy import Greedy

HEURISTICS = ["cluster-2opt", "greedy"]


@pytest.mark.parametrize("solver", HEURISTICS)
@pytest.mark.parametrize("seed", range(5))
def test_valid_on_paper_scenario(solver, seed):
    inst = uniform(49, seed, n_robots=4, budgets=500)
    res = solve(inst, solver=solver, seed=seed)
    assert res.status is Status.FEASIBLE
    routes = res.solution.node_id_routes(inst)
    served = sorted(v for r in routes for v in r)
    assert served == list(range(2, 51))  # every site exactly once, ids as in the file
    assert all(routes)  # every robot used
    assert res.total_cost == pytest.approx(sum(inst.route_cost([v - 1 for v in r]) for r in routes))
    assert max(res.metrics.route_lengths) <= 500 + 1e-9


@pytest.mark.parametrize("solver", HEURISTICS)
@pytest.mark.parametrize("path", paper_files(), ids=lambda p: p.stem)
def test_bundled_paper_instances_solve_and_costs_recompute(solver, path):
    inst = load_instance(path)
    res = solve(inst, solver=solver, seed=0)
    assert res.status is Status.FEASIBLE and all(res.solution.routes)
    recomputed = [inst.route_cost(r) for r in res.solution.index_routes(inst)]
    assert list(res.route_costs) == pytest.approx(recomputed, rel=1e-12)
    assert res.total_cost == pytest.approx(sum(recomputed), rel=1e-12)
    record = to_record(inst, res)
    assert tuple(record) == JSON_KEYS and record["total_cost"] == res.total_cost


@pytest.mark.parametrize("solver", HEURISTICS)
def test_same_seed_same_solution(solver):
    inst = uniform(30, 3, n_robots=3)
    a, b = solve(inst, solver=solver, seed=7), solve(inst, solver=solver, seed=7)
    assert a.solution == b.solution


def test_kmeans_settings_and_trace_are_the_papers():
    solver = ClusterTwoOpt()
    assert (solver.max_iter, solver.tol, solver.init) == (100, 1e-4, "random")
    res = solve(uniform(49, 1, n_robots=4, budgets=500), solver="cluster-2opt", seed=1)
    inertia = res.trace["kmeans_inertia"]
    assert len(inertia) >= 1 and all(
        b <= a + 1e-9 for a, b in zip(inertia, inertia[1:], strict=False)
    )
    for k in range(4):  # 2-opt costs per robot fall with every move, to the final route cost
        series = res.trace[f"two_opt_cost_{k}"]
        assert all(b < a for a, b in zip(series, series[1:], strict=False))
    finals = sorted(res.trace[f"two_opt_cost_{k}"][-1] for k in range(4))
    assert finals == pytest.approx(sorted(res.route_costs))


def test_kmeans_runs_on_one_thread_and_gives_the_pools_back(monkeypatch):
    """K-means fits with every thread pool (OpenMP, BLAS) at one thread, the pools found once
    and not at every call, and the pools' sizes come back after the fit."""
    import threadpoolctl
    from sklearn.cluster import KMeans as SkKMeans

    from mrta_opt.search import clustering

    seen, real = [], SkKMeans.fit_predict

    def spy(self, X, *args, **kwargs):
        seen.append([p["num_threads"] for p in threadpoolctl.threadpool_info()])
        return real(self, X, *args, **kwargs)

    monkeypatch.setattr(SkKMeans, "fit_predict", spy)
    before = [p["num_threads"] for p in threadpoolctl.threadpool_info()]
    points = np.random.default_rng(0).uniform(0, 100, size=(60, 2))
    a = clustering.KMeans().cluster_points(points, 4, seed=0)[0]
    pools = clustering._pools
    b = clustering.KMeans().cluster_points(points, 4, seed=0)[0]
    assert pools is not None and clustering._pools is pools  # found once
    assert np.array_equal(a, b)
    assert len(seen) == 2 and all(n == 1 for call in seen for n in call)
    assert [p["num_threads"] for p in threadpoolctl.threadpool_info()] == before


def test_two_opt_reaches_known_optimum_on_a_convex_polygon():
    # sites on a circle: the optimal tour is the polygon; start from a scrambled order
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    inst = euclidean(np.c_[np.cos(ang), np.sin(ang)])
    rng = np.random.default_rng(0)
    tour = np.r_[0, rng.permutation(np.arange(1, 12)), 0]
    best = two_opt(tour, inst.cost)
    assert inst.route_cost(best[1:-1]) == pytest.approx(12 * 2 * np.sin(np.pi / 12))


def test_two_opt_is_exact_on_asymmetric_costs():
    rng = np.random.default_rng(1)
    cost = rng.uniform(1, 10, (9, 9))
    tour = np.r_[0, np.arange(1, 9), 0]
    calls = []
    out = two_opt(tour, cost, on_improve=calls.append)
    true = float(cost[out[:-1], out[1:]].sum())
    assert calls and calls[-1] == pytest.approx(true)  # the tracked cost is the true cost
    assert true <= float(cost[tour[:-1], tour[1:]].sum())


def test_budget_repair_moves_sites_to_a_robot_with_room():
    # robot 0: depot, (1,0), (2,0), (0,1): 1 + 1 + sqrt(5) + 1 = 5.24 > 4.5; robot 1: (0,2): 4.
    # Moving (0,1) to robot 1 makes both routes 4.
    inst = euclidean([[0, 0], [1, 0], [2, 0], [0, 1], [0, 2]], n_robots=2, budgets=4.5)
    routes, message = repair_budgets(inst, [[1, 2, 3], [4]])
    assert message == "budget repair moved 1 site(s) between clusters"
    assert sorted(routes[0]) == [1, 2] and sorted(routes[1]) == [3, 4]
    assert [inst.route_length(r) for r in routes] == pytest.approx([4, 4])


def test_budget_repair_says_why_when_stuck():
    inst = euclidean([[0, 0], [2.9, 0], [-2.9, 0]], n_robots=1, budgets=6)
    routes, message = repair_budgets(inst, [[1, 2]])
    assert routes is None and "budget" in message and "robot 0" in message


@pytest.mark.parametrize("seed", range(5))
def test_tight_budgets_are_met_or_refused(seed):
    inst = uniform(49, seed, n_robots=4, budgets=300)
    res = solve(inst, solver="cluster-2opt", seed=seed)
    assert res.status in (Status.FEASIBLE, Status.NO_SOLUTION, Status.INFEASIBLE)
    if res.solution is not None:
        assert max(res.metrics.route_lengths) <= 300 + 1e-9
    else:
        assert res.message


def test_budget_no_route_can_meet_is_proven_infeasible():
    inst = uniform(10, 0, n_robots=2, budgets=50)  # a site at distance > 25 cannot be reached
    for solver in HEURISTICS:
        res = solve(inst, solver=solver)
        assert res.status is Status.INFEASIBLE and res.solution is None
        assert "budget" in res.message


def test_greedy_reports_no_solution_when_budget_strands_sites():
    res = solve(stranded(), solver="greedy")
    assert res.status is Status.NO_SOLUTION and "unserved" in res.message


ALL_HEURISTICS = ["cluster-2opt", "greedy", "cluster-ls", "ga", "sweep"]


def near_sites(n: int, service: float, budget: float, robots: int = 2) -> Instance:
    """``n`` sites on a circle of radius 5 around the depot, each with ``service`` time."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.vstack([[0.0, 0.0], np.c_[5 * np.cos(a), 5 * np.sin(a)]])
    cost = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    service = np.r_[0.0, np.full(n, service)]
    return Instance(cost=cost, n_robots=robots, budgets=budget, service_times=service)


@pytest.mark.parametrize("solver", [*ALL_HEURISTICS, "milp"])
def test_service_times_beyond_the_budgets_infeasible_before_any_search(solver):
    # every site alone fits (10 + 50 <= 200), but the ten services need 500 > 2 x 200
    inst = near_sites(10, service=50.0, budget=200.0)
    res = solve(inst, solver=solver, time_limit=5)
    assert res.status is Status.INFEASIBLE and res.solution is None, (res.status, res.message)
    assert "add up to 400" in res.message and "500 of service time" in res.message
    assert res.trace == {}  # no search ran
    # with budgets that cover the service and the travel it is solved
    assert solve(inst.with_fleet(budget=300.0), solver=solver, time_limit=5).solution


@pytest.mark.parametrize("solver", ALL_HEURISTICS)
def test_budgets_below_the_tour_bound_proven_infeasible_after_the_search(solver):
    from mrta_opt.bounds import held_karp_bound

    free = uniform(30, 3, n_robots=2)
    bound = held_karp_bound(free)
    inst = free.with_fleet(budget=0.49 * bound)  # both budgets: 0.98 of the bound
    assert inst.unreachable_sites().size == 0  # no site alone is out of reach
    res = solve(inst, solver=solver, seed=0, time_limit=5)
    assert res.status is Status.INFEASIBLE and res.solution is None, (res.status, res.message)
    assert "any plan needs" in res.message, res.message
    # the exact answer agrees, and the budget is not absurd: the optimum without it is close
    assert solve(inst, solver="milp", time_limit=30).status is Status.INFEASIBLE
    best = solve(free, solver="milp", time_limit=30)
    assert best.status is Status.OPTIMAL and best.total_cost < 1.05 * bound  # 546.04 over 528.82


@pytest.mark.parametrize("solver", ALL_HEURISTICS)
def test_budgets_below_the_lp_bound_proven_infeasible_after_the_search(solver):
    # paper-s0 with 2 robots of 300: every site alone fits (the farthest trip is 279.7), the
    # Held-Karp bound 592.86 fits in 600, but the LP with its budget cuts needs 601.32
    from mrta_opt.bounds import held_karp_bound

    inst = load_instance(INSTANCES / "paper-s0.vrp", robots=2, budget=300)
    assert held_karp_bound(inst) <= 600
    res = solve(inst, solver=solver, seed=0, time_limit=5)
    assert res.status is Status.INFEASIBLE and res.solution is None, (res.status, res.message)
    assert "add up to 600, less than the 601.318" in res.message, res.message


def test_idle_robots_only_when_allowed():
    inst = uniform(3, 0, n_robots=5)
    assert solve(inst, solver="greedy").status is Status.INFEASIBLE
    res = solve(inst.with_fleet(allow_idle=True), solver="cluster-2opt")
    assert res.solution.robots_used == 3 and len(res.solution.routes) == 5


def test_explicit_matrix_without_coordinates():
    rng = np.random.default_rng(2)
    pts = rng.uniform(0, 10, (12, 2))
    cost = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    inst = Instance(cost=cost, n_robots=3)
    for solver in HEURISTICS:
        res = solve(inst, solver=solver)
        assert res.status is Status.FEASIBLE and res.metrics.crossings is None


def test_per_robot_budgets_respected():
    inst = uniform(20, 4, n_robots=3, budgets=[400, 250, 300])
    for solver in HEURISTICS:
        res = solve(inst, solver=solver)
        if res.solution is not None:
            assert all(
                L <= b + 1e-9
                for L, b in zip(res.metrics.route_lengths, [400, 250, 300], strict=True)
            )


def test_clustering_in_threads_keeps_stdout_and_each_trace():
    """K-means traces are read from scikit-learn's verbose log per thread: concurrent solves
    (a threaded sweep) neither print it, nor mix their traces, nor leave sys.stdout swapped."""
    import sys
    import threading

    from mrta_opt import load_instance
    from mrta_opt.solvers import make

    insts = [load_instance(INSTANCES / f"paper-s{s}.vrp") for s in range(4)]
    alone = [make("cluster-2opt").solve(i, seed=1).trace["kmeans_inertia"] for i in insts]
    before, got = sys.stdout, {}

    def go(k):
        got[k] = make("cluster-2opt").solve(insts[k], seed=1).trace["kmeans_inertia"]

    threads = [threading.Thread(target=go, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sys.stdout is before
    assert [got[k] for k in range(4)] == alone


# -- greedy: objectives, robot-specific costs, task types ----------------------------------------
def test_greedy_declares_every_objective_and_feature():
    assert Greedy.capabilities == {"sum", "makespan", "robot-costs", "task-types"}


def test_greedy_min_sum_results_are_the_papers_figures():
    """The turn-taking rule on identical robots is unchanged by the new features."""
    for s, total, head in [
        (0, 1589.8781164192774, [3, 36, 22, 2, 9, 28]),
        (1, 1207.9274096468773, [29, 21, 39, 42, 12, 34]),
    ]:
        inst = load_instance(INSTANCES / f"paper-s{s}.vrp")
        res = solve(inst, solver="greedy", bound=None)
        assert res.total_cost == total
        assert res.solution.node_id_routes(inst)[0][:6] == head


def test_greedy_robot_takes_only_sites_its_sensors_allow():
    # robot 0 (sensor A) stands nearest to site 1, which needs B: it must take site 2 (A)
    inst = euclidean(
        [[0, 0], [1, 0], [3, 0], [-2, 0]],
        n_robots=2,
        site_types=[frozenset(), {"B"}, {"A"}, {"A", "B"}],
        robot_sensors=[{"A"}, {"A", "B"}],
    )
    assert greedy_routes(inst) == [[2], [1, 3]]
    res = solve(inst, solver="greedy")
    assert res.status is Status.FEASIBLE and res.solution.routes == ((2,), (1, 3))
    # without types the nearest-site rule would give robot 0 site 1
    assert greedy_routes(inst.replace(site_types=None, robot_sensors=None))[0][0] == 1


def test_greedy_nearest_is_in_each_robots_own_costs():
    # robot 1 finds site 2 nearer than site 1 in its own matrix (robot 0 takes site 1 first)
    cost = np.array([[0, 1, 2, 3], [1, 0, 1, 2], [2, 1, 0, 1], [3, 2, 1, 0]], dtype=float)
    own = cost.copy()
    own[0, 3] = own[3, 0] = 0.5  # robot 1: site 3 is next door
    inst = Instance(cost=cost, n_robots=2, robot_costs=[cost, own])
    assert inst.robot_specific
    assert greedy_routes(inst) == [[1, 2], [3]]
    res = solve(inst, solver="greedy")
    assert res.route_costs == pytest.approx([4.0, 1.0])  # 0-1-2-0 in cost, 0-3-0 in own


def test_greedy_budgets_are_in_each_robots_own_lengths():
    # robot 1 travels at half speed: a site 3 away costs it a round trip of 12 > budget 10
    inst = euclidean([[0, 0], [3, 0], [-1, 0]], n_robots=2, budgets=10, robot_speeds=[1.0, 0.5])
    assert greedy_routes(inst) == [[2, 1], []]
    assert solve(inst, solver="greedy").status is Status.NO_SOLUTION
    assert solve(inst.with_fleet(allow_idle=True), solver="greedy").route_costs == (
        pytest.approx((8.0, 0.0))
    )


def test_greedy_makespan_gives_the_next_site_to_the_shortest_route():
    # sites 1..4 east of the depot in a row; the turn-taking rule alternates robots
    inst = euclidean([[0, 0], [1, 0], [2, 0], [3, 0], [4, 0]], n_robots=2)
    assert greedy_routes(inst) == [[1, 3], [2, 4]]
    # makespan, every robot used: one site each first, then the route that stays shortest
    # takes the next one (here ties, to the lower robot)
    span = inst.with_objective("makespan")
    assert greedy_routes(span) == [[1, 3, 4], [2]]
    res = solve(span, solver="greedy")
    assert res.objective_value == pytest.approx(8.0) and res.metrics.objective == "makespan"
    # idle allowed: robot 0 goes out once (makespan 8, the least, at the least total 8)
    idle = span.with_fleet(allow_idle=True)
    assert greedy_routes(idle) == [[1, 2, 3, 4], []]


def test_greedy_makespan_leaves_the_far_cluster_to_several_robots():
    # a tight cluster far from the depot: every robot gets a site, the longest route is short
    rng = np.random.default_rng(0)
    pts = np.vstack([[0, 0], 50 + rng.uniform(0, 5, (8, 2))])
    inst = euclidean(pts, n_robots=3, objective="makespan")
    res = solve(inst, solver="greedy")
    assert res.status is Status.FEASIBLE and all(res.solution.routes)


def test_greedy_makespan_balances_a_uniform_instance():
    inst = uniform(40, 2, n_robots=4)
    turns = solve(inst, solver="greedy")
    span = solve(inst.with_objective("makespan"), solver="greedy")
    assert span.status is Status.FEASIBLE and all(span.solution.routes)
    assert span.objective_value < turns.metrics.makespan


def test_greedy_plan_is_none_when_the_routes_are_no_plan():
    inst = euclidean([[0, 0], [10, 0], [-10, 0], [0, 10]], n_robots=2, budgets=21)
    assert greedy_plan(inst) is None  # a site stranded by the budget
    assert greedy_plan(uniform(3, 0, n_robots=5)) is None  # idle robots not allowed
    assert greedy_plan(uniform(3, 0, n_robots=5, allow_idle=True)) is not None
