"""Prins' split: optimal against brute force over all cut points, budgets, fleet, idle robots,
for both objectives, robots of their own (speeds, cost matrices) and task types."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from helpers import euclidean, fleet_instance, uniform
from hypothesis import given, settings
from hypothesis import strategies as st

from mrta_opt.instance import Instance
from mrta_opt.objective import Objective
from mrta_opt.search import split as split_module
from mrta_opt.search.split import TIE, giant_tour, split


def brute_force(inst, tour):
    """Cheapest cut of ``tour`` into consecutive routes for robots in order: robot k takes the
    k-th piece, idle robots (when allowed) last, or anywhere where budgets differ."""
    n, m = len(tour), inst.n_robots
    best, best_routes = np.inf, []
    counts = range(1, m + 1) if inst.allow_idle else [m]
    anywhere = np.unique(inst.budgets).size > 1
    for k in counts:
        robot_sets = itertools.combinations(range(m), k) if anywhere else [range(k)]
        for used, cuts in itertools.product(robot_sets, itertools.combinations(range(1, n), k - 1)):
            b = [0, *cuts, n]
            routes = [[] for _ in range(m)]
            for q, robot in enumerate(used):
                routes[robot] = list(tour[b[q] : b[q + 1]])
            if all(inst.route_length(r) <= inst.budgets[q] for q, r in enumerate(routes)):
                c = sum(inst.route_cost(r) for r in routes)
                if c < best:
                    best, best_routes = c, routes
    return best, best_routes


@pytest.mark.parametrize("seed", range(25))
def test_split_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    budgets = [None, 260, [300, 220, 260]][seed % 3]
    inst = uniform(9, seed, n_robots=3, budgets=budgets, allow_idle=seed % 4 == 0)
    tour = rng.permutation(inst.sites)
    value, routes = split(inst, tour)
    expected, _ = brute_force(inst, tour)
    if np.isinf(expected):
        assert np.isinf(value) and routes == []
        return
    assert value == pytest.approx(expected)
    assert len(routes) == 3
    assert giant_tour(routes).tolist() == tour.tolist()  # pieces in tour order
    assert sum(inst.route_cost(r) for r in routes) == pytest.approx(value)
    assert all(inst.route_length(r) <= inst.budgets[k] + 1e-9 for k, r in enumerate(routes))
    if not inst.allow_idle:
        assert all(routes)


def test_split_cuts_a_line_at_the_depot():
    # sites at x = -2, -1, 1, 2 around a depot at 0: the tour -2 -1 1 2 is cut between -1 and 1
    inst = euclidean([[0, 0], [-2, 0], [-1, 0], [1, 0], [2, 0]], n_robots=2)
    value, routes = split(inst, np.array([1, 2, 3, 4]))
    assert routes == [[1, 2], [3, 4]] and value == pytest.approx(8.0)


def test_split_respects_service_times_in_budgets():
    # route length counts service time: both sites on one robot would need 2 + 2 + 2 * 5 > 10
    inst = euclidean([[0, 0], [1, 0], [-1, 0]], n_robots=1, budgets=10, service_times=[0, 5, 5])
    value, routes = split(inst, np.array([1, 2]))
    assert np.isinf(value) and routes == []


def test_every_robot_gets_a_site_unless_idle_allowed():
    inst = euclidean([[0, 0], [1, 0], [1.1, 0]], n_robots=2)
    _, routes = split(inst, np.array([1, 2]))
    assert routes == [[1], [2]]
    _, routes = split(inst.with_fleet(allow_idle=True), np.array([1, 2]))
    assert routes == [[1, 2], []]


def test_no_feasible_split_is_infinite():
    inst = euclidean([[0, 0], [10, 0], [-10, 0], [0, 10]], n_robots=2, budgets=21)
    value, routes = split(inst, np.array([1, 2, 3]))
    assert np.isinf(value) and routes == []


def test_default_split_is_exact_without_the_triangle_inequality():
    # an explicit matrix where the way home from site 2 (1) is shorter than from site 1 (5):
    # route [1] is 10 long, over the budget 8, but route [1, 2] is 5 + 1 + 1 = 7 and fits
    cost = np.array([[0, 5, 5], [5, 0, 1], [1, 1, 0.0]])
    inst = Instance(cost=cost, n_robots=1, budgets=8)
    assert split(inst, np.array([1, 2])) == (7.0, [[1, 2]])


# -- robots of their own, task types, makespan: brute force over every cut and idle robot --------
def fleet_brute_force(inst: Instance, tour, penalty: float = math.inf, idle_last: bool = False):
    """The best key ``(value, total)`` over every cut of ``tour`` into pieces for robots in
    increasing order (idle robots anywhere when allowed, or only last with ``idle_last``), with
    route values cost + ``penalty`` x budget excess. ``None`` when no cut fits."""
    n, m = len(tour), inst.n_robots
    counts = range(0, m + 1) if inst.allow_idle else [m]
    keys = []
    for r in counts:
        if r > n or (r == 0 and n):
            continue
        robot_sets = [tuple(range(r))] if idle_last else itertools.combinations(range(m), r)
        for used in robot_sets:
            for cuts in itertools.combinations(range(1, n), r - 1):
                b = [0, *cuts, n]
                routes = [[] for _ in range(m)]
                for q, k in enumerate(used):
                    routes[k] = [int(v) for v in tour[b[q] : b[q + 1]]]
                if not all(inst.may_serve(k, v) for k, route in enumerate(routes) for v in route):
                    continue
                values = []
                for k, route in enumerate(routes):
                    over = max(0.0, inst.route_length(route, k) - inst.budget_limits[k])
                    if over > 0 and math.isinf(penalty):
                        break
                    values.append(inst.route_cost(route, k) + (penalty * over if over else 0.0))
                else:
                    keys.append(inst.objective.key(values))
    if not keys:
        return None
    best = min(k[0] for k in keys)  # longest routes within the split's TIE count as equal
    return best, min(k[1] for k in keys if k[0] <= best + TIE * max(1.0, abs(best)))


def typed_tour(inst: Instance, rng: np.random.Generator) -> np.ndarray:
    """A random permutation, or half the time sites grouped by a random robot that may serve
    them, in robot order (a tour that task types do not rule out)."""
    tour = rng.permutation(inst.sites)
    if rng.random() < 0.5:
        return tour
    robot = [rng.choice([k for k in range(inst.n_robots) if inst.may_serve(k, v)]) for v in tour]
    return tour[np.argsort(robot, kind="stable")]


def idle_last(inst: Instance) -> bool:
    """Whether the split leaves idle robots last: on the default instance with one budget."""
    default = inst.objective is Objective.SUM and not inst.robot_specific and inst.allowed is None
    return default and np.unique(inst.budget_limits).size == 1


def check_split(inst: Instance, tour: np.ndarray, penalty: float = math.inf) -> None:
    expected = fleet_brute_force(inst, tour, penalty, idle_last=idle_last(inst))
    value, routes = split(inst, tour, penalty=penalty)
    if expected is None:
        assert math.isinf(value) and routes == []
        return
    assert len(routes) == inst.n_robots
    assert giant_tour(routes).tolist() == tour.tolist()  # pieces in tour order
    assert inst.allow_idle or all(routes)
    assert all(inst.may_serve(k, v) for k, route in enumerate(routes) for v in route)
    values = []
    for k, route in enumerate(routes):
        over = max(0.0, inst.route_length(route, k) - inst.budget_limits[k])
        assert over == 0 or math.isfinite(penalty)
        values.append(inst.route_cost(route, k) + (penalty * over if over else 0.0))
    key = inst.objective.key(values)
    assert value == pytest.approx(expected[0], rel=1e-9, abs=1e-9)
    assert key[0] == pytest.approx(expected[0], rel=1e-9, abs=1e-9)
    assert key[1] == pytest.approx(expected[1], rel=1e-9, abs=1e-9)


COMBINATIONS = list(
    itertools.product(["sum", "makespan"], ["identical", "speeds", "matrices"], [False, True])
)


def test_min_max_split_keeps_a_tie_lost_to_rounding():
    # found by hypothesis: one robot alone serves all five sites with a longest route of
    # 240.00000000000003, the other split's longest is 240.0 but its total 426.67; in exact
    # numbers both longest routes are 240, so the tie-break (the total, 240) must decide
    inst = fleet_instance(334, "makespan", "speeds", False)
    tour = np.array([4, 1, 3, 2, 5])
    value, routes = split(inst, tour)
    assert value == pytest.approx(240.0)
    assert routes == [[4, 1, 3, 2, 5], []]
    check_split(inst, tour)


@pytest.mark.parametrize(("objective", "costs", "types"), COMBINATIONS)
@pytest.mark.parametrize("seed", range(12))
def test_split_equals_brute_force_for_every_objective_and_fleet(objective, costs, types, seed):
    inst = fleet_instance(seed, objective, costs, types)
    rng = np.random.default_rng(seed + 100)
    for _ in range(3):
        check_split(inst, typed_tour(inst, rng))


@pytest.mark.parametrize(("objective", "costs", "types"), COMBINATIONS)
def test_penalised_split_equals_brute_force(objective, costs, types):
    for seed in range(6):
        inst = fleet_instance(seed, objective, costs, types)
        rng = np.random.default_rng(seed + 200)
        check_split(inst, typed_tour(inst, rng), penalty=10.0)


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    objective=st.sampled_from(["sum", "makespan"]),
    costs=st.sampled_from(["identical", "speeds", "matrices"]),
    types=st.booleans(),
    penalty=st.sampled_from([math.inf, math.inf, 3.0]),
)
def test_split_is_optimal_for_its_tour(seed, objective, costs, types, penalty):
    inst = fleet_instance(seed, objective, costs, types)
    check_split(inst, typed_tour(inst, np.random.default_rng(seed)), penalty)


def test_robot_k_gets_the_kth_piece_priced_in_its_own_costs():
    # two robots, robot 1 twice as fast: the longer piece goes to the faster robot when the
    # pieces are in that order; the value is each piece in its robot's costs
    inst = euclidean([[0, 0], [-1, 0], [3, 0], [4, 0]], n_robots=2, robot_speeds=[1.0, 2.0])
    value, routes = split(inst, np.array([1, 2, 3]))
    assert routes == [[1], [2, 3]] and value == pytest.approx(2 + 8 / 2)


def test_task_types_cut_the_tour_between_robots():
    # robot 0 carries A only, robot 1 B only: the tour A A B is cut after the As
    inst = euclidean(
        [[0, 0], [1, 0], [2, 0], [3, 0]],
        n_robots=2,
        site_types=[set(), {"A"}, {"A"}, {"B"}],
        robot_sensors=[{"A"}, {"B"}],
    )
    assert split(inst, np.array([1, 2, 3]))[1] == [[1, 2], [3]]
    # B first: robot 0 cannot take it and robot 1 cannot take the As: no split
    assert split(inst, np.array([3, 1, 2])) == (np.inf, [])
    # with idle robots allowed, robot 0 may stay home only if robot 1 may serve everything
    idle = inst.with_fleet(allow_idle=True)
    assert split(idle, np.array([3, 1, 2])) == (np.inf, [])


def test_idle_robot_between_two_busy_ones_where_budgets_differ():
    # robots alike, budgets 5, 1, 5: the sites at 2 and -2 fit robots 0 and 2 only
    inst = euclidean([[0, 0], [2, 0], [-2, 0]], n_robots=3, budgets=[5, 1, 5], allow_idle=True)
    value, routes = split(inst, np.array([1, 2]))
    assert routes == [[1], [], [2]] and value == pytest.approx(8.0)
    # one site the first robot cannot reach: it goes to the last (as it could not before)
    far = euclidean([[0, 0], [3, 0]], n_robots=3, budgets=[5, 1, 7], allow_idle=True)
    assert split(far, np.array([1])) == (pytest.approx(6.0), [[], [], [1]])


def test_idle_robot_between_two_busy_ones():
    # robot 1 carries nothing the sites need: with idle robots it stays home between 0 and 2
    inst = euclidean(
        [[0, 0], [1, 0], [-1, 0]],
        n_robots=3,
        allow_idle=True,
        site_types=[set(), {"A"}, {"A"}],
        robot_sensors=[{"A"}, {"B"}, {"A"}],
    )
    value, routes = split(inst.with_objective("makespan"), np.array([1, 2]))
    assert routes == [[1], [], [2]] and value == pytest.approx(2.0)


def test_makespan_split_balances_and_breaks_ties_by_the_total():
    # sites at x = 1, 2, -3, -4, two robots, idle allowed: one route through all costs 12, as
    # much as the cut 1 2 | -3 -4 (4 + 8), and min-sum keeps the one route (robot 1 idle);
    # min-max takes the cut: its longest route is 8
    inst = euclidean([[0, 0], [1, 0], [2, 0], [-3, 0], [-4, 0]], n_robots=2, allow_idle=True)
    assert split(inst, np.array([1, 2, 3, 4])) == (pytest.approx(12.0), [[1, 2, 3, 4], []])
    value, routes = split(inst.with_objective("makespan"), np.array([1, 2, 3, 4]))
    assert routes == [[1, 2], [3, 4]] and value == pytest.approx(8.0)
    # a at 0.5, b at 5, c on the depot: a | b c and a b | c both have a longest route of 10
    # (exactly), with totals 11 and 10; the first is found first, the tie-break takes the second
    tie = euclidean([[0, 0], [0.5, 0], [5, 0], [0, 0.0]], n_robots=2, objective="makespan")
    value, routes = split(tie, np.array([1, 2, 3]))
    assert value == 10.0 and routes == [[1, 2], [3]]


@pytest.mark.parametrize("allow_idle", [False, True])
def test_the_default_kernels_and_the_general_kernel_agree(monkeypatch, allow_idle):
    # a default instance through the linear kernel, the quadratic one (an instance whose
    # lengths grow only at a route's end goes there) and the general one (neither): the same
    # routes, values equal but for the last bits (the linear kernel sums by prefix sums)
    inst = uniform(30, 3, n_robots=4, budgets=400, allow_idle=allow_idle)
    d = inst.coords[inst.sites] - inst.coords[inst.depot]
    sweep = inst.sites[np.argsort(np.arctan2(d[:, 1], d[:, 0]))]  # tours that fit, most of them
    rng = np.random.default_rng(0)
    tours = [np.roll(sweep, r) for r in range(0, 30, 2)]
    tours += [np.roll(sweep, 3)[np.r_[0:10, rng.permutation(np.arange(10, 30))]] for _ in range(5)]
    assert split_module._case(inst) == (True, True, True)
    fast = [split(inst, t) for t in tours]
    assert sum(np.isfinite(v) for v, _ in fast) >= 5
    assert sum(not np.isfinite(v) for v, _ in fast) >= 1
    for case in [(True, True, False), (True, False, False)]:
        monkeypatch.setitem(split_module._CASES, inst, case)
        slow = [split(inst, t) for t in tours]
        assert [r for _, r in slow] == [r for _, r in fast]
        assert [v for v, _ in slow] == pytest.approx([v for v, _ in fast], rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 40),
    m=st.integers(1, 6),
    seed=st.integers(0, 10_000),
    budget=st.sampled_from([None, 120.0, 160.0, 250.0]),
    idle=st.booleans(),
)
def test_the_linear_split_is_the_quadratic_split(n, m, seed, budget, idle):
    # the O(n m) kernel against the O(n^2 m) one it replaces on random tours, budgets binding or
    # not, with and without idle robots: the same values and cut points (no ties here)
    m = m if idle else min(m, n)
    inst = uniform(n, seed, n_robots=m, budgets=budget, allow_idle=idle)
    tour = np.random.default_rng(seed).permutation(inst.sites)
    b = np.ascontiguousarray(inst.budget_limits, dtype=float)
    args = (tour, inst.cost, inst.length, inst.depot, b, inst.allow_idle)
    v_lin, p_lin = split_module._linear_split_kernel(*args)
    v_quad, p_quad = split_module._split_kernel(*args, np.inf)
    assert np.array_equal(np.isfinite(v_lin), np.isfinite(v_quad))
    ok = np.isfinite(v_quad)
    assert v_lin[ok] == pytest.approx(v_quad[ok], rel=1e-12)
    assert np.array_equal(p_lin[ok], p_quad[ok])
    value, routes = split(inst, tour)
    if np.isfinite(value):
        assert sum(inst.route_cost(r) for r in routes) == pytest.approx(value)
