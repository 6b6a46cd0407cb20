"""Metrics, crossings above all, on hand-made cases."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import euclidean

from mrta_opt import solve
from mrta_opt.instance import Instance
from mrta_opt.metrics import count_crossings, crossing_points, evaluate, excess, gap
from mrta_opt.solution import Solution


def cross(pts, routes):
    inst = euclidean(pts, n_robots=len(routes), allow_idle=True)
    return count_crossings(inst, routes)


def test_two_crossing_routes():
    # robot 0: depot -> (2, 4) -> (6, 4) -> depot; robot 1: depot -> (4, 2) -> (4, 6) -> depot.
    # (2,4)-(6,4) meets (4,2)-(4,6) at (4,4) and (4,6)-(0,0) at (8/3,4); (6,4)-(0,0) meets
    # (4,2)-(4,6) at (4,8/3). Every other pair shares only the depot.
    pts = [[0, 0], [2, 4], [6, 4], [4, 2], [4, 6]]
    assert cross(pts, [[1, 2], [3, 4]]) == 3
    # exchanging the route tails leaves two wedges that meet only at the depot
    assert cross(pts, [[1, 4], [3, 2]]) == 0


def test_spike_through_a_route_crosses_twice():
    square_route = [[0, 0], [0, 10], [10, 10], [10, 0]]
    # robot 1: depot -> (5, 20) -> (6, 20) -> depot; both long legs cross the top edge y = 10
    assert cross([*square_route, [5, 20], [6, 20]], [[1, 2, 3], [4, 5]]) == 2
    # robot 1: depot -> (5, 5) -> (5, 20) -> depot; the leg from (5, 5) leaves through the top
    # edge, the return leg re-enters through it
    assert cross([*square_route, [5, 5], [5, 20]], [[1, 2, 3], [4, 5]]) == 2


def test_touching_at_a_site_counts():
    # robot 0: the triangle depot, (-5, 10), (5, 10). Robot 1 goes round it from outside and
    # visits (0, 10), a point inside robot 0's top edge: its two legs at that site touch the edge.
    pts = [[0, 0], [-5, 10], [5, 10], [10, 0], [10, 12], [0, 10], [-10, 12], [-10, 0]]
    assert cross(pts, [[1, 2], [3, 4, 5, 6, 7]]) == 2
    # the same site half a metre above the edge touches nothing
    pts[5] = [0, 10.5]
    assert cross(pts, [[1, 2], [3, 4, 5, 6, 7]]) == 0


def test_routes_meeting_only_at_the_depot():
    pts = [[0, 0], [1, 1], [1, 2], [-1, 1], [-1, 2], [-1, -1], [1, -1]]
    assert cross(pts, [[1, 2], [3, 4], [5, 6]]) == 0


def test_overlapping_collinear_legs_count():
    # both robots leave the depot along the x axis: (0,0)->(2,0) and (0,0)->(4,0) overlap
    pts = [[0, 0], [2, 0], [2, 3], [4, 0], [4, -3]]
    # (0,0)-(2,0) overlaps (0,0)-(4,0), and (2,0)-(2,3) ends on it: two pairs
    assert cross(pts, [[1, 2], [3, 4]]) == 2


def test_same_robot_never_crosses_itself_in_the_count():
    pts = [[0, 0], [2, 2], [2, 0], [0, 2]]  # a self-crossing bow tie for one robot
    assert cross(pts, [[1, 2, 3]]) == 0


def test_crossing_points_match_count():
    pts = [[0, 0], [2, 4], [6, 4], [4, 2], [4, 6]]
    inst = euclidean(pts, n_robots=2)
    points = crossing_points(inst, [[1, 2], [3, 4]])
    expected = [[4, 4], [8 / 3, 4], [4, 8 / 3]]
    assert sorted(map(tuple, np.round(points, 9))) == sorted(map(tuple, np.round(expected, 9)))


def test_no_coordinates_means_no_crossing_figure():
    inst = Instance(cost=[[0, 1, 2], [1, 0, 1], [2, 1, 0]], n_robots=2)
    mt = evaluate(inst, Solution.from_indices(inst, [[1], [2]]))
    assert mt.crossings is None


def test_grid_paths_are_followed():
    # legs stored as paths: robot 0's leg to site 1 bends through (1, -1), robot 1's straight leg
    # to site 2 at (2, -2) would not meet robot 0's straight leg but meets the bent path.
    pts = np.array([[0, 0], [2, 0], [0, -2]], float)
    cost = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    plain = Instance(cost=cost, coords=pts, n_robots=2)
    assert count_crossings(plain, [[1], [2]]) == 0
    bent = {(0, 1): np.array([[0, 0], [0.5, -1.5], [2, 0]])}
    inst = Instance(cost=cost, coords=pts, n_robots=2, paths=bent)
    # robot 1's leg (0,0)-(0,-2) on x = 0 meets the bent path only at the depot: 0 crossings
    assert count_crossings(inst, [[1], [2]]) == 0
    bent2 = {(0, 1): np.array([[0, 0], [-1, -1], [2, 0]])}
    inst2 = Instance(cost=cost, coords=pts, n_robots=2, paths=bent2)
    # now the bent path crosses x = 0 at (0, -2/3): both of robot 1's legs lie on x = 0
    assert count_crossings(inst2, [[1], [2]]) == 4


def test_metrics_figures(square):
    sol = Solution.from_indices(square, [[1, 2, 3], [4]])
    mt = evaluate(square, sol)
    costs = np.array([2**0.5 + 2 + 2 + 2**0.5, 2 * 2**0.5])
    assert mt.route_costs == pytest.approx(tuple(costs))
    assert mt.total_cost == pytest.approx(costs.sum())
    assert mt.makespan == pytest.approx(costs.max())
    assert mt.load_balance == pytest.approx(np.std(costs))  # population standard deviation
    assert mt.load_min == pytest.approx(costs.min())
    assert mt.robots_used == 2 and mt.budget_feasible


def test_excess_is_over_a_reference_and_gap_is_against_a_bound():
    # paper-s0: cluster-2opt's 995.18 against the 664.27 bound and the 721.75 optimum
    assert excess(995.178, 721.754397) == pytest.approx(0.37883, abs=1e-5)
    assert gap(995.178, 664.268) == pytest.approx(0.33251, abs=1e-5)
    assert excess(721.75, 721.75) == 0.0 and gap(721.75, 721.75) == 0.0
    assert excess(90.0, 100.0) == pytest.approx(-0.1)  # beats a best-known value
    assert gap(90.0, 100.0) == 0.0  # a bound above the cost is clipped (finalize rejects it)
    assert excess(0.0, 0.0) == 0.0 and excess(1.0, 0.0) == float("inf")
    assert gap(0.0, 0.0) == 0.0


def test_result_gap_is_metrics_gap(square):
    res = solve(square, solver="cluster-2opt", bound=None)
    assert res.lower_bound is None and res.gap is None
    res.lower_bound = 0.5 * res.total_cost
    assert res.gap == gap(res.total_cost, res.lower_bound) == pytest.approx(0.5)
