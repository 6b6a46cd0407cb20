"""The objective model against brute force: each objective, robot-specific costs, task types.

Random instances of at most 7 sites (:func:`strategies.featured_cases`): min-sum or makespan;
identical robots, a speed per robot or a cost matrix per robot (asymmetric, non-metric); task
types and sensors or none; service times; budgets none, loose, binding, per robot or infeasible
(each measured in the robot's own lengths); every robot used or idle allowed. For each, against
:func:`bruteforce.optimum` (every assignment and every order, from the instance's data alone):

1. ``milp`` (its subset DP, and with ``dp_sites=0`` its MILP) and ``subset-dp`` report the
   optimal objective value (and, where the makespan's tie-break says its total is proven
   least, that least total), or "infeasible" when brute force finds no plan; ``milp`` must take
   every combination (the acceptance of issue 10), ``subset-dp`` the combinations it declares;
2. every heuristic that declares the case's requirements returns a valid plan no better than
   the optimum, never "infeasible" when a plan exists, and a bound no higher than the optimum;
3. :func:`mrta_opt.bounds.lower_bound` (the objective's bound) is at most the optimal value,
   and the total-cost bounds (``sum_bound``, ``held_karp_bound``, ``lp_bound``) at most the
   optimal plan's total.

Default run: a few dozen examples per property (about a minute on two cores); ``-m slow``:
500 examples of up to 8 sites (150 of up to 7 under ``MRTA_SMALL=1``, as CI runs it).
Reproducible: a fixed seed per test, no example database.
"""

from __future__ import annotations

import importlib.util
import math
import os
import zlib
from collections import Counter
from collections.abc import Callable

import numpy as np
import pytest
from bruteforce import optimum
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from strategies import FEATURED_BUDGET_KINDS, ROBOT_COST_KINDS, FeaturedCase, featured_cases

from mrta_opt import testing
from mrta_opt.bounds import held_karp_bound, lower_bound, lp_bound, sum_bound
from mrta_opt.instance import Instance
from mrta_opt.objective import ROBOT_COSTS, TASK_TYPES
from mrta_opt.result import Result, Status
from mrta_opt.solution import validate
from mrta_opt.solvers import available, make, run
from mrta_opt.solvers.base import capabilities_of
from mrta_opt.solvers.registry import get

EXACT = ("milp", "subset-dp")
#: every registered heuristic (pyvrp only where its optional package is installed)
HEURISTICS = sorted(
    name
    for name in set(available()) - set(EXACT)
    if name != "pyvrp" or importlib.util.find_spec("pyvrp") is not None
)
#: Seconds for the time-bounded heuristics; the rest stop by their own rule on these sizes.
TIME_LIMITS = {
    "cluster-2opt": None,
    "greedy": None,
    "cluster-ls": 0.05,
    "ga": 0.05,
    "ortools-routing": 0.05,
    "pyvrp": 0.05,
}
DEFAULT_TIME_LIMIT = 0.2
EXACT_TIME_LIMIT = 60.0
RTOL, ATOL = 1e-6, 1e-6


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL)


def at_most(a: float, b: float) -> bool:
    """``a <= b`` up to the comparison tolerance."""
    return a <= b + RTOL * max(1.0, abs(b)) + ATOL


def declared(name: str) -> frozenset[str]:
    return capabilities_of(get(name))


def strategy_for(capabilities: frozenset[str] | None, max_sites: int):
    """Cases of what ``capabilities`` declares (``None``: every combination)."""
    if capabilities is None:
        return featured_cases(max_sites=max_sites)
    objectives = tuple(o for o in ("sum", "makespan") if o in capabilities)
    return featured_cases(
        max_sites=max_sites,
        objectives=objectives,
        robot_costs=ROBOT_COST_KINDS if ROBOT_COSTS in capabilities else ("none",),
        task_types=(False, True) if TASK_TYPES in capabilities else (False,),
    )


#: CI runs the slow suite at a small size (``MRTA_SMALL=1``)
SMALL = os.environ.get("MRTA_SMALL") == "1"


def sizes(examples: int, max_sites: int = 7) -> list:
    """The default run's size, and the slow suite's (500 examples, up to 8 sites; 75 of up
    to 7 sites under ``MRTA_SMALL``), drawn apart from the default run's cases."""
    slow = (75, 7, "slow") if SMALL else (500, 8, "slow")
    return [
        pytest.param((examples, max_sites, ""), id="default"),
        pytest.param(slow, id="slow", marks=pytest.mark.slow),
    ]


def check_property(name: str, size, check: Callable, strategy=None, **extra) -> None:
    """Run ``check(case, **drawn)`` on ``size = (examples, max_sites)`` cases, reproducibly."""
    examples, max_sites, draw = size

    @seed(zlib.crc32(f"{name}{draw}".encode()))
    @settings(
        max_examples=examples,
        deadline=None,
        database=None,
        print_blob=True,
        suppress_health_check=[
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
            HealthCheck.large_base_example,
        ],
    )
    @given(case=strategy if strategy is not None else featured_cases(max_sites=max_sites), **extra)
    def prop(case: FeaturedCase, **drawn) -> None:
        check(case, **drawn)

    prop()


def solved(case: FeaturedCase, solver, what: str, **kw) -> Result:
    try:
        return run(case.instance, solver, **kw)
    except Exception as exc:
        exc.add_note(f"while solving with {what}")
        raise


def said(case: FeaturedCase, res: Result, what: str) -> str:
    best = case.optimum
    return (
        f"{what} on {case.instance.objective.value} {sorted(case.requirements)}: {res.status} "
        f"value {res.objective_value} total {res.total_cost} ({res.message!r}); brute force "
        f"value {best.value} total {best.total}"
    )


def check_plan(case: FeaturedCase, res: Result, what: str) -> None:
    """A valid plan (the validator, and :func:`mrta_opt.testing.check_result`, which recomputes
    costs, sensors, budgets and the objective value from the instance's data)."""
    validate(case.instance, res.solution)
    testing.check_result(case.instance, res, what)


# -- 1. exact solvers equal brute force ---------------------------------------------------------
def check_exact(case: FeaturedCase, res: Result, what: str) -> None:
    message = said(case, res, what)
    if case.feasible:
        assert res.status is Status.OPTIMAL and res.solution is not None, message
        check_plan(case, res, what)
        assert close(res.objective_value, case.optimum.value), message
        # a plan of optimal value costs at least the least total among them
        assert at_most(case.optimum.total, res.total_cost), message
        if "proven least among plans" in res.message and "not proven least" not in res.message:
            # the makespan's tie-break claims the least total among plans of least makespan
            assert close(res.total_cost, case.optimum.total), message
        if res.lower_bound is not None:
            assert at_most(res.lower_bound, case.optimum.value), f"{message}, {res.lower_bound}"
    else:
        assert res.status is Status.INFEASIBLE and res.solution is None, message


def _milp(case: FeaturedCase) -> None:
    res = solved(case, "milp", "milp", time_limit=EXACT_TIME_LIMIT, bound=None)
    check_exact(case, res, "milp")


def _milp_model(case: FeaturedCase) -> None:
    what = "milp dp_sites=0"
    res = solved(case, make("milp", dp_sites=0), what, time_limit=EXACT_TIME_LIMIT, bound=None)
    check_exact(case, res, what)


def _subset_dp(case: FeaturedCase) -> None:
    res = solved(case, "subset-dp", "subset-dp", bound=None)
    check_exact(case, res, "subset-dp")


@pytest.mark.parametrize("size", sizes(60))
def test_milp_equals_brute_force(size) -> None:
    check_property("milp", size, _milp)


@pytest.mark.parametrize("size", sizes(25, max_sites=6))
def test_milp_model_equals_brute_force(size) -> None:
    check_property("milp-model", size, _milp_model)


@pytest.mark.parametrize("size", sizes(60))
def test_subset_dp_equals_brute_force(size) -> None:
    caps = declared("subset-dp")
    check_property("subset-dp", size, _subset_dp, strategy_for(caps, size[1]))


# -- 2. heuristics are no better than the optimum ----------------------------------------------
def _heuristics(case: FeaturedCase, seed: int) -> None:
    for name in HEURISTICS:
        if not case.requirements <= declared(name):
            continue  # refused: the conformance suite checks that
        time_limit = TIME_LIMITS.get(name, DEFAULT_TIME_LIMIT)
        what = f"{name} seed={seed} time_limit={time_limit}"
        res = solved(case, name, what, seed=seed, time_limit=time_limit, bound=None)
        message = said(case, res, what)
        if res.solution is not None:
            assert case.feasible, f"{message}: a plan where brute force finds none"
            check_plan(case, res, what)
            assert at_most(case.optimum.value, res.objective_value), message
            if res.status is Status.OPTIMAL:
                assert close(res.objective_value, case.optimum.value), message
        else:
            assert res.status not in (Status.OPTIMAL, Status.FEASIBLE), message
        if case.feasible:
            assert res.status is not Status.INFEASIBLE, message
            if res.lower_bound is not None:
                assert at_most(res.lower_bound, case.optimum.value), message


@pytest.mark.filterwarnings(r"ignore:\s*A penalty parameter has reached")  # pyvrp, infeasible
@pytest.mark.parametrize("size", sizes(40))
def test_heuristics_at_least_optimum(size) -> None:
    check_property("heuristics", size, _heuristics, seed=st.integers(0, 2**16))


# -- 3. bounds are below the optimum -----------------------------------------------------------
def _bounds(case: FeaturedCase) -> None:
    if not case.feasible:
        return
    inst, best = case.instance, case.optimum
    value = lower_bound(inst, time_limit=5)
    assert at_most(value, best.value), f"lower_bound {value} > optimum {best.value}: {case!r}"
    for name, bound in [
        ("sum_bound", sum_bound),
        ("held_karp_bound", held_karp_bound),
        ("lp_bound", lp_bound),
    ]:
        total = bound(inst, time_limit=5)
        assert at_most(total, best.total), f"{name} {total} > the optimal plan's total {best.total}"


@pytest.mark.parametrize("size", sizes(60))
def test_lower_bounds_at_most_optimum(size) -> None:
    check_property("bounds", size, _bounds)


# -- the brute force itself, on instances worked out by hand ------------------------------------
def test_brute_force_makespan_is_lexicographic():
    # depot 0; sites 1 (far) and 2, 3 (near). Makespan 20 whatever the near sites do; the
    # least total sends robot 1 to both near sites and no one with the far one
    cost = np.array([[0, 10, 1, 1], [10, 0, 10, 10], [1, 10, 0, 1], [1, 10, 1, 0]], dtype=float)
    inst = Instance(cost=cost, n_robots=2, objective="makespan")
    best = optimum(inst)
    assert (best.value, best.total) == (20.0, 23.0)
    assert sorted(map(sorted, best.routes)) == [[1], [2, 3]]
    assert optimum(inst.with_objective("sum")).value == 23.0  # here the same plan


def test_brute_force_uses_each_robots_costs_sensors_and_budget():
    cost = np.array([[0, 2, 2], [2, 0, 1], [2, 1, 0]], dtype=float)
    cheap = cost / 2  # robot 1 travels at double speed
    inst = Instance(cost=cost, n_robots=2, robot_costs=[cost, cheap], allow_idle=True)
    assert optimum(inst).value == 2.5 and optimum(inst).routes[0] == []
    # robot 1 cannot serve site 2 (type B): robot 0 does everything (5), or, with every robot
    # used, site 2 (4) while robot 1 takes site 1 (2)
    typed = inst.replace(site_types=[frozenset(), {"A"}, {"B"}], robot_sensors=[{"A", "B"}, {"A"}])
    assert optimum(typed).value == 5.0 and optimum(typed).routes[1] == []
    used = optimum(typed.with_fleet(allow_idle=False))
    assert used.value == 6.0 and used.routes == [[2], [1]]
    # robot 1's budget (in its own lengths) 1.9 < its round trip 2: robot 0 does everything
    tight = inst.replace(budgets=[math.inf, 1.9])
    assert optimum(tight).value == 5.0 and optimum(tight).routes[1] == []
    assert not optimum(tight.with_fleet(allow_idle=False)).feasible
    # makespan over robots of their own costs: robot 1 alone (2.5) beats any split
    assert optimum(inst.with_objective("makespan")).value == 2.5


def test_featured_cases_cover_every_kind() -> None:
    seen: Counter = Counter()

    def tally(case: FeaturedCase) -> None:
        inst = case.instance
        seen[inst.objective.value] += 1
        seen[f"robot costs {case.robot_costs}"] += 1
        seen["robot-specific" if inst.robot_specific else "identical"] += 1
        seen["types" if inst.has_task_types else "no types"] += 1
        seen[f"budget {case.budget_kind}"] += 1
        seen["feasible" if case.feasible else "infeasible"] += 1
        seen["idle" if inst.allow_idle else "all used"] += 1
        seen["service" if inst.service_times.any() else "no service"] += 1
        if case.feasible and np.isfinite(inst.budgets).any():
            seen["budgeted feasible"] += 1
        if case.feasible and inst.has_task_types and inst.robot_specific:
            seen["types and robot costs, feasible"] += 1
        if case.feasible and inst.objective.value == "makespan" and inst.robot_specific:
            seen["makespan and robot costs, feasible"] += 1

    check_property("coverage", (300, 7, ""), tally)
    wanted = ["sum", "makespan", "robot-specific", "identical", "types", "no types"]
    wanted += [f"robot costs {k}" for k in ROBOT_COST_KINDS]
    wanted += [f"budget {k}" for k in FEATURED_BUDGET_KINDS]
    wanted += ["feasible", "infeasible", "idle", "all used", "service", "no service"]
    wanted += ["budgeted feasible", "types and robot costs, feasible"]
    wanted += ["makespan and robot costs, feasible"]
    for key in wanted:
        assert seen[key] > 0, f"no case of {key}: {seen}"
