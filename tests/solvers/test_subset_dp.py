"""The exact subset DP: its limits, and every objective and fleet against brute force (the
min-sum property test on identical robots is in tests/test_properties.py)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from helpers import uniform
from models.plan_brute_force import FLEETS, OBJECTIVES, brute_force_plan, plan_instance

from mrta_opt.errors import SolverError
from mrta_opt.instance import Instance
from mrta_opt.result import Status
from mrta_opt.search.subsets import (
    DP_MAX_SITES,
    _assign,
    _assign_max,
    estimated_seconds,
    estimated_seconds_for,
    solve_subsets,
)
from mrta_opt.solution import Solution, validate
from mrta_opt.solvers import make


def test_more_sites_than_it_takes_is_a_clear_error():
    with pytest.raises(SolverError, match=f"more than the {DP_MAX_SITES}"):
        make("subset-dp").solve(uniform(DP_MAX_SITES + 1, 0, n_robots=2))


def test_a_limit_it_cannot_meet_is_said_up_front():
    inst = uniform(18, 0, n_robots=8)
    assert estimated_seconds(18, 8) > 0.5
    res = make("subset-dp").solve(inst, time_limit=0.5)
    assert res.status is Status.TIME_LIMIT and res.solution is None
    assert "not started" in res.message and res.runtime_s < 0.5


def test_robots_beyond_the_sites_stay_home_with_idle_allowed():
    inst = uniform(3, 1, n_robots=6, budgets=[10, 10, 500, 10, 500, 10], allow_idle=True)
    res = make("subset-dp").solve(inst)
    assert res.status is Status.OPTIMAL
    used = [k for k, r in enumerate(res.solution.routes) if r]
    assert set(used) <= {2, 4}  # only the robots whose budget reaches the sites


# -- issue 10: every objective and fleet, against an independent brute force ------------------
COMBOS = [
    (objective, fleet, types, idle)
    for objective in OBJECTIVES
    for fleet in FLEETS
    for types in (False, True)
    for idle in (False, True)
]


def _combo_id(combo) -> str:
    objective, fleet, types, idle = combo
    return f"{objective}-{fleet}{'-types' if types else ''}{'-idle' if idle else ''}"


@pytest.mark.parametrize("combo", COMBOS, ids=_combo_id)
def test_equals_brute_force_for_every_objective_and_fleet(combo):
    """<= 7 sites; Euclidean, asymmetric with zeros and non-metric matrices; service times;
    budgets none, loose and binding (per robot); idle robots allowed or not."""
    objective, fleet, types, idle = combo
    for seed in range(12):
        inst = plan_instance(seed, objective, fleet, types, idle, max_sites=7)
        (value, total), routes = brute_force_plan(inst)
        got, plan = solve_subsets(inst)
        if routes is None:
            assert plan is None and math.isinf(got), inst.name
            res = make("subset-dp").solve(inst)
            assert res.status is Status.INFEASIBLE
            continue
        assert plan is not None, inst.name
        validate(inst, Solution.from_indices(inst, plan))
        assert got == pytest.approx(value, rel=1e-9, abs=1e-9), inst.name
        assert inst.objective_value(plan) == pytest.approx(value, rel=1e-9, abs=1e-9)
        # makespan: the least total among the plans of least makespan
        assert sum(inst.route_costs(plan)) == pytest.approx(total, rel=1e-9, abs=1e-9)
        res = make("subset-dp").solve(inst)
        assert res.status is Status.OPTIMAL
        assert res.objective_value == pytest.approx(value) and res.lower_bound == pytest.approx(
            value
        )


def test_the_brute_force_cases_cover_the_inputs():
    insts = [plan_instance(s, *c, max_sites=7) for c in COMBOS for s in range(12)]
    assert any(i.robot_specific for i in insts)
    assert any(i.has_task_types for i in insts)
    assert any(not i.symmetric for i in insts) and any(i.service_times.any() for i in insts)
    assert any((i.cost == 0).sum() > i.n_nodes for i in insts)  # zero-cost arcs
    assert any(len(set(i.budgets.tolist())) > 1 for i in insts)  # per-robot budgets
    assert {i.n_robots for i in insts} == {1, 2, 3}
    assert any(i.allow_idle and i.n_robots > i.n_sites for i in insts) or any(
        i.allow_idle for i in insts
    )
    infeasible = sum(brute_force_plan(i)[1] is None for i in insts)
    assert 0 < infeasible < len(insts) // 2


def test_milp_hands_small_instances_of_every_kind_to_the_dp():
    inst = plan_instance(10, "makespan", "robot-costs", True, max_sites=7)
    (value, total), routes = brute_force_plan(inst)
    res = make("milp").solve(inst)
    assert res.status is Status.OPTIMAL and "subset DP" in res.message
    assert (res.objective_value, res.total_cost) == pytest.approx((value, total))


def test_idle_robots_beyond_the_sites_of_each_kind():
    """More robots than sites, idle allowed: the DP keeps, per kind of robot (costs and
    sensors), the robots with the largest budgets; the plan is still the optimum."""
    rng = np.random.default_rng(4)
    xy = rng.uniform(0, 100, (4, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    speeds = [1.0, 1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 3.0]
    budgets = [400.0, 50.0, 500.0, 20.0, 30.0, 900.0, 10.0, 60.0]
    for objective in OBJECTIVES:
        inst = Instance(
            cost=cost,
            n_robots=8,
            robot_speeds=speeds,
            budgets=budgets,
            allow_idle=True,
            objective=objective,
        )
        (value, total), _ = brute_force_plan(inst)
        got, plan = solve_subsets(inst)
        assert got == pytest.approx(value)
        assert sum(inst.route_costs(plan)) == pytest.approx(total)


def test_declares_and_estimates():
    assert make("subset-dp").capabilities == {"sum", "makespan", "robot-costs", "task-types"}
    inst = plan_instance(10, "makespan", "robot-costs", False, max_sites=7)
    assert estimated_seconds_for(inst) > estimated_seconds(inst.n_sites, inst.n_robots)
    plain = inst.replace(robot_costs=None, objective="sum")
    assert estimated_seconds_for(plain) == estimated_seconds(
        plain.n_sites, plain.n_robots, alike=True
    )


def _every_partition(weight: np.ndarray, allow_empty: bool, combine) -> float:
    """The least value over every assignment of each site to a robot (brute force)."""
    m, full = weight.shape
    n = full.bit_length() - 1
    best = math.inf
    for labels in itertools.product(range(m), repeat=n):
        masks = [sum(1 << v for v in range(n) if labels[v] == k) for k in range(m)]
        if not allow_empty and 0 in masks:
            continue
        best = min(best, combine(weight[k, s] for k, s in enumerate(masks)))
    return best


@pytest.mark.parametrize("objective", ["sum", "max"])
@pytest.mark.parametrize("alike", [True, False])
@pytest.mark.parametrize("allow_empty", [True, False])
def test_the_assignment_equals_every_partition(objective, alike, allow_empty):
    # the first robot's table without the 3^n loop and, for robots alike, only subsets with
    # the lowest site: the same optimum as trying every labelled partition, and the choices
    # rebuild a partition of that value
    kernel, combine = (_assign, sum) if objective == "sum" else (_assign_max, max)
    rng = np.random.default_rng(7)
    for _ in range(25):
        n, m = int(rng.integers(1, 7)), int(rng.integers(1, 5))
        rows = 1 if alike else m
        w = np.round(rng.uniform(0, 10, size=(rows, 1 << n)), 1)
        w[rng.random(w.shape) < 0.3] = np.inf  # subsets over a budget or sensor
        w[:, 0] = 0.0
        weight = np.repeat(w, m, axis=0) if alike else w
        value, choice = kernel(weight, allow_empty, alike)
        want = _every_partition(weight, allow_empty, combine)
        assert value == pytest.approx(want) if math.isfinite(want) else value == math.inf
        if math.isfinite(want):
            mask, parts = (1 << n) - 1, []
            for k in range(m - 1, -1, -1):
                parts.append(int(choice[k, mask]))
                mask ^= parts[-1]
            assert mask == 0 and sum(parts) == (1 << n) - 1  # disjoint, covering
            assert allow_empty or 0 not in parts
            assert combine(weight[k, s] for k, s in enumerate(parts[::-1])) == pytest.approx(want)


def test_arrays_beyond_the_memory_cap_are_a_clear_error_and_milp_builds_its_model(monkeypatch):
    import mrta_opt.search.subsets as S

    inst = uniform(8, 0, n_robots=2)
    assert S.estimated_bytes(20, 4) == 2**20 * 20 * 9 + 4 * 2**20 * 28  # 0.29 GiB
    monkeypatch.setattr(S, "DP_MAX_BYTES", S.estimated_bytes(8, 2) - 1)
    with pytest.raises(SolverError, match=r"need about 0\.0 GiB, more than the"):
        solve_subsets(inst)
    res = make("milp").solve(inst, time_limit=20)
    assert res.status is Status.OPTIMAL and "subset DP" not in (res.message or "")
    monkeypatch.undo()
    assert make("milp").solve(inst).objective_value == pytest.approx(res.objective_value)


@pytest.mark.slow
def test_twenty_sites_equal_the_mip_and_answer_what_it_cannot():
    # the DP's largest size: the same optimum as the two-index branch-and-cut without a
    # budget and with one that binds (482.05 and 548.06); with a budget of 260 it proves in
    # about a second that no plan exists, where the MIP ran 120 s to prove it (this machine)
    for budget in (None, 300.0):
        inst = uniform(20, 3, n_robots=2, budgets=budget)
        dp = make("subset-dp").solve(inst)
        mip = make("milp", dp_sites=0).solve(inst, time_limit=120)
        assert dp.status is Status.OPTIMAL and mip.status is Status.OPTIMAL
        assert dp.objective_value == pytest.approx(mip.objective_value, rel=1e-9)
        assert max(dp.solution.route_costs) <= (budget or math.inf)
    assert dp.objective_value == pytest.approx(548.0583130537, rel=1e-9)
    res = make("milp").solve(uniform(20, 3, n_robots=2, budgets=260.0), time_limit=60)
    assert res.status is Status.INFEASIBLE and "subset DP" in res.message
