"""Property-based cross-checks against brute force: exact answers, bounds and heuristics.

Random small instances of every kind the reader accepts (:mod:`strategies`: exact Euclidean,
rounded EUC_2D and FLOOR_2D, symmetric and asymmetric EXPLICIT matrices with zeros and broken
triangle inequalities, coincident points, service times, one budget or one per robot, binding,
loose and infeasible, every robot used or ``allow_idle``), some written to a file and read back.
For each, against the brute force of :mod:`bruteforce` (independent of the models):

1. every MILP formulation x backend, and ``subset-dp``, give the optimum or "infeasible";
2. every lower bound (``lp_bound``, ``held_karp_bound``, ``lower_bound``, each milp result's
   bound, also when the milp is cut short by its time limit) is at most the optimum;
3. every heuristic's solution validates and costs at least the optimum; none says
   "infeasible" when a solution exists.

The default run draws at least 100 examples per check; ``-m slow`` draws 1,000 others (50 when
``MRTA_SMALL=1``, as CI runs it). Examples are reproducible: a fixed seed per test and size, no
database.
"""

from __future__ import annotations

import importlib.util
import math
import os
import zlib
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st
from strategies import BUDGET_KINDS, KINDS, Case, cases

from mrta_opt.bounds import held_karp_bound, lower_bound, lp_bound
from mrta_opt.instance import Instance
from mrta_opt.result import Result, Status
from mrta_opt.solution import validate
from mrta_opt.solvers import available, make, run

SMALL = os.environ.get("MRTA_SMALL") == "1"
BACKENDS = ("scip", "cbc", "highs")
EXACT = {"milp", "subset-dp"}
#: every registered heuristic (pyvrp only where its optional package is installed)
HEURISTICS = sorted(
    name
    for name in set(available()) - EXACT
    if name != "pyvrp" or importlib.util.find_spec("pyvrp") is not None
)
#: Seconds for the time-bounded heuristics (the rest stop by their own rule on these sizes);
#: a solver not listed (a plug-in, say) gets :data:`DEFAULT_TIME_LIMIT`.
TIME_LIMITS = {
    "cluster-2opt": None,
    "greedy": None,
    "sweep": None,
    "cluster-ls": 0.05,
    "ga": 0.05,
    "ortools-routing": 0.05,
    "pyvrp": 0.05,
}
DEFAULT_TIME_LIMIT = 0.2
#: A time limit no exact solve of these sizes should come near (it would show as a failure).
EXACT_TIME_LIMIT = 60.0
RTOL, ATOL = 1e-6, 1e-6


def close(a: float, b: float) -> bool:
    return math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL)


def at_most(a: float, b: float) -> bool:
    """``a <= b`` up to the comparison tolerance."""
    return a <= b + RTOL * max(1.0, abs(b)) + ATOL


@dataclass(frozen=True)
class Size:
    examples: int
    max_sites: int
    draw: str = ""  # salts the seed: the slow suite draws other cases than the default run


def sizes(default: Size) -> list:
    """The default-run size, and the slow suite's (1,000 examples of up to 8 sites; 50 of up
    to 7 under MRTA_SMALL), drawn apart from the default run's cases (under MRTA_SMALL the
    same seed would repeat the default run's first cases)."""
    slow = Size(50, 7, "slow") if SMALL else Size(1000, 8, "slow")
    return [
        pytest.param(default, id="default"),
        pytest.param(slow, id="slow", marks=pytest.mark.slow),
    ]


def check_property(
    name: str, size: Size, check: Callable, strategy_options: dict | None = None, **extra
) -> None:
    """Run ``check(case, **drawn)`` on ``size.examples`` cases, reproducibly."""

    @seed(zlib.crc32(f"{name}{size.draw}".encode()))
    @settings(
        max_examples=size.examples,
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
    @given(case=cases(max_sites=size.max_sites, **(strategy_options or {})), **extra)
    def prop(case: Case, **drawn) -> None:
        check(case, **drawn)

    prop()


# -- what every answer must satisfy -----------------------------------------------------------
@contextmanager
def solving(what: str) -> Iterator[None]:
    """Name the solver and options in any error raised inside (a crash is a failure too)."""
    try:
        yield
    except Exception as exc:
        exc.add_note(f"while solving with {what}")
        raise


def check_solution(inst: Instance, res: Result, what: str) -> None:
    """The solution validates, and its routes recompute here (sites once, costs, budgets)."""
    sol = res.solution
    validate(inst, sol)
    routes = sol.index_routes(inst)
    assert len(routes) == inst.n_robots, what
    served = sorted(s for r in routes for s in r)
    assert served == sorted(int(s) for s in inst.sites), f"{what}: serves {served}"
    total = 0.0
    for k, r in enumerate(routes):
        tour = [inst.depot, *r, inst.depot]
        cost = sum(inst.cost[a, b] for a, b in zip(tour, tour[1:], strict=False))
        length = cost + sum(inst.service_times[s] for s in r)
        assert r or inst.allow_idle, f"{what}: robot {k} idle although allow_idle=False"
        assert length <= inst.budget_limits[k], f"{what}: route {k} length {length} over budget"
        total += cost
    assert close(total, sol.total_cost), f"{what}: reports {sol.total_cost}, recomputes {total}"


def check_exact_answer(case: Case, res: Result, what: str) -> None:
    """An exact solver: optimal with the brute-force value, or infeasible when there is none."""
    said = f"{what}: {res.status} {res.total_cost} ({res.message!r}), brute force {case.optimum}"
    if case.feasible:
        assert res.status == Status.OPTIMAL, said
        assert res.solution is not None, said
        check_solution(case.instance, res, what)
        assert close(res.total_cost, case.optimum), said
        if res.lower_bound is not None:
            assert at_most(res.lower_bound, case.optimum), f"{said}, bound {res.lower_bound}"
    else:
        assert res.status == Status.INFEASIBLE, said
        assert res.solution is None, said


def check_bounded_answer(case: Case, res: Result, what: str) -> None:
    """Any solver's answer: a valid solution no better than the optimum, a valid bound, no
    "infeasible" while a solution exists, "optimal" only with the optimum."""
    said = f"{what}: {res.status} {res.total_cost} ({res.message!r}), brute force {case.optimum}"
    if res.solution is not None:
        assert case.feasible, f"{said}: a solution where brute force finds none"
        check_solution(case.instance, res, what)
        assert at_most(case.optimum, res.total_cost), said
        if res.status == Status.OPTIMAL:
            assert close(res.total_cost, case.optimum), said
    else:
        assert res.status not in (Status.OPTIMAL, Status.FEASIBLE), said
    if case.feasible:
        assert res.status != Status.INFEASIBLE, said
        if res.lower_bound is not None:
            assert at_most(res.lower_bound, case.optimum), f"{said}, bound {res.lower_bound}"


# -- 1. exact solvers equal brute force ---------------------------------------------------------
def milp(backend: str, formulation: str, warm_start: str | None, **options):
    return make(
        "milp",
        backend=backend,
        formulation=formulation,
        warm_start=warm_start,
        dp_sites=0,
        **options,
    )


def _two_index(case: Case, warm_start: str | None) -> None:
    assert case.symmetric_one_budget
    for backend in BACKENDS:
        what = f"milp backend={backend} formulation=two_index warm_start={warm_start} dp_sites=0"
        with solving(what):
            res = run(
                case.instance, milp(backend, "two_index", warm_start), time_limit=EXACT_TIME_LIMIT
            )
        check_exact_answer(case, res, what)


def _three_index(case: Case, warm_start: str | None) -> None:
    for backend in BACKENDS:
        what = f"milp backend={backend} formulation=three_index warm_start={warm_start} dp_sites=0"
        with solving(what):
            res = run(
                case.instance, milp(backend, "three_index", warm_start), time_limit=EXACT_TIME_LIMIT
            )
        check_exact_answer(case, res, what)


def _subset_dp(case: Case) -> None:
    with solving("subset-dp"):
        res = run(case.instance, "subset-dp")
    check_exact_answer(case, res, "subset-dp")


WARM_STARTS = st.sampled_from([None, "auto"])


@pytest.mark.parametrize("size", sizes(Size(100, 6)))
def test_two_index_milp_equals_brute_force(size: Size) -> None:
    check_property(
        "two_index",
        size,
        _two_index,
        {"symmetric_one_budget": True},
        warm_start=WARM_STARTS,
    )


@pytest.mark.parametrize("size", sizes(Size(100, 5)))
def test_three_index_milp_equals_brute_force(size: Size) -> None:
    check_property("three_index", size, _three_index, warm_start=WARM_STARTS)


@pytest.mark.parametrize("size", sizes(Size(200, 7)))
def test_subset_dp_equals_brute_force(size: Size) -> None:
    check_property("subset_dp", size, _subset_dp)


# -- 2. lower bounds are below the optimum -----------------------------------------------------
def _bounds(case: Case) -> None:
    inst = case.instance
    found = {}
    for name, bound in [
        ("lp_bound", lp_bound),
        ("held_karp_bound", held_karp_bound),
        ("lower_bound", lower_bound),
    ]:
        with solving(name):
            found[name] = bound(inst)
    if case.feasible:
        for name, value in found.items():
            assert at_most(value, case.optimum), f"{name} = {value} > optimum {case.optimum}"


def _time_limited_milp(case: Case, backend: str, formulation: str, time_limit: float) -> None:
    if formulation == "two_index" and not case.symmetric_one_budget:
        formulation = "three_index"
    what = (
        f"milp backend={backend} formulation={formulation} warm_start=None dp_sites=0, "
        f"time_limit={time_limit}"
    )
    with solving(what):
        res = run(case.instance, milp(backend, formulation, None), time_limit=time_limit)
    check_bounded_answer(case, res, what)


@pytest.mark.parametrize("size", sizes(Size(100, 7)))
def test_lower_bounds_at_most_optimum(size: Size) -> None:
    check_property("bounds", size, _bounds)


@pytest.mark.parametrize("size", sizes(Size(100, 7)))
def test_time_limited_milp_bound_at_most_optimum(size: Size) -> None:
    check_property(
        "time_limited_milp",
        size,
        _time_limited_milp,
        backend=st.sampled_from(BACKENDS),
        formulation=st.sampled_from(["two_index", "three_index"]),
        time_limit=st.sampled_from([0.01, 0.02, 0.05]),
    )


# -- 3. heuristics are no better than the optimum ----------------------------------------------
def _heuristics(case: Case, seed: int) -> None:
    for name in HEURISTICS:
        time_limit = TIME_LIMITS.get(name, DEFAULT_TIME_LIMIT)
        what = f"{name} seed={seed} time_limit={time_limit}"
        with solving(what):
            res = run(case.instance, name, seed=seed, time_limit=time_limit)
        check_bounded_answer(case, res, what)


@pytest.mark.filterwarnings(r"ignore:\s*A penalty parameter has reached")  # pyvrp, infeasible
@pytest.mark.parametrize("size", sizes(Size(50, 7)))
def test_heuristics_at_least_optimum(size: Size) -> None:
    check_property("heuristics", size, _heuristics, seed=st.integers(0, 2**16))


# -- the strategy covers what it promises ------------------------------------------------------
def test_cases_cover_every_kind() -> None:
    seen: Counter = Counter()

    def tally(case: Case) -> None:
        inst, d = case.instance, case.instance.cost
        seen[f"cost {case.kind}"] += 1
        seen[f"budget {case.budget_kind.split()[0]}"] += 1
        seen["feasible" if case.feasible else "infeasible"] += 1
        seen["file" if case.via_file else "direct"] += 1
        seen["idle" if inst.allow_idle else "all used"] += 1
        seen["service" if inst.service_times.any() else "no service"] += 1
        seen[f"m={inst.n_robots}"] += 1
        seen["zero cost"] += bool((d[~np.eye(inst.n_nodes, dtype=bool)] == 0).any())
        two_legs = (d[:, :, None] + d[None, :, :]).min(axis=1)  # min_k d[i, k] + d[k, j]
        seen["non-metric"] += bool((two_legs < d - 1e-9).any())
        if case.feasible and np.isfinite(inst.budgets).any():
            seen["budgeted feasible"] += 1

    check_property("coverage", Size(300, 7), tally)
    wanted = [f"cost {k}" for k in KINDS] + [f"budget {k}" for k in (*BUDGET_KINDS, "per-robot")]
    wanted += ["feasible", "infeasible", "file", "direct", "idle", "all used", "service"]
    wanted += ["no service", "m=1", "m=2", "m=3", "zero cost", "non-metric"]
    for key in wanted:
        assert seen[key] > 0, f"no case of {key}: {seen}"
    assert seen["budgeted feasible"] > 0, seen
