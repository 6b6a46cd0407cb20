"""One conformance suite over every registered solver (as scikit-learn's ``check_estimator``).

Each solver in :func:`mrta_opt.solvers.available` (built-ins, solvers added later, plug-ins)
goes through the contract of :mod:`mrta_opt.testing`, one test per check and solver (see
:data:`mrta_opt.testing.CHECKS`): valid solutions with a consistent status on the bundled
instances (a 12-site instance with 3 robots and a binding budget, and ``paper-s0``), the same
seed giving the same solution (``deterministic_with_seed``), a time limit honoured
(runtime <= limit * 1.1 + 2 s), unknown options rejected, and no solution with a reason on an
infeasible instance. The same suite ships with the package for plug-ins' authors.

``FAST`` holds per-solver options that keep this suite quick and stop the solver by its own
rule; a solver without an entry runs with its defaults.
"""

from __future__ import annotations

import importlib.util

import pytest
from helpers import INSTANCES

from mrta_opt import load_instance, solvers, testing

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


def instances_for(name: str):
    small = testing.small_instance()
    return [small] if name in SMALL_ONLY else [small, testing.paper_instance()]


@pytest.mark.parametrize("check", list(testing.CHECKS))
@pytest.mark.parametrize("name", SOLVERS)
def test_contract(name, check):
    testing.check_solver(name, instances_for(name), FAST.get(name), checks=[check])


@pytest.mark.parametrize("name", SOLVERS)
def test_is_listed_with_a_description(name):
    assert solvers.available()[name]


def test_the_bundled_paper_instance_is_the_file():
    built, read = testing.paper_instance(), load_instance(INSTANCES / "paper-s0.vrp")
    assert built.node_ids == read.node_ids and built.depot == read.depot
    assert built.n_robots == read.n_robots and list(built.budgets) == list(read.budgets)
    assert abs(built.cost - read.cost).max() < 1e-9
