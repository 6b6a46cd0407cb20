"""The shared local search: never worse, budgets kept, sites once, exact on asymmetric costs."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import uniform
from hypothesis import given, settings
from hypothesis import strategies as st

from mrta_opt.instance import Instance
from mrta_opt.search import LocalSearch, local_search, neighbour_lists
from mrta_opt.solution import Solution, validate


def random_routes(instance: Instance, seed: int) -> list[list[int]]:
    """Sites dealt at random to the robots, every robot at least one."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(instance.sites)
    cuts = np.sort(rng.choice(np.arange(1, len(perm)), instance.n_robots - 1, replace=False))
    return [[int(v) for v in part] for part in np.split(perm, cuts)]


def total(instance: Instance, routes) -> float:
    return sum(instance.route_cost(r) for r in routes)


def check_valid(instance: Instance, routes) -> None:
    validate(instance, Solution.from_indices(instance, routes))


@settings(max_examples=30, deadline=None)
@given(
    n=st.integers(3, 30),
    m=st.integers(1, 4),
    seed=st.integers(0, 10_000),
    slack=st.floats(1.0, 1.5),
    k=st.integers(1, 20),
)
def test_never_worse_budgets_kept_sites_once(n, m, seed, slack, k):
    m = min(m, n)
    base = uniform(n, seed, n_robots=m)
    start = random_routes(base, seed)
    # budgets binding: each robot's budget is its start length times slack (feasible start)
    budgets = [base.route_length(r) * slack for r in start]
    inst = base.with_fleet(budget=budgets)
    out = local_search(inst, start, neighbours=k)
    check_valid(inst, out)  # every site once, no idle robot, every route within its budget
    assert total(inst, out) <= total(inst, start) + 1e-9


@pytest.mark.parametrize("seed", range(5))
def test_asymmetric_costs_are_priced_exactly(seed):
    rng = np.random.default_rng(seed)
    cost = rng.uniform(1, 100, (25, 25))
    inst = Instance(cost=cost, n_robots=3, budgets=None)
    start = random_routes(inst, seed)
    ls = LocalSearch(inst, start, neighbours=8)
    assert ls.descend() > 0
    out = ls.routes
    check_valid(inst, out)
    assert ls.total_cost == pytest.approx(total(inst, out))  # kernel's cost = true cost
    assert total(inst, out) < total(inst, start)


def test_service_times_count_against_budgets():
    base = uniform(20, 3, n_robots=2)
    inst = Instance(cost=base.cost, coords=base.coords, n_robots=2, service_times=np.full(21, 5.0))
    start = random_routes(inst, 3)
    budgets = [inst.route_length(r) for r in start]  # tight: service included
    inst = Instance(
        cost=base.cost,
        coords=base.coords,
        n_robots=2,
        service_times=np.full(21, 5.0),
        budgets=budgets,
    )
    out = local_search(inst, start)
    check_valid(inst, out)
    assert all(inst.route_length(r) <= b + 1e-9 for r, b in zip(out, budgets, strict=True))


def test_idle_robots_only_when_allowed():
    inst = uniform(12, 1, n_robots=3)  # no budget: one tour is cheapest, others want to empty
    start = random_routes(inst, 1)
    kept = local_search(inst, start)
    assert all(kept)
    free = local_search(inst.with_fleet(allow_idle=True), start)
    check_valid(inst.with_fleet(allow_idle=True), free)
    assert total(inst, free) <= total(inst, kept) + 1e-9


def test_neighbour_lists_are_the_nearest_sites():
    inst = uniform(30, 2, n_robots=2)
    nbr = neighbour_lists(inst, 5)
    for u in range(inst.n_nodes):
        others = [v for v in inst.sites if v != u]
        want = sorted(others, key=lambda v: inst.cost[u, v])[:5]
        assert inst.cost[u, nbr[u]] == pytest.approx(inst.cost[u, want])
    assert neighbour_lists(uniform(3, 0), 10).shape == (4, 3)


def test_perturbation_is_seeded_and_keeps_the_best():
    inst = uniform(40, 5, n_robots=3, budgets=300)
    start = random_routes(uniform(40, 5, n_robots=3), 5)
    inst = inst.with_fleet(budget=[max(300, inst.route_length(r)) for r in start])
    runs = []
    for _ in range(2):
        ls = LocalSearch(inst, start)
        ls.descend()
        local = ls.total_cost
        best, trace = ls.perturb(200, seed=11, remove=6, temperature=(1.0, 0.0))
        assert best <= local + 1e-9 and np.all(np.diff(trace) <= 1e-12)
        assert best == pytest.approx(total(inst, ls.best_routes()))
        check_valid(inst, ls.best_routes())
        check_valid(inst, ls.routes)  # the current (accepted) solution is valid too
        runs.append(ls.best_routes())
    assert runs[0] == runs[1]


def test_two_opt_star_joins_two_crossed_routes():
    # two robots whose routes cross: the only improving move is a tail exchange
    c = np.array([[0, 0], [1, 2], [3, 0], [3, 2], [1, 0]], float)
    inst = Instance(cost=np.hypot(*(c[:, None] - c[None]).transpose(2, 0, 1)), coords=c, n_robots=2)
    start = [[1, 2], [4, 3]]
    out = local_search(inst, start)
    check_valid(inst, out)
    assert total(inst, out) < total(inst, start) - 1e-6
