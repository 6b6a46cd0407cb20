"""The shipped conformance suite (:mod:`mrta_opt.testing`) passes good solvers and names the
breach of bad ones."""

from __future__ import annotations

import itertools
import subprocess
import sys
import time

import pytest

from mrta_opt import testing
from mrta_opt.result import Result, Status
from mrta_opt.solution import Solution
from mrta_opt.solvers import get


class Scripted:
    """A solver that deals sites to robots by a nearest-neighbour sweep, with faults on demand."""

    name = "scripted"
    deterministic_with_seed = True
    _calls = itertools.count()

    def __init__(self, *, fault: str = ""):
        self.fault = fault

    def solve(self, instance, *, seed=0, time_limit=None, progress=None):
        if self.fault == "slow" and time_limit is not None:
            time.sleep(0.2)
        if instance.unreachable_sites().size:
            message = "" if self.fault == "silent" else "a site is out of reach"
            return Result(None, Status.NO_SOLUTION, message=message)
        if self.fault == "nothing":
            return Result(None, Status.NO_SOLUTION, message="gave up")
        routes = get("greedy")().solve(instance, seed=seed).solution.routes
        routes = [[instance.index_of(v) for v in r] for r in routes]
        if self.fault == "drop":
            routes[0] = routes[0][1:]
        if self.fault == "random":
            k = next(self._calls) % len(routes)
            routes[0], routes[k] = routes[k], routes[0]
        status = Status.INFEASIBLE if self.fault == "status" else Status.FEASIBLE
        return Result(Solution.from_indices(instance, routes), status)


def faulty(fault: str):
    def factory(**options):
        return Scripted(fault=fault, **options)

    factory.__name__ = f"scripted-{fault}"
    return factory


def test_a_good_solver_passes_by_name_and_by_factory():
    testing.check_solver("greedy")
    testing.check_solver(Scripted)


@pytest.mark.parametrize(
    ("fault", "check", "message"),
    [
        ("drop", "valid", r"scripted-drop on small-12x3: .*not served"),
        ("status", "valid", r"status infeasible with a solution"),
        ("nothing", "valid", r"found no solution on small-12x3 \(no_solution\): gave up"),
        ("random", "seed", r"seed 3 gave two different answers"),
        ("silent", "no_solution", r"infeasible-10x2: a result without a solution must say why"),
    ],
)
def test_a_breach_is_an_assertion_error_naming_it(fault, check, message):
    with pytest.raises(AssertionError, match=message):
        testing.check_solver(faulty(fault), checks=[check])


def test_a_slow_solver_breaks_the_time_limit(monkeypatch):
    monkeypatch.setattr(testing, "time_allowance", lambda limit: 0.1)
    with pytest.raises(AssertionError, match=r"on paper-s0: runtime_s|wall time 0\.2"):
        testing.check_solver(faulty("slow"), checks=["time_limit"])


def test_options_swallowed_by_kwargs_are_a_breach():
    def lenient(**options):
        return Scripted()

    with pytest.raises(AssertionError, match="unknown option no_such_option=1 was accepted"):
        testing.check_solver(lenient, checks=["unknown_option"])
    with pytest.raises(ValueError, match="checks: unknown nope"):
        testing.check_solver("greedy", checks=["nope"])


def test_runs_without_pytest_and_without_the_repository(tmp_path):
    code = (
        "import sys; from mrta_opt.testing import check_solver; check_solver('greedy');"
        "check_solver('cluster-2opt', checks=['valid']); print('pytest' in sys.modules)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"
