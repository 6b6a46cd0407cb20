"""benchmarks/crosscheck_exact.py: its verdict finds each kind of disagreement, and a small
real run of it agrees."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import benchmark_script

from mrta_opt.result import Result, Status
from mrta_opt.solution import Solution

CX = benchmark_script("crosscheck_exact")


def _result(status: Status, value: float | None, bound: float | None) -> Result:
    solution = None
    if value is not None:
        solution = Solution(routes=((1,),), route_costs=(value,), total_cost=value)
    return Result(solution, status, lower_bound=bound)  # no metrics: the value is the total


def _verdict(**results):
    return CX.verdict(results, {"dp", "scip", "cbc"})


def test_agreeing_answers_pass():
    assert not _verdict(
        dp=_result(Status.OPTIMAL, 10.0, 10.0),
        scip=_result(Status.OPTIMAL, 10.0 + 1e-9, 10.0),
        cbc=_result(Status.TIME_LIMIT, 10.5, 9.0),
        greedy=_result(Status.FEASIBLE, 12.0, None),
    )


@pytest.mark.parametrize(
    ("results", "said"),
    [
        (
            {"dp": (Status.OPTIMAL, 10.0, 10.0), "scip": (Status.OPTIMAL, 10.1, 10.1)},
            "proven optima differ",
        ),
        (
            {"dp": (Status.INFEASIBLE, None, None), "cbc": (Status.TIME_LIMIT, 11.0, 9.0)},
            "dp infeasible, but cbc found plans",
        ),
        (
            {"greedy": (Status.INFEASIBLE, None, None), "dp": (Status.OPTIMAL, 10.0, 10.0)},
            "greedy infeasible, but dp found plans",
        ),
        (
            {"dp": (Status.OPTIMAL, 10.0, 10.0), "cbc": (Status.TIME_LIMIT, 10.5, 10.2)},
            "cbc: bound 10.2 above a value 10",
        ),
        (
            {"scip": (Status.TIME_LIMIT, 10.5, 10.6)},
            "scip: bound 10.6 above a value 10.5",
        ),
        (
            {"dp": (Status.OPTIMAL, 10.0, 10.0), "ga": (Status.FEASIBLE, 9.5, None)},
            "ga: 9.5 below the proven optimum 10",
        ),
    ],
)
def test_each_disagreement_is_found(results, said):
    wrong = _verdict(**{k: _result(*v) for k, v in results.items()})
    assert any(said in line for line in wrong), wrong


def test_a_failure_is_a_finding():
    assert _verdict(scip="SolverError: boom") == ["scip failed: SolverError: boom"]


def test_small_real_run_agrees(capsys):
    # cases 2 and 3: 15 sites, 2 robots and 1, the subset DP and SCIP prove them in a
    # fraction of a second each
    argv = ["--cases", "2", "--first", "2", "--sites", "14", "15", "--backends", "scip"]
    assert CX.main([*argv, "--heuristics", "greedy", "--limit", "20"]) == 0
    out = capsys.readouterr().out
    assert "2 cases, 0 wrong" in out and out.count("agree") == 2
    assert out.count("optimal") == 4


def test_feature_draws_are_valid_instances_and_leave_the_rest_as_drawn():
    words = ("speeds", "robot-costs", "budgets/robot", "service", "types", "starts")
    seen = set()
    for seed in range(120):
        inst, what = CX.draw(seed, 6, 16, features=True)  # Instance checks each one
        plain, plain_what = CX.draw(seed, 6, 16)
        assert what.startswith(plain_what)
        assert inst.n_sites == plain.n_sites and inst.objective == plain.objective
        assert np.array_equal(inst.base_cost, plain.cost)  # the drawn costs, before robots'
        seen |= {w for w in words if f" {w}" in what[len(plain_what) :]}
        if "types" in what:
            # every site's needs are one robot's sensors or fewer: someone can serve it
            assert inst.allowed is None or inst.allowed[:, inst.sites].any(axis=0).all()
    assert seen == set(words)


def test_tiny_feature_run_agrees(capsys):
    # 1-4 sites x 3-6 robots, every instance option drawn: more robots than sites, idle or
    # not, starts, types; the DP, SCIP, CBC and HiGHS agree, in a few seconds
    argv = ["--features", "--cases", "40", "--sites", "1", "4", "--robots", "3", "6"]
    assert CX.main([*argv, "--limit", "10", "--heuristics", "greedy", "cluster-2opt"]) == 0
    out = capsys.readouterr().out
    assert "40 cases, 0 wrong" in out
    assert out.count("dp optimal") >= 10 and out.count("dp infeasible") >= 5
    assert " idle " in out and "starts" in out and "types" in out
