"""Solver ``cvxpy``: Eq. 1 in cvxpy on an installed MILP backend, against milp and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from models.plan_brute_force import brute_force_plan, plan_instance

from mrta_opt.errors import SolverError
from mrta_opt.instance import Instance
from mrta_opt.result import Status
from mrta_opt.solvers import make

cp = pytest.importorskip("cvxpy")

HAVE_BACKEND = bool({"HIGHS", "SCIP", "GLPK_MI", "CBC"} & set(cp.installed_solvers()))
needs_backend = pytest.mark.skipif(not HAVE_BACKEND, reason="no cvxpy MILP backend installed")


@pytest.fixture(autouse=True, scope="module")
def _registered():
    """``cvxpy`` registered for these tests only, unless the registry lists it already (it
    registers on import; other test modules list the registry when they are collected)."""
    from mrta_opt.solvers import available, unregister

    listed = "cvxpy" in available()
    from mrta_opt.solvers import cvxpy_solver  # noqa: F401  registers "cvxpy"

    yield
    if not listed:
        unregister("cvxpy")


@needs_backend
@pytest.mark.parametrize("objective", ["sum", "makespan"])
@pytest.mark.parametrize(
    "fleet, types", [("identical", False), ("robot-costs", True), ("speeds", True)]
)
@pytest.mark.parametrize("seed", [3, 10, 17])
def test_same_optimum_as_milp(objective, fleet, types, seed):
    inst = plan_instance(seed, objective, fleet, types, max_sites=6)
    res = make("cvxpy").solve(inst, time_limit=60)
    ref = make("milp", dp_sites=0, warm_start=None).solve(inst, time_limit=60)
    assert res.status is ref.status, (res.message, ref.message)
    if ref.status is Status.OPTIMAL:
        assert res.objective_value == pytest.approx(ref.objective_value, rel=1e-7, abs=1e-7)
        assert res.total_cost == pytest.approx(ref.total_cost, rel=1e-7, abs=1e-7)
        assert res.lower_bound == pytest.approx(res.objective_value, rel=1e-6, abs=1e-6)
        assert (brute_force_plan(inst)[0]) == pytest.approx(
            (res.objective_value, res.total_cost), rel=1e-7, abs=1e-7
        )


@needs_backend
def test_idle_robots_and_budgets():
    inst = plan_instance(11, "makespan", "identical", False, allow_idle=True, max_sites=6)
    (value, total), routes = brute_force_plan(inst)
    res = make("cvxpy").solve(inst)
    if routes is None:
        assert res.status is Status.INFEASIBLE
    else:
        assert res.status is Status.OPTIMAL
        assert (res.objective_value, res.total_cost) == pytest.approx((value, total))


@needs_backend
def test_problem_is_a_cvxpy_milp():
    from mrta_opt.models.cvxpy_form import cvxpy_problem

    inst = plan_instance(10, "makespan", "robot-costs", True, max_sites=5)
    form = cvxpy_problem(inst)
    assert isinstance(form.problem, cp.Problem) and form.problem.is_mixed_integer()
    assert all(v.attributes["boolean"] for v in form.x) and form.z is not None
    assert len(form.x) == inst.n_robots and form.x[0].shape == (inst.n_nodes,) * 2


def test_options_and_missing_backends():
    with pytest.raises(SolverError, match="^max_vars:"):
        make("cvxpy", max_vars=0)
    with pytest.raises(SolverError, match="^backend:"):
        make("cvxpy", backend=3)
    # the backend is checked when the solve loads its code, after the checks that need no
    # search: an instance they refuse (here a site out of reach) is answered without loading
    far = plan_instance(3, max_sites=4)
    res = make("cvxpy", backend="NO_SUCH_SOLVER").solve(far)
    assert res.status is Status.INFEASIBLE and res.load_s == 0.0, (res.status, res.message)
    tiny = Instance(cost=np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], float), n_robots=2)
    with pytest.raises(SolverError, match="not an installed cvxpy MILP solver"):
        make("cvxpy", backend="NO_SUCH_SOLVER").solve(tiny)
    solver = make("cvxpy", max_vars=10)
    if HAVE_BACKEND:
        with pytest.raises(SolverError, match="max_vars"):
            solver.solve(tiny)


def test_declares_every_capability():
    assert make("cvxpy").capabilities == {"sum", "makespan", "robot-costs", "task-types"}


@needs_backend
def test_the_backend_prints_nothing_on_stdout(capfd):
    inst = Instance(cost=np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], float), n_robots=1)
    assert make("cvxpy").solve(inst).status is Status.OPTIMAL
    assert capfd.readouterr().out == ""


def test_without_cvxpy_a_clear_error(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "cvxpy", None)  # import cvxpy now raises ImportError
    inst = Instance(cost=np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], float), n_robots=1)
    with pytest.raises(SolverError, match="cvxpy is not installed"):
        make("cvxpy").solve(inst)


def test_the_core_imports_without_cvxpy():
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['cvxpy'] = None; import mrta_opt, mrta_opt.models; "
        "from mrta_opt.models import cvxpy_form; from mrta_opt.solvers import cvxpy_solver; "
        "print('ok')"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.stdout.strip() == "ok", out.stderr
