"""Time-parameterised conflicts: robots close at the same time, not just on the same spot."""

from __future__ import annotations

import pytest
from helpers import INSTANCES, euclidean

from mrta_opt import load_instance, solve
from mrta_opt.conflicts import find_conflicts, trajectory
from mrta_opt.metrics import count_crossings
from mrta_opt.solution import Solution

PTS = [[0, 0], [10, 10], [20, 0], [10, -10], [20, 0.5], [0, -40]]


def test_meeting_at_the_same_time_is_a_conflict():
    inst = euclidean(PTS[:5], n_robots=2)
    # mirror-image routes: both reach x = 20 after about 28.3 s, half a metre apart, and ride
    # home side by side until the depot's clearance zone
    sol = Solution.from_indices(inst, [[1, 2], [3, 4]])
    conflicts = find_conflicts(inst, sol, radius=1.0)
    assert len(conflicts) == 1
    c = conflicts[0]
    assert (c.a, c.b) == (0, 1) and c.distance < 1.0
    assert 27 < c.start < 29 and 46 < c.end < 48  # 28.3 + 20 s home, less the last metre
    assert c.point[0] > 10


def test_same_crossing_at_different_times_is_no_conflict():
    inst = euclidean(PTS, n_robots=2)
    late = Solution.from_indices(inst, [[1, 2], [5, 3, 4]])  # robot 1 goes south first
    assert count_crossings(inst, late.index_routes(inst)) >= 1
    assert find_conflicts(inst, late, radius=1.0) == []


def test_service_time_delays_the_robot():
    inst = euclidean(PTS[:5], n_robots=2, service_times=[0, 0, 0, 5, 0])
    sol = Solution.from_indices(inst, [[1, 2], [3, 4]])
    assert find_conflicts(inst, sol, radius=1.0) == []  # robot 1 is 5 s behind at x = 20
    times, points = trajectory(inst, [3, 4])
    assert times[-1] == pytest.approx(inst.route_cost([3, 4]) + 5)
    assert points[-1].tolist() == [0, 0]


def test_start_and_end_at_the_depot_are_not_conflicts():
    inst = euclidean([[0, 0], [5, 0], [0, 5]], n_robots=2)
    sol = Solution.from_indices(inst, [[1], [2]])
    assert find_conflicts(inst, sol, radius=2.0) == []


def test_grid_trajectories_follow_the_paths():
    inst = load_instance(INSTANCES / "room-s0.vrp")
    res = solve(inst, solver="cluster-2opt")
    for route in res.solution.index_routes(inst):
        times, points = trajectory(inst, route)
        assert times[-1] == pytest.approx(inst.route_cost(route) / inst.speed)
    find_conflicts(inst, res.solution, radius=0.5)  # runs on grid paths
