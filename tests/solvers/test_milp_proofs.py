"""The exact solver's proofs: only solved LPs are bounds, contradictions raise, shortest paths.

Each test is named after the input of issue 7 that showed the fault.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import uniform

from mrta_opt.errors import InternalError
from mrta_opt.instance import Instance
from mrta_opt.models import TwoIndex
from mrta_opt.result import Result, Status
from mrta_opt.solution import Solution
from mrta_opt.solvers import finalize, make
from mrta_opt.solvers.milp import _Cbc


def test_time_limited_lp_is_not_a_bound():
    """GLOP stopped by its clock returns no bound (it once read its primal value as one)."""
    inst = uniform(200, 3, n_robots=4)
    form = TwoIndex(inst)
    out = _Cbc(form.model, 0.0, lp=True).solve(0.001)
    assert out.kind != "optimal"
    assert out.bound == -math.inf


class _InfeasibleAtTheLimit:
    """A CBC that runs to its time limit and then says "infeasible" (CBC 2.10's bug)."""

    def __init__(self, solver, pywraplp):
        self._solver, self._pl, self._ms = solver, pywraplp, 0

    def SetTimeLimit(self, ms):  # noqa: N802 (pywraplp's name)
        self._ms = ms
        self._solver.SetTimeLimit(ms)

    def Solve(self, params):  # noqa: N802
        import time

        time.sleep(self._ms / 1000)
        return self._pl.Solver.INFEASIBLE

    def __getattr__(self, name):
        return getattr(self._solver, name)


def test_cbc_saying_infeasible_at_its_time_limit_proves_nothing(monkeypatch):
    """CI saw milp with CBC call a 150-site warm start optimal in 4 s, 15% above the bound
    every other run reports: a round stopped by the clock said "infeasible" under the cutoff
    row. Such a verdict is no proof; one well before the limit still is."""
    inst = uniform(40, 5, n_robots=3)
    form = TwoIndex(inst)
    cbc = _Cbc(form.model, 0.0)
    cbc.solver = _InfeasibleAtTheLimit(cbc.solver, cbc.pywraplp)
    out = cbc.solve(0.2)
    assert out.kind == "limit" and out.bound == -math.inf and out.x is None

    real = _Cbc(form.model, 0.0)
    real.set_cutoff(-1.0)  # nothing costs less than 0: truly infeasible, found at once
    assert real.solve(30.0).kind == "infeasible"

    original = _Cbc.solve

    def lying(self, time_limit, hint=None):
        if not self.lp:
            self.solver = _InfeasibleAtTheLimit(self.solver, self.pywraplp)
        return original(self, time_limit, hint)

    monkeypatch.setattr(_Cbc, "solve", lying)
    res = make("milp", dp_sites=0, backend="cbc").solve(inst, time_limit=3.0)
    assert res.status is not Status.OPTIMAL and res.status is not Status.INFEASIBLE
    assert res.solution is not None  # the warm start, unproven


@pytest.mark.parametrize("backend", ["scip", "cbc"])
def test_time_limited_milp_on_200_sites_reports_a_valid_bound(backend):
    """Every phase cut short by the clock: the bound stays below the solution, no 'optimal'."""
    inst = uniform(200, 3, n_robots=4)
    res = make("milp", backend=backend).solve(inst, seed=0, time_limit=0.8)
    assert res.solution is not None
    assert res.lower_bound is not None and res.lower_bound <= res.total_cost
    if res.status is Status.OPTIMAL:  # only if the bound really closed the gap
        assert res.total_cost - res.lower_bound <= 1e-6 * res.total_cost


def _wrong_cuts(self, x):
    """An invalid lazy cut: 'all sites need two robots', false for a one-robot instance."""
    return [self.boundary(self.sites, 4.0, name="budget")]


@pytest.mark.parametrize("backend", ["scip", "cbc", "highs"])
def test_invalid_cut_with_a_solution_in_hand_raises(monkeypatch, backend):
    """A wrong cut excludes the validated warm start: the solver must raise, never turn the
    contradiction into 'infeasible' or into a proof that the warm start is optimal."""
    from mrta_opt.solvers import milp

    inst = uniform(20, 1, n_robots=1)
    # Held-Karp proves this tour's warm start optimal, and then no MIP runs: bound it by 0
    monkeypatch.setattr(milp, "held_karp_bound", lambda *a, **k: 0.0)
    monkeypatch.setattr(TwoIndex, "lazy_cuts", _wrong_cuts)
    with pytest.raises(InternalError, match="validated solution"):
        make("milp", dp_sites=0, backend=backend, root_cuts=0).solve(inst, seed=0, time_limit=20)


def test_infeasible_verdict_with_a_solution_in_hand_raises(monkeypatch):
    """SCIP saying infeasible while a validated solution exists is a bug, not a verdict."""
    from mrta_opt.solvers import milp

    inst = uniform(20, 1, n_robots=1)
    monkeypatch.setattr(milp, "held_karp_bound", lambda *a, **k: 0.0)  # as above
    monkeypatch.setattr(milp.MilpSolver, "_valid", lambda self, rows: rows)  # let it through
    monkeypatch.setattr(TwoIndex, "lazy_cuts", _wrong_cuts)
    with pytest.raises(InternalError, match="infeasible"):
        make("milp", dp_sites=0, backend="scip", root_cuts=0).solve(inst, seed=0, time_limit=20)


def test_bound_above_the_solution_fails_finalize():
    inst = Instance(cost=np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0.0]]), n_robots=1)
    sol = Solution.from_indices(inst, [[1, 2]])
    with pytest.raises(InternalError, match="lower bound"):
        finalize(inst, Result(sol, Status.OPTIMAL, lower_bound=3.5, solver="x"))


def test_unreachable_sites_go_through_other_sites():
    """EUC_2D rounding: site 3 is 3 from the depot directly but 1 + 1 via site 2."""
    coords = np.array([[0, 0], [1.45, 0], [2.9, 0], [1.45, 0.01]])
    d = np.hypot(*(coords[:, None] - coords[None]).transpose(2, 0, 1))
    inst = Instance(cost=np.floor(d + 0.5), coords=coords, n_robots=1, budgets=5)
    assert inst.cost[0, 2] == 3 and inst.cost[0, 1] + inst.cost[1, 2] == 2
    assert inst.unreachable_sites().size == 0
    np.testing.assert_allclose(inst.depot_trip_lengths(), [2, 4, 2])


def test_shortest_lengths_keep_zero_costs():
    """scipy reads a dense zero as a missing edge; the instance's shortest paths do not."""
    inst = Instance(cost=np.array([[0, 0, 5], [0, 0, 9], [5, 9, 0.0]]), n_robots=1)
    np.testing.assert_allclose(inst.shortest_lengths, [[0, 0, 5], [0, 0, 5], [5, 5, 0]])


def test_one_budget_rule_everywhere():
    """The validator, the metrics and the solvers share Instance.budget_limits."""
    from mrta_opt.metrics import evaluate
    from mrta_opt.solution import problems

    inst = Instance(
        cost=np.array([[0, 250, 250], [250, 0, 1], [250, 1, 0.0]]), n_robots=1, budgets=501 - 5e-4
    )
    sol = Solution.from_indices(inst, [[1, 2]])  # length 501: 5e-4 over
    assert problems(inst, sol) and not evaluate(inst, sol).budget_feasible
    assert not inst.fits(501.0, 0) and inst.fits(501 - 5e-4, 0)
    assert inst.budget_limits[0] == pytest.approx(501 - 5e-4, abs=1e-6)
