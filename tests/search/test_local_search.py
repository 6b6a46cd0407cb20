"""The shared local search: never worse, budgets kept, sites once, exact on asymmetric costs."""

from __future__ import annotations

import numpy as np
import pytest
from bruteforce import brute_force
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


# -- the objective model: robot-specific costs, task types, the makespan ----------------------

TYPES = ("A", "B", "C")


@st.composite
def featured_plans(draw):
    """A random instance with maybe robot-specific costs (speeds, or a matrix per robot,
    asymmetric), maybe task types, service times, either objective, and a feasible plan: every
    site on a robot that may serve it, budgets (if any) binding around the plan's routes."""
    n = draw(st.integers(2, 25))
    m = min(draw(st.integers(1, 4)), n)
    rng = np.random.default_rng(draw(st.integers(0, 2**16)))
    coords = np.vstack([[0.0, 0.0], rng.uniform(0, 100, (n, 2))])
    cost = np.hypot(*(coords[:, None] - coords[None]).transpose(2, 0, 1))
    if draw(st.booleans()):  # asymmetric, off the triangle inequality
        cost = cost * rng.choice([0.5, 1.0, 2.0], size=cost.shape)
    kw: dict = {}
    how = draw(st.sampled_from(["same", "speeds", "matrices"]))
    if how == "speeds":
        kw["robot_speeds"] = rng.choice([0.5, 1.0, 2.0], size=m)
    elif how == "matrices":
        kw["robot_costs"] = np.stack([cost * rng.uniform(0.5, 2.0, cost.shape) for _ in range(m)])
    if draw(st.booleans()) and m > 1:
        sensors = [frozenset(TYPES)] + [
            frozenset(rng.choice(TYPES, size=rng.integers(0, 3), replace=False))
            for _ in range(m - 1)
        ]
        kw["site_types"] = [frozenset()] + [
            frozenset(rng.choice(TYPES, size=rng.integers(0, 3), replace=False)) for _ in range(n)
        ]
        kw["robot_sensors"] = sensors
    if draw(st.booleans()):
        kw["service_times"] = rng.choice([0.0, 1.0, 5.0], size=n + 1)
    objective = draw(st.sampled_from(["sum", "makespan"]))
    inst = Instance(cost=cost, coords=coords, n_robots=m, objective=objective, **kw)
    routes: list[list[int]] = [[] for _ in range(m)]
    for v in rng.permutation(inst.sites):
        able = [k for k in range(m) if inst.may_serve(k, int(v))]
        routes[int(rng.choice(able))].append(int(v))
    for k in range(m):  # every robot a site where it can take one
        if routes[k]:
            continue
        for q in range(m):
            take = [v for v in routes[q] if inst.may_serve(k, v)]
            if len(routes[q]) > 1 and take:
                routes[q].remove(take[0])
                routes[k].append(take[0])
                break
    allow_idle = not all(routes) or draw(st.booleans())
    budgets = None
    if draw(st.booleans()):
        slack = draw(st.sampled_from([1.0, 1.02, 1.2]))
        budgets = [
            inst.route_length(r, k) * slack if r else draw(st.sampled_from([0.0, 50.0]))
            for k, r in enumerate(routes)
        ]
    return inst.replace(budgets=budgets, allow_idle=allow_idle), routes


def key(instance: Instance, routes) -> tuple[float, float]:
    return instance.objective.key(instance.route_costs(routes))


def no_worse(a, b, tol=1e-9) -> bool:
    """Key ``a`` is no worse than key ``b`` (lexicographically, up to rounding)."""
    if a[0] < b[0] - tol * max(1.0, b[0]):
        return True
    return a[0] <= b[0] + tol * max(1.0, b[0]) and a[1] <= b[1] + tol * max(1.0, b[1])


@settings(max_examples=60, deadline=None)
@given(case=featured_plans(), k=st.integers(1, 12))
def test_never_infeasible_never_worse_by_the_objective(case, k):
    inst, start = case
    check_valid(inst, start)  # the drawn plan is feasible: budgets, sensors, robots used
    ls = LocalSearch(inst, start, neighbours=k)
    ls.descend()
    out = ls.routes
    check_valid(inst, out)
    assert no_worse(key(inst, out), key(inst, start))
    # the kernels' route costs are the true ones, each in its robot's own costs
    assert ls.route_costs == pytest.approx(inst.route_costs(out), rel=1e-9, abs=1e-9)
    assert ls.key == pytest.approx(key(inst, out), rel=1e-9, abs=1e-9)
    best, trace = ls.perturb(30, seed=k, remove=5, temperature=(2.0, 0.0))
    check_valid(inst, ls.routes)  # the current (accepted) plan
    check_valid(inst, ls.best_routes())
    assert no_worse(key(inst, ls.best_routes()), key(inst, out))
    assert best == pytest.approx(key(inst, ls.best_routes())[0], rel=1e-9, abs=1e-9)
    assert np.all(np.diff(trace) <= 1e-9 * max(1.0, trace[0]))


def test_a_ruin_that_lengthens_a_route_off_the_triangle_inequality_is_undone():
    # found by the test above: asymmetric costs where leaving out a site lengthens a route;
    # the ruin had left route 0 at 198.4 over its budget of 166.2, and perturb accepted it
    cost = np.array([
        [0.0, 48.713, 91.744, 65.281, 77.986, 69.804, 32.552, 142.673],
        [23.863, 0.0, 146.013, 27.073, 48.385, 109.639, 22.607, 76.685],
        [105.121, 50.559, 0.0, 137.107, 43.076, 68.386, 39.333, 59.776],
        [70.175, 16.272, 126.095, 0.0, 71.962, 123.824, 35.273, 60.596],
        [91.792, 26.197, 94.286, 51.504, 0.0, 18.682, 56.898, 40.314],
        [134.296, 60.308, 63.539, 78.69, 36.853, 0.0, 40.793, 91.117],
        [105.538, 55.965, 78.131, 24.959, 65.307, 39.896, 0.0, 11.538],
        [102.651, 96.115, 62.294, 62.328, 24.977, 59.267, 5.042, 0.0],
    ])  # fmt: skip
    start = [[2, 1], [4], [6, 5, 7, 3]]
    budgets = np.array(Instance(cost=cost, n_robots=3).route_costs(start)) + 1e-6  # binding
    inst = Instance(cost=cost, n_robots=3, budgets=budgets, objective="makespan")
    assert inst.cost[0, 5] + inst.cost[5, 4] + inst.cost[4, 0] > budgets[0]  # a way to fail
    for seed in range(20):  # 11 of these 20 ended over a budget before the fix
        ls = LocalSearch(inst, [list(r) for r in start], neighbours=2)
        ls.descend()
        ls.perturb(30, seed=seed, remove=5, temperature=(2.0, 0.0))
        check_valid(inst, ls.routes)
        check_valid(inst, ls.best_routes())


def test_makespan_descent_takes_work_off_the_longest_route():
    base = uniform(40, 4, n_robots=4, allow_idle=True, objective="makespan")
    sites = [int(v) for v in base.sites]
    start = [sites, [], [], []]  # one robot does everything
    ls = LocalSearch(base, start)
    ls.descend()
    out = ls.routes
    check_valid(base, out)
    assert all(out)  # every robot now takes a share
    longest = max(base.route_costs(out))
    assert longest < 0.6 * base.route_cost(sites, 0)
    # the min-sum descent from the same start leaves the work to few robots
    total = LocalSearch(base.with_objective("sum"), start)
    total.descend()
    assert max(base.route_costs(total.routes)) > longest


def test_makespan_perturbation_balances_further():
    inst = uniform(60, 2, n_robots=3, objective="makespan")
    start = random_routes(inst, 2)
    ls = LocalSearch(inst, start)
    ls.descend()
    local = ls.key
    best, _ = ls.perturb(300, seed=1, remove=8, temperature=(5.0, 0.0))
    assert best <= local[0] + 1e-9
    check_valid(inst, ls.best_routes())
    costs = inst.route_costs(ls.best_routes())
    assert max(costs) == pytest.approx(best)
    assert max(costs) - min(costs) < 0.25 * max(costs)  # the routes end close in length


def test_robot_costs_price_a_moved_stretch_in_its_new_robot():
    # robot 1 is four times as fast: for the makespan it takes most of the sites
    base = uniform(30, 6, n_robots=2)
    inst = Instance(
        cost=base.cost, coords=base.coords, n_robots=2, robot_speeds=[1.0, 4.0],
        objective="makespan",
    )  # fmt: skip
    start = random_routes(inst, 6)
    ls = LocalSearch(inst, start)
    ls.descend()
    ls.perturb(200, seed=0, remove=6)
    out = ls.best_routes()
    check_valid(inst, out)
    assert ls.route_costs == pytest.approx(inst.route_costs(ls.routes))
    assert len(out[1]) > len(out[0])
    costs = inst.route_costs(out)
    assert max(costs) <= max(inst.route_costs(start))


def test_task_types_keep_sites_with_capable_robots():
    base = uniform(30, 8, n_robots=3)
    types = [frozenset()] + [frozenset({"A" if v % 3 else "B"}) for v in range(1, 31)]
    inst = Instance(
        cost=base.cost, coords=base.coords, n_robots=3, site_types=types,
        robot_sensors=[{"A"}, {"A", "B"}, {"B"}],
    )  # fmt: skip
    rng = np.random.default_rng(8)
    start: list[list[int]] = [[], [], []]
    for v in rng.permutation(inst.sites):
        start[int(rng.choice([k for k in range(3) if inst.may_serve(k, int(v))]))].append(int(v))
    free = local_search(base, start)  # without types: B sites go to robot 0, A sites to 2
    with pytest.raises(Exception, match="sensors"):
        check_valid(inst, free)
    ls = LocalSearch(inst, start)
    ls.descend()
    ls.perturb(100, seed=3, remove=6)
    for routes in (ls.routes, ls.best_routes()):
        check_valid(inst, routes)
    assert total(inst, ls.best_routes()) < total(inst, start)


def test_perturbation_changes_which_sites_travel_alone():
    """With every robot used, a robot serving one site can trade it: a ruin may empty its route,
    which then takes the site that costs least there. Started with the two sites farthest from
    the depot alone (the worst robots to keep a singleton), 300 rounds reach the brute-force
    optimum on each of these 8-site, 3-robot instances (they missed 2 of the 40 while a ruin
    kept the last site of a route)."""
    for seed in range(40):
        inst = uniform(8, seed, n_robots=3)
        far = sorted(inst.sites, key=lambda v: -inst.cost[inst.depot, v])
        start = [[far[0]], [far[1]], [v for v in inst.sites if v not in far[:2]]]
        ls = LocalSearch(inst, start)
        ls.descend()
        best, _ = ls.perturb(300, seed=0, remove=4)
        check_valid(inst, ls.best_routes())
        check_valid(inst, ls.routes)
        assert best == pytest.approx(brute_force(inst)[0], abs=1e-6), seed


def _run(inst: Instance, start, sym: bool | None):
    ls = LocalSearch(inst, start, neighbours=8)
    if sym is not None:
        ls.cfg = (ls.cfg[0], ls.cfg[1], sym)
    ls.descend()
    best, trace = ls.perturb(60, seed=3, remove=6, temperature=(0.5, 0.0))
    return ls.best_routes(), ls.routes, best, trace.tolist()


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(4, 40),
    m=st.integers(1, 4),
    seed=st.integers(0, 10_000),
    slack=st.floats(1.0, 2.0),
    rounded=st.booleans(),
    idle=st.booleans(),
)
def test_the_descent_bound_skips_no_move_it_would_take(n, m, seed, slack, rounded, idle):
    # with one symmetric matrix the descent skips the 2-opt(*) moves whose bound (the new edge
    # minus the edges removed at its ends) cannot win: the search must take the same moves as
    # with every move priced, on Euclidean and on rounded (TSPLIB nint) costs, with budgets
    inst = uniform(n, seed, n_robots=min(m, n))
    if rounded:
        inst = Instance(cost=np.rint(inst.cost), coords=inst.coords, n_robots=inst.n_robots)
    start = random_routes(inst, seed)
    inst = inst.with_fleet(budget=max(inst.route_length(r) for r in start) * slack, allow_idle=idle)
    assert LocalSearch(inst, start).cfg[2]  # one symmetric matrix: the bound is used
    assert _run(inst, start, None) == _run(inst, start, False)


def test_the_descent_bound_is_off_where_it_would_not_hold():
    # robots at their own speeds price a moved stretch in its new robot's costs, and an
    # asymmetric matrix prices a reversed one apart: the bound needs one symmetric matrix
    inst = uniform(12, 1, n_robots=2)
    start = random_routes(inst, 1)
    assert LocalSearch(inst, start).cfg[2]
    speeds = Instance(cost=inst.cost, coords=inst.coords, n_robots=2, robot_speeds=[1.0, 2.0])
    assert not LocalSearch(speeds, start).cfg[2]
    asym = Instance(cost=inst.cost + np.triu(np.ones_like(inst.cost), 1), n_robots=2)
    assert not LocalSearch(asym, start).cfg[2]
    makespan = inst.with_objective("makespan")
    ls = LocalSearch(makespan, start)  # the bound is compiled out for the makespan (tv)
    ls.descend()
    check_valid(makespan, ls.routes)
