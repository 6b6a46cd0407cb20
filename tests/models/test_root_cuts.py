"""The root LP of the two-index model: blossom cuts, the core LP, the duals' bound and fixing."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from bruteforce import brute_force, random_instance
from helpers import euclidean, uniform

from mrta_opt.models import TwoIndex
from mrta_opt.result import Status
from mrta_opt.solvers import make
from mrta_opt.solvers.milp import _Cbc, _CoreLP, dual_fixing, lagrangian


def every_plan(form: TwoIndex):
    """``x`` of every plan: each site once, ``m`` routes (fewer with idle robots allowed)."""
    sites, m = [int(v) for v in form.sites], form.m
    counts = range(1, m + 1) if form.instance.allow_idle else [m]
    for order in itertools.permutations(sites):
        for k in counts:
            for cut in itertools.combinations(range(1, len(sites)), k - 1):
                bounds = [0, *cut, len(sites)]
                yield form.encode([order[a:b] for a, b in itertools.pairwise(bounds)])


def root_rounds(form: TwoIndex, rounds: int = 30):
    """LP points of a cut loop over the whole model (GLOP) and the cuts each round found."""
    lp = _Cbc(form.model, 0.0, lp=True)
    for _ in range(rounds):
        out = lp.solve(60)
        assert out.kind == "optimal"
        found = form.fractional_cuts(out.x)
        yield out, found
        if not found:
            return
        form.model.rows.extend(found)
        lp.add_rows(found)


def test_a_blossom_of_two_triangles_by_hand():
    """Sites 1-2-3 a triangle of halves with teeth 1-4, 2-5 and 3-depot at 1; 4-5 at 1/2 and
    4, 5 to the depot at 1/2. Every degree is 2 and every subtour row holds, but
    x(E(H)) + x(T) = 1.5 + 3 exceeds |H| + 1 = 4: the blossom is violated by 1/2."""
    xy = [(0, 0), (10, 10), (12, 10), (11, 5), (10, 20), (12, 20)]
    form = TwoIndex(euclidean(xy, n_robots=1))
    x = np.zeros(form.model.n_vars)
    for a, b, v in [(1, 2, 0.5), (2, 3, 0.5), (1, 3, 0.5), (1, 4, 1), (2, 5, 1), (4, 5, 0.5)]:
        x[form.eidx[a, b]] = v
    for j, v in [(3, 1.0), (4, 0.5), (5, 0.5)]:
        x[form.eidx[0, j]] = v
    assert all(r.violation(x) < 1e-12 for r in form.model.rows)  # degree rows hold
    assert not [r for r in form.fractional_cuts(x) if r.name != "blossom"]  # no subtour cut
    # the handle {1, 2, 3}, and {depot, 4, 5} (the same cut seen from the other side)
    rows = form.blossom_cuts(x)
    assert len(rows) == 2
    assert [r.violation(x) for r in rows] == pytest.approx([0.5, 0.5])
    inside = {form.eidx[1, 2], form.eidx[2, 3], form.eidx[1, 3]}
    teeth = {form.eidx[1, 4], form.eidx[2, 5], form.eidx[0, 3]}
    row = next(r for r in rows if inside <= set(r.index.tolist()))
    assert row.hi == 4.0 and (row.coef == 1).all()
    assert set(row.index.tolist()) == inside | teeth | {form.yidx[j] for j in (1, 2, 3)}
    plans = list(every_plan(form))
    assert len(plans) == math.factorial(5)
    assert all(r.activity(p) <= r.hi + 1e-9 for p in plans for r in rows)


@pytest.mark.parametrize("seed", range(24))
def test_every_cut_of_the_root_loop_holds_for_every_plan(seed):
    """Blossoms and subtour cuts found on the LP points of tiny random instances (budgets
    binding or not, idle robots or not, explicit matrices) exclude no plan at all."""
    inst = random_instance(seed)
    if inst.n_sites > 6:
        inst = random_instance(seed + 1000)
    if inst.n_sites > 6 or inst.budgets.min() < np.inf:
        # budget cuts are not about every plan; a loose copy keeps the instance's costs
        inst = type(inst)(cost=inst.cost, n_robots=inst.n_robots, allow_idle=inst.allow_idle)
        if inst.n_sites > 6:
            pytest.skip("six sites at most: the plans are enumerated")
    form = TwoIndex(inst)
    plans = np.array(list(every_plan(form)))
    cuts = [r for _, found in root_rounds(form) for r in found]
    for r in cuts:
        act = plans[:, r.index] @ r.coef
        assert (act >= r.lo - 1e-9).all() and (act <= r.hi + 1e-9).all(), r.name


def test_blossoms_raise_the_root_bound():
    """On 60 uniform sites and 3 robots the blossoms close part of the subtour LP's gap."""
    inst = uniform(60, seed=3, n_robots=3)
    plain = TwoIndex(inst)
    plain.blossom_cuts = lambda x, limit=50: []
    bounds = []
    for form in (plain, TwoIndex(inst)):
        *_, (out, _) = root_rounds(form, rounds=100)
        bounds.append(out.bound)
    optimum = make("milp", backend="scip").solve(inst, seed=0, time_limit=60)
    assert optimum.status is Status.OPTIMAL
    assert bounds[0] < bounds[1] <= optimum.total_cost + 1e-6


def test_the_duals_bound_holds_for_any_multipliers():
    """At GLOP's duals the bound is the LP optimum; at any other multipliers it is lower."""
    form = TwoIndex(uniform(15, seed=1, n_robots=2))
    *_, (out, _) = root_rounds(form)
    lp = _CoreLP(form.model, np.arange(form.model.n_vars))
    best = lp.solve(60)
    bound, d = lagrangian(form.model, form.model.rows, lp.duals())
    assert bound == pytest.approx(best.value, abs=1e-6)
    assert d[best.x < 1 - 1e-9].min() > -1e-7  # dual feasible: no column below 1 prices in
    rng = np.random.default_rng(0)
    for _ in range(20):
        y = lp.duals() + rng.normal(0, 5, len(form.model.rows))
        assert lagrangian(form.model, form.model.rows, y)[0] <= best.value + 1e-9


def test_the_core_lp_prices_in_every_column_it_needs():
    """The LP over ten neighbours a site, priced against all edges, is the full LP."""
    inst = uniform(80, seed=2, n_robots=4)
    form = TwoIndex(inst)
    core = _CoreLP(form.model, form.core(k=3))
    full = _Cbc(form.model, 0.0, lp=True)
    for _ in range(8):
        a, b = core.solve(60), full.solve(60)
        assert a.kind == b.kind == "optimal"
        assert a.bound == pytest.approx(b.value, abs=1e-6)
        assert a.value == pytest.approx(b.value, abs=1e-6)
        found = form.fractional_cuts(a.x)
        if not found:
            break
        form.model.rows.extend(found)
        core.add_rows(found)
        full.add_rows(found)
    assert core.active.sum() < 0.5 * form.model.n_vars


def test_fixing_never_fixes_what_a_cheaper_plan_uses():
    """Every plan that uses a fixed variable costs more than the cutoff: checked on every
    plan of a six-site instance."""
    inst = uniform(6, seed=5, n_robots=2)
    form = TwoIndex(inst)
    *_, (out, _) = root_rounds(form)
    lp = _CoreLP(form.model, np.arange(form.model.n_vars))
    lp.solve(60)
    best, _ = brute_force(inst)
    cutoff = best * (1 + 0.02)  # fix against a poor incumbent: some plans stay cheaper
    bound, fixed, floor = dual_fixing(form.model, form.model.rows, lp.duals(), cutoff)
    assert fixed.size and bound <= best + 1e-9 and floor > cutoff
    plans = np.array(list(every_plan(form)))
    costs = plans @ np.asarray(form.model.obj)
    uses = plans[:, fixed].sum(axis=1) > 0.5
    assert uses.any() and (costs[uses] >= floor - 1e-9).all()


@pytest.mark.parametrize(("n_sites", "budget"), [(22, None), (25, 330.0)])
@pytest.mark.parametrize("seed", range(3))
def test_fixing_and_cuts_keep_the_optimum(seed, n_sites, budget):
    """milp with its root cuts and reduced-cost fixing proves the same optimum as without
    either (``root_cuts=0``), with and without a binding budget; the fixing did fix."""
    inst = uniform(n_sites, seed=seed, n_robots=3, budgets=budget)
    events = []
    a = make("milp", backend="scip").solve(inst, seed=0, time_limit=60, progress=events.append)
    b = make("milp", backend="scip", root_cuts=0).solve(inst, seed=0, time_limit=60)
    assert a.status is b.status is Status.OPTIMAL, (a.message, b.message)
    assert a.total_cost == pytest.approx(b.total_cost, rel=1e-7)
    assert a.lower_bound == pytest.approx(b.lower_bound, rel=1e-6)
    fixed = [e["fixed"] for e in events if "fixed" in e]
    assert fixed and fixed[0] > 0


def test_scip_restarts_only_where_our_root_did_not_run(monkeypatch):
    """After our root (cut rounds, reduced-cost fixing) SCIP is told not to restart, which
    would repeat its presolve and root cut loop; without our root it keeps its default."""
    import mrta_opt.solvers.milp as milp

    built = []
    real = milp._backend

    def spy(*args, **kwargs):
        backend = real(*args, **kwargs)
        built.append(backend)
        return backend

    monkeypatch.setattr(milp, "_backend", spy)
    inst = uniform(22, seed=1, n_robots=3)
    for root_cuts in (50, 0):
        # a greedy warm start: the root does not prove it optimal, so the MIP runs after it
        solver = make("milp", backend="scip", root_cuts=root_cuts, warm_start="greedy")
        res = solver.solve(inst, seed=0, time_limit=60)
        assert res.status is Status.OPTIMAL
    rooted, plain = (b.parameters(10.0).gscip.int_params for b in built)
    assert rooted["presolving/maxrestarts"] == 0
    assert "presolving/maxrestarts" not in plain
