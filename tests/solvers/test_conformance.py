"""One conformance suite over every registered solver (as scikit-learn's ``check_estimator``).

Each solver in :func:`mrta_opt.solvers.available` (built-ins, solvers added later, plug-ins)
goes through the same contract:

* without a time limit it stops by itself (every solver has a default stopping rule) and
  returns a validated solution on the bundled instances (a 12-site instance with 3 robots and
  a binding budget, and ``paper-s0``), serving every site exactly once, with a :class:`Status`
  consistent with the presence of a solution;
* the same seed gives the same solution;
* a time limit is honoured (runtime <= limit * 1.1 + 2 s);
* unknown options are rejected with :class:`SolverError`.

Solver attribute ``deterministic_with_seed`` (a class attribute, default ``True``)
    ``True`` promises: the same seed and options give the same solution whenever the solve ends
    by the solver's own stopping rule (iterations, generations, stall, convergence) and not by
    the clock. ``False`` says the answer may depend on timing even with a fixed seed (a peer
    library's time-bounded search, say); the suite then checks only that both runs are valid.

``FAST`` holds per-solver options that keep this suite quick and stop the solver by its own
rule; a solver without an entry runs with its defaults.
"""

from __future__ import annotations

import importlib.util
import time

import pytest
from helpers import INSTANCES, uniform

from mrta_opt import load_instance, solve, solvers
from mrta_opt.errors import SolverError
from mrta_opt.result import Status

#: options that keep a solver fast and stopped by its own rule (not the clock)
FAST: dict[str, dict] = {
    "ga": {"population_size": 10, "generations": 10, "stall_generations": None},
    "pyvrp": {"max_iterations": 300, "default_time_limit": 30.0},
    "cluster-ls": {"iterations": 200},
}
#: solvers too slow for the 49-site instance in a unit test (exact solvers)
SMALL_ONLY = {"milp", "subset-dp"}
HAS_PYVRP = importlib.util.find_spec("pyvrp") is not None


def _param(name: str):
    marks = []
    if name == "pyvrp" and not HAS_PYVRP:
        marks.append(
            pytest.mark.skip(reason="pyvrp is not installed (pip install mrta-opt[peers])")
        )
    return pytest.param(name, marks=marks, id=name)


SOLVERS = [_param(name) for name in solvers.available()]


def small():
    """12 uniform sites, 3 robots, budget 300: binding (the unbudgeted optimum needs 346)."""
    return uniform(12, 0, n_robots=3, budgets=300)


def paper():
    return load_instance(INSTANCES / "paper-s0.vrp")


def instances_for(name: str):
    return [small()] if name in SMALL_ONLY else [small(), paper()]


def check_result(inst, res):
    assert isinstance(res.status, Status)
    if res.solution is None:
        assert res.status in (Status.INFEASIBLE, Status.NO_SOLUTION, Status.TIME_LIMIT)
        assert res.message, "a result without a solution must say why"
        return
    assert res.status in (Status.OPTIMAL, Status.FEASIBLE, Status.TIME_LIMIT)
    routes = res.solution.routes
    assert len(routes) == inst.n_robots
    served = sorted(v for r in routes for v in r)
    ids = sorted(inst.node_ids[int(s)] for s in inst.sites)
    assert served == ids  # every site exactly once, by file id
    if not inst.allow_idle:
        assert all(routes)
    lengths = [inst.route_length([inst.index_of(v) for v in r]) for r in routes]
    assert all(L <= b * (1 + 1e-6) + 1e-9 for L, b in zip(lengths, inst.budgets, strict=True))
    assert res.metrics is not None and res.metrics.total_cost == pytest.approx(res.total_cost)


@pytest.mark.parametrize("name", SOLVERS)
def test_returns_a_valid_solution_with_a_status(name):
    for inst in instances_for(name):
        res = solve(inst, solver=name, seed=1, **FAST.get(name, {}))
        check_result(inst, res)
        assert res.solver == name and res.seed == 1
        assert res.solution is not None, f"{name} found no solution on {inst.name}: {res.message}"


@pytest.mark.parametrize("name", SOLVERS)
def test_same_seed_same_solution(name):
    inst = small()  # no time limit: the solver's own rule stops it
    a = solve(inst, solver=name, seed=3, **FAST.get(name, {}))
    b = solve(inst, solver=name, seed=3, **FAST.get(name, {}))
    check_result(inst, a)
    check_result(inst, b)
    if getattr(solvers.get(name), "deterministic_with_seed", True):
        assert a.solution == b.solution
        assert a.status is b.status


@pytest.mark.parametrize("name", SOLVERS)
def test_time_limit_is_honoured(name):
    limit = 0.5
    inst = small() if name in SMALL_ONLY else paper()
    t = time.perf_counter()
    res = solve(inst, solver=name, seed=0, time_limit=limit)
    wall = time.perf_counter() - t
    check_result(inst, res)
    assert res.runtime_s <= limit * 1.1 + 2.0
    assert wall <= limit * 1.1 + 2.0


@pytest.mark.parametrize("name", SOLVERS)
def test_unknown_option_is_rejected(name):
    with pytest.raises(SolverError, match="unknown option.*no_such_option"):
        solvers.make(name, no_such_option=1)


@pytest.mark.parametrize("name", SOLVERS)
def test_infeasible_instance_is_reported_not_solved(name):
    inst = uniform(10, 0, n_robots=2, budgets=50)  # some site is farther than 25 from the depot
    res = solve(inst, solver=name, **FAST.get(name, {}))
    assert res.solution is None
    assert res.status in (Status.INFEASIBLE, Status.NO_SOLUTION) and res.message


@pytest.mark.parametrize("name", SOLVERS)
def test_is_listed_with_a_description(name):
    assert solvers.available()[name]
