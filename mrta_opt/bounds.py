"""Cheap lower bounds on the optimal total cost, for instances too large to prove.

:func:`lower_bound` solves the LP relaxation of the two-index formulation (depot degree ``2m``,
or ``2..2m`` with idle robots allowed) with GLOP, adding subtour cuts ``x(δ(S)) >= 2`` found by
connected components and depot minimum cuts, and budget cuts ``x(δ(S)) >= 4`` for small site sets
one robot cannot serve, round after round until none is violated or time runs out. Every
completed LP is a valid bound: the cuts only remove points that are not solutions.

Asymmetric costs are bounded through the symmetric matrix ``min(c_ij, c_ji)``; robots with
different budgets through the largest budget. Both relax the problem, so the bound stays valid.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .instance import Instance
from .models import TwoIndex


def relaxed_instance(instance: Instance) -> Instance:
    """A symmetric, equal-budget relaxation of ``instance`` (itself when already so)."""
    inst = instance
    if not inst.symmetric or not np.allclose(inst.length, inst.length.T, atol=1e-9):
        cost = np.minimum(inst.cost, inst.cost.T)
        inst = dataclasses.replace(inst, cost=cost)
    if np.unique(inst.budgets).size != 1:
        inst = inst.with_fleet(budget=float(inst.budgets.max()))
    return inst


def lower_bound(instance: Instance, time_limit: float = 10.0, rounds: int = 200) -> float:
    """A proven lower bound on the optimal total cost of ``instance``.

    Parameters
    ----------
    instance
        Any instance.
    time_limit
        Seconds to spend on cut rounds; the bound of the last finished LP is returned.
    rounds
        Most cut rounds.
    """
    from ortools.linear_solver import pywraplp

    start = time.perf_counter()
    inst = relaxed_instance(instance)
    form = TwoIndex(inst)
    model = form.model
    solver = pywraplp.Solver.CreateSolver("GLOP")
    inf = solver.infinity()
    xs = [solver.NumVar(lb, ub, "") for lb, ub in zip(model.lb, model.ub, strict=True)]
    obj = solver.Objective()
    for v, c in zip(xs, model.obj, strict=True):
        obj.SetCoefficient(v, float(c))
    obj.SetMinimization()

    def add(rows) -> None:
        for r in rows:
            ct = solver.RowConstraint(-inf if r.lo == -np.inf else r.lo,
                                      inf if r.hi == np.inf else r.hi, "")
            for i, c in zip(r.index.tolist(), r.coef.tolist(), strict=True):
                ct.SetCoefficient(xs[i], ct.GetCoefficient(xs[i]) + c)

    add(model.rows)
    bound = 0.0
    for _ in range(rounds):
        left = time_limit - (time.perf_counter() - start)
        if left <= 0:
            break
        solver.SetTimeLimit(max(1, int(left * 1000)))
        if solver.Solve() != pywraplp.Solver.OPTIMAL:
            break
        bound = max(bound, obj.Value())
        x = np.array([v.solution_value() for v in xs])
        found = form.fractional_cuts(x, limit=100)
        if not found:
            break
        add(found)
    if np.all(instance.cost == np.round(instance.cost)):
        bound = math.ceil(bound - 1e-6)
    return float(bound)
