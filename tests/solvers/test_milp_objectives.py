"""milp and the objective model (issue 10): capabilities, formulation choice, warm starts that
honour the instance, makespan bounds and the tie-break by the total."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from models.plan_brute_force import brute_force_plan, plan_instance

from mrta_opt.errors import SolverError
from mrta_opt.instance import Instance
from mrta_opt.models import ThreeIndex, TwoIndex
from mrta_opt.result import Result, Status
from mrta_opt.search.subsets import solve_subsets
from mrta_opt.solution import Solution
from mrta_opt.solvers import BaseSolver, make, register, unregister


def euclid(points, **kw) -> Instance:
    xy = np.asarray(points, dtype=float)
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=xy, **kw)


def test_declares_every_capability():
    assert make("milp").capabilities == {"sum", "makespan", "robot-costs", "task-types"}


def _square(**kw) -> Instance:
    return euclid([[0, 0], [1, 0], [0, 1], [1, 1], [2, 2]], n_robots=2, **kw)


@pytest.mark.parametrize(
    "kw, what",
    [
        ({"objective": "makespan"}, "the makespan objective"),
        ({"robot_speeds": [1.0, 2.0]}, "robot-specific costs"),
        (
            {
                "site_types": [frozenset(), {"A"}, {"B"}, {"A"}, {"B"}],
                "robot_sensors": [{"A"}, {"A", "B"}],
            },
            "task types",
        ),
    ],
)
def test_build_picks_three_index_and_refuses_two_index(kw, what):
    inst = _square(**kw)
    assert isinstance(make("milp").build(inst), ThreeIndex)
    with pytest.raises(SolverError, match=f"^formulation: two_index .*{what}"):
        make("milp", formulation="two_index").build(inst)
    with pytest.raises(SolverError, match="two_index models min-sum"):
        make("milp", dp_sites=0, formulation="two_index").solve(inst)


def test_homogeneous_min_sum_keeps_two_index():
    assert isinstance(make("milp").build(_square()), TwoIndex)


def test_one_robot_makespan_is_solved_as_its_min_sum_copy():
    # one robot: the makespan is the total cost, so the two-index model applies and proves it
    # (the three-index MTZ model left a 34-site tour 0.45% open after 20 s)
    rng = np.random.default_rng(504)
    inst = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (24, 2))], objective="makespan")
    assert isinstance(make("milp").build(inst), TwoIndex)
    res = make("milp", dp_sites=0, warm_start=None).solve(inst, time_limit=60)
    assert res.status is Status.OPTIMAL, res.message
    assert "one robot" in res.message
    as_sum = make("milp", dp_sites=0).solve(inst.with_objective("sum"), time_limit=60)
    assert as_sum.status is Status.OPTIMAL
    assert res.objective_value == pytest.approx(as_sum.total_cost, rel=1e-9)
    assert res.lower_bound == pytest.approx(res.objective_value, rel=1e-9)
    # and the subset DP, on a copy small enough for it, agrees with the model
    small = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (12, 2))], objective="makespan")
    by_dp = make("milp").solve(small, time_limit=60)
    by_mip = make("milp", dp_sites=0).solve(small, time_limit=60)
    assert by_dp.status is by_mip.status is Status.OPTIMAL
    assert by_dp.objective_value == pytest.approx(by_mip.objective_value, rel=1e-9)
    # the three-index makespan model, asked for by name, is what solves it then
    named = make("milp", dp_sites=0, formulation="three_index").solve(small, time_limit=60)
    assert "one robot" not in named.message and named.status is Status.OPTIMAL
    assert named.objective_value == pytest.approx(by_mip.objective_value, rel=1e-9)
    assert isinstance(make("milp", formulation="three_index").build(small), ThreeIndex)


@dataclass
class _SumOnly(BaseSolver):
    """A heuristic that honours min-sum on identical robots only."""

    calls = 0

    def _solve(self, instance, ctx):
        type(self).calls += 1
        routes = [list(instance.sites)] + [[] for _ in range(instance.n_robots - 1)]
        return Result(Solution.from_indices(instance, routes), Status.FEASIBLE)


@pytest.fixture
def sum_only():
    register("test-sum-only", _SumOnly)
    _SumOnly.calls = 0
    yield "test-sum-only"
    unregister("test-sum-only")


def test_no_warm_start_from_a_solver_that_cannot_honour_the_instance(sum_only):
    inst = _square(objective="makespan", allow_idle=True)
    res = make("milp", dp_sites=0, warm_start=sum_only).solve(inst)
    assert _SumOnly.calls == 0 and res.status is Status.OPTIMAL
    assert "no warm start: test-sum-only does not support makespan" in res.message
    # on the min-sum instance it is used
    res = make("milp", dp_sites=0, warm_start=sum_only).solve(inst.with_objective("sum"))
    assert _SumOnly.calls == 1 and res.status is Status.OPTIMAL


def test_auto_warm_start_is_a_heuristic_that_supports_the_instance():
    from mrta_opt.solvers import get
    from mrta_opt.solvers.base import capabilities_of
    from mrta_opt.solvers.milp import _warm_start_name

    for inst in (_square(), _square(objective="makespan"), _square(robot_speeds=[1.0, 2.0])):
        name = _warm_start_name("auto", inst)
        assert name is None or inst.requirements <= capabilities_of(get(name))


@pytest.mark.parametrize("backend", ["scip", "cbc", "highs"])
def test_makespan_with_warm_start_equals_brute_force(backend):
    for seed in (3, 10, 17):
        inst = plan_instance(seed, "makespan", "robot-costs", True, max_sites=7)
        (value, total), routes = brute_force_plan(inst)
        res = make("milp", dp_sites=0, backend=backend).solve(inst, seed=0, time_limit=60)
        if routes is None:
            assert res.status is Status.INFEASIBLE
            continue
        assert res.status is Status.OPTIMAL, res.message
        assert res.objective_value == pytest.approx(value, rel=1e-7)
        assert res.total_cost == pytest.approx(total, rel=1e-7)
        # the bound bounds the makespan (not the sum), and the gap is about it
        assert res.lower_bound <= res.objective_value * (1 + 1e-9) and res.gap < 1e-6


def test_time_limited_makespan_reports_a_makespan_bound():
    from mrta_opt.bounds import makespan_bound

    rng = np.random.default_rng(2)
    inst = euclid(np.r_[[[50, 50]], rng.uniform(0, 100, (30, 2))], n_robots=3, objective="makespan")
    res = make("milp", dp_sites=0).solve(inst, time_limit=6)
    assert res.solution is not None and res.lower_bound is not None
    assert res.status in (Status.OPTIMAL, Status.TIME_LIMIT)
    # milp computes the same bound on a clock of 0.3 s: at least what a fifteenth of that
    # proves (150.27 here; 1 s proves 152.43, which milp's bound fell short of on a machine
    # running three jobs on its two cores)
    assert makespan_bound(inst, time_limit=0.02) <= res.lower_bound * (1 + 1e-6) + 1e-6
    assert res.lower_bound <= res.objective_value + 1e-6
    assert res.objective_value == pytest.approx(max(res.route_costs))
    assert res.runtime_s <= 6 * 1.1 + 2
    if res.status is Status.TIME_LIMIT:
        assert "makespan not proven" in res.message


def test_a_bound_that_proves_the_warm_start_skips_the_mip():
    # one far site: the farthest round trip is the optimal makespan
    inst = euclid([[0, 0], [100, 0], [1, 1], [1, -1], [-1, 1]], n_robots=2, objective="makespan")
    res = make("milp", dp_sites=0).solve(inst, time_limit=30)
    assert res.status is Status.OPTIMAL
    assert res.objective_value == pytest.approx(200.0)
    assert "bound proves the warm start optimal" in res.message
    # and the tie-break still puts the near sites on the other robot... or on the far one,
    # whichever is cheaper in total
    assert res.total_cost == pytest.approx(brute_force_plan(inst)[0][1])


@pytest.mark.parametrize("seed", [0, 3])
def test_makespan_tie_break_on_robots_alike_is_the_capped_min_sum(seed):
    # 16 sites, one far site (150 away: its round trip, 300, is the optimal makespan): the
    # bound proves the makespan, and the tie-break is the min-sum within it, which the
    # two-index model proves (the three-index tie-break did not at 12 sites in 60 s)
    rng = np.random.default_rng(seed)
    xy = np.round(rng.uniform(0, 100, size=(17, 2)), 1)
    xy[0], xy[1] = (50, 50), (200, 50)
    cost = np.floor(np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1)) + 0.5)
    inst = Instance(cost=cost, coords=xy, n_robots=3, objective="makespan", name="far")
    value, routes = solve_subsets(inst)  # the DP: least total among plans of least makespan
    events: list[dict] = []
    res = make("milp", dp_sites=0).solve(inst, seed=0, time_limit=60, progress=events.append)
    assert res.status is Status.OPTIMAL, res.message
    assert res.objective_value == pytest.approx(value) == pytest.approx(300.0)
    # the progress is of makespans only: the tie-break's totals (about 700) are not reported
    reported = [e["best_cost"] for e in events if e.get("best_cost") is not None]
    assert reported and max(reported) < 0.6 * res.total_cost
    assert res.total_cost == pytest.approx(sum(inst.route_costs(routes)))
    assert "proven least among plans of that makespan (min-sum within the makespan)" in res.message
    # with service times a budget is no cap on the cost: the three-index tie-break, as before
    timed = inst.replace(service_times=np.r_[0.0, np.full(16, 1.0)])
    res = make("milp", dp_sites=0).solve(timed, seed=0, time_limit=2)
    assert "min-sum within the makespan" not in res.message


def test_a_held_karp_bound_that_proves_the_warm_start_skips_the_mip():
    # case 179 of `crosscheck_exact.py --features`: 16 sites x 4 robots, budgets per robot
    # (three-index), idle robots; Held-Karp's bound is within 1e-9 of the warm start, which
    # proves it, and the MIP, whose own bound lagged, ran its whole time limit before
    from helpers import benchmark_script

    inst, _ = benchmark_script("crosscheck_exact").draw(179, 6, 16, True)
    optimum, _ = solve_subsets(inst)
    res = make("milp", dp_sites=0).solve(inst, seed=0, time_limit=30)
    assert res.status is Status.OPTIMAL
    assert "the Held-Karp bound proves the warm start optimal" in res.message
    assert res.objective_value == pytest.approx(optimum, rel=1e-6)
