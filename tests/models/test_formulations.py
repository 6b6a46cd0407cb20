"""Both formulations against brute-force enumeration on tiny random instances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from bruteforce import brute_force, random_instance

from mrta_opt.instance import Instance
from mrta_opt.models import ThreeIndex, TwoIndex
from mrta_opt.result import Status
from mrta_opt.solvers import make

SEEDS = list(range(56))


@pytest.mark.parametrize("seed", SEEDS)
def test_formulations_match_brute_force(seed):
    inst = random_instance(seed)
    best, _ = brute_force(inst)
    for formulation in ("two_index", "three_index"):
        res = make(
            "milp", dp_sites=0, formulation=formulation, backend="scip", warm_start=None
        ).solve(inst)
        if math.isinf(best):
            assert res.status is Status.INFEASIBLE, (formulation, res.status)
        else:
            assert res.status is Status.OPTIMAL, (formulation, res.status, res.message)
            assert res.total_cost == pytest.approx(best, rel=1e-7, abs=1e-7), formulation
            assert res.lower_bound == pytest.approx(best, rel=1e-6, abs=1e-6)


def test_seeds_cover_the_cases():
    insts = [random_instance(s) for s in SEEDS]
    assert {i.n_robots for i in insts} == {1, 2, 3}
    assert any(i.allow_idle for i in insts) and not all(i.allow_idle for i in insts)
    assert any(i.coords is None for i in insts) and any(i.coords is not None for i in insts)
    binding = [i for i in insts if np.isfinite(i.budgets).all()]
    assert binding and any(not np.isfinite(i.budgets).all() for i in insts)
    # budgets that bind: the unbudgeted optimum is infeasible or more expensive
    bind_count = 0
    for inst in binding:
        free = brute_force(inst.with_fleet(budget=math.inf))[0]
        if brute_force(inst)[0] > free + 1e-9:
            bind_count += 1
    assert bind_count >= 5


def test_two_index_rejects_what_it_cannot_model():
    c = np.array([[0, 1, 2], [3, 0, 1], [2, 1, 0]], float)
    with pytest.raises(ValueError, match="symmetric"):
        TwoIndex(Instance(cost=c))
    sym = np.array([[0, 1, 2], [1, 0, 1], [2, 1, 0]], float)
    with pytest.raises(ValueError, match="one budget"):
        TwoIndex(Instance(cost=sym, n_robots=2, budgets=[10, 20]))


def test_heterogeneous_and_asymmetric_with_three_index():
    rng = np.random.default_rng(7)
    for trial in range(4):
        n = 6
        cost = rng.integers(1, 50, size=(n + 1, n + 1)).astype(float)
        np.fill_diagonal(cost, 0)
        budgets = [float(cost[0].max() + cost[:, 0].max()) * (1 + trial), 400.0]
        inst = Instance(cost=cost, n_robots=2, budgets=budgets, allow_idle=bool(trial % 2))
        best, _ = brute_force(inst)
        res = make("milp", dp_sites=0, warm_start=None).solve(inst)  # auto picks three_index
        if math.isinf(best):
            assert res.status is Status.INFEASIBLE
        else:
            assert res.status is Status.OPTIMAL
            assert res.total_cost == pytest.approx(best)


def test_encode_roundtrip():
    inst = random_instance(4)
    routes = brute_force(inst)[1]
    for form in (TwoIndex(inst), ThreeIndex(inst)):
        x = form.encode(routes)
        assert form.model.objective(x) == pytest.approx(sum(inst.route_cost(r) for r in routes))
        for row in form.model.rows:
            assert row.violation(x) <= 1e-9, row.name
        assert not form.lazy_cuts(x)
        got = form.routes(x)
        assert sorted(map(sorted, filter(None, got))) == sorted(map(sorted, filter(None, routes)))
