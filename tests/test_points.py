"""Instances without a cost matrix (``PointInstance``), the ``sweep`` solver that plans them, and
what else must work without a matrix: reading, the validator, the metrics, the bound, the CLI.

The dense path is the reference throughout: a ``PointInstance`` and its ``to_instance()`` must
give the same costs bit for bit, the same verdicts, the same metrics and the same plans.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers import INSTANCES, run_cli

import mrta_opt
from mrta_opt import InstanceError, SolverError, Status
from mrta_opt.bounds import _HeldKarp, point_bound
from mrta_opt.io.distances import PAIR_TYPES, distance_matrix
from mrta_opt.io.tsplib import write_points
from mrta_opt.metrics import evaluate
from mrta_opt.points import PointInstance
from mrta_opt.solution import Solution, problems
from mrta_opt.solvers import make
from mrta_opt.solvers.sweep import sectors

PAPER = INSTANCES / "paper-s0.vrp"


def uniform(n_sites, m, seed=0, side=100.0, depot=(0.0, 0.0), kind="EUC_2D", **kw):
    rng = np.random.default_rng(seed)
    xy = np.vstack([depot, rng.uniform(0, side, (n_sites, 2))])
    return PointInstance(xy, kind, n_robots=m, name=f"u{n_sites}-s{seed}", **kw)


def random_plan(inst, seed):
    rng = np.random.default_rng(seed)
    sites = rng.permutation(np.asarray(inst.sites))
    cuts = np.sort(rng.choice(np.arange(1, len(sites)), inst.n_robots - 1, replace=False))
    return [list(map(int, r)) for r in np.split(sites, cuts)]


# -- costs on the fly are the matrix's --------------------------------------------------------
@pytest.mark.parametrize("kind", sorted(PAIR_TYPES))
def test_leg_costs_equal_the_matrix_bit_for_bit(kind):
    rng = np.random.default_rng(3)
    xy = rng.uniform(-80, 80, (120, 2))
    xy[:40] = np.round(xy[:40] * 2) / 2  # halves: where nint rounding is decided
    xy[40:45] = xy[0]  # coincident points
    matrix = distance_matrix(xy, kind)
    inst = PointInstance(xy, kind)
    a, b = rng.integers(0, 120, 5000), rng.integers(0, 120, 5000)
    assert np.array_equal(inst.distances(a, b), matrix[a, b])
    assert np.array_equal(PAIR_TYPES[kind](xy[a], xy[b])[a != b], matrix[a, b][a != b])


@pytest.mark.parametrize("kind", ["EUC_2D", "ATT", "GEO", "EXACT_2D"])
def test_validator_and_metrics_agree_with_the_dense_instance(kind):
    inst = uniform(60, 4, seed=5, side=90.0, kind=kind)
    dense = inst.to_instance()
    for seed in range(5):
        routes = random_plan(inst, seed)
        sol = Solution.from_indices(inst, routes)
        assert sol == Solution.from_indices(dense, routes)
        assert mrta_opt.validate(inst, sol) is sol
        assert evaluate(inst, sol) == evaluate(dense, sol)


def test_the_validator_finds_the_same_faults_without_a_matrix():
    inst = uniform(30, 3, seed=2, budgets=[400, 400, 90])
    dense = inst.to_instance()
    routes = random_plan(inst, 1)
    bad = [
        Solution.from_indices(inst, [routes[0] + routes[1][:1], routes[1], routes[2]]),  # twice
        Solution.from_indices(inst, [routes[0][1:], routes[1], routes[2]]),  # one unserved
        Solution(tuple(map(tuple, routes)), (1.0, 2.0, 3.0), 6.0),  # costs that do not add up
        Solution.from_indices(inst, [routes[0] + routes[1] + routes[2][1:], [], routes[2][:1]]),
    ]
    for sol in bad:
        found = problems(inst, sol)
        assert found and found == problems(dense, sol)


# -- the instance and its reader --------------------------------------------------------------
@pytest.mark.parametrize(
    ("kw", "field"),
    [
        ({"n_robots": 0}, "robots"),
        ({"budgets": -1.0}, "budget"),
        ({"budgets": [100.0, 100.0]}, "budget"),
        ({"edge_weight_type": "EXPLICIT"}, "edge_weight_type"),
        ({"depot": 7}, "depot"),
        ({"coords": [[0, 0], [np.nan, 1]]}, "coords"),
        ({"node_ids": (1, 1, 2)}, "node_ids"),
    ],
)
def test_bad_fields_are_one_line_naming_the_field(kw, field):
    args = {"coords": [[0, 0], [1, 1], [2, 0]], "n_robots": 3, **kw}
    with pytest.raises(InstanceError, match=f"^{field}: ") as err:
        PointInstance(**args)
    assert "\n" not in str(err.value)


def test_reading_without_a_matrix_gives_the_dense_reading_s_instance():
    points = mrta_opt.load_instance(PAPER, matrix=False)
    dense = mrta_opt.load_instance(PAPER)
    assert isinstance(points, PointInstance)
    assert points.node_ids == dense.node_ids and points.depot == dense.depot
    assert np.array_equal(points.coords, dense.coords)
    assert np.array_equal(points.budgets, dense.budgets) and points.n_robots == dense.n_robots
    assert np.array_equal(points.to_instance().cost, dense.cost)


@pytest.mark.parametrize(
    ("extra", "field"),
    [
        ({"service_time": 2.0}, "SERVICE_TIME"),
        ({"robot_speeds": [1.0, 2.0]}, "ROBOT_SPEED_SECTION"),
    ],
)
def test_what_needs_a_matrix_is_refused_in_one_line(tmp_path, extra, field):
    path = tmp_path / "x.vrp"
    xy = np.random.default_rng(0).uniform(0, 50, (8, 2))
    write_points(path, xy, "EUC_2D", robots=2, **extra)
    mrta_opt.load_instance(path)  # fine with the matrix
    with pytest.raises(InstanceError, match=f"^{path}: {field}: not supported without a cost"):
        mrta_opt.load_instance(path, matrix=False)


def test_an_explicit_matrix_file_is_refused_without_a_matrix(tmp_path):
    path = tmp_path / "e.tsp"
    path.write_text(
        "NAME: e\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\n"
        "EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 1 2\n1 0 3\n2 3 0\nEOF\n"
    )
    with pytest.raises(InstanceError, match=f"^{path}: EDGE_WEIGHT_TYPE: EXPLICIT costs cannot"):
        mrta_opt.load_instance(path, matrix=False)


# -- the bound ----------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(8))
def test_point_bound_is_held_karp_at_zero_penalties(seed):
    """The Delaunay spanning tree gives what the dense Held-Karp relaxation gives at pi = 0,
    with coincident and collinear sites, rounded and exact costs, idle robots or not."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 40))
    xy = rng.uniform(0, 30, (n + 1, 2))
    if seed % 4 == 1:
        xy[1:6] = xy[6]  # coincident sites
    if seed % 4 == 2:
        xy[:, 1] = 2.0 * xy[:, 0]  # all on one line
    kind = ("EUC_2D", "EXACT_2D", "CEIL_2D", "ATT")[seed % 4]
    inst = PointInstance(xy, kind, n_robots=int(rng.integers(1, 4)), allow_idle=seed % 3 == 0)
    dense = inst.to_instance()
    value = _HeldKarp(dense, 16).exact(np.zeros(n))[0]
    expect = value if kind == "EXACT_2D" else math.ceil(value - 1e-9 * max(1.0, value))
    assert point_bound(inst) == pytest.approx(expect, rel=1e-12, abs=1e-9)


def test_point_bound_is_below_the_proven_optimum():
    for seed in range(4):
        inst = uniform(9, 2, seed=seed, side=60.0)
        best = make("milp").solve(inst.to_instance(), time_limit=60)
        assert best.status is Status.OPTIMAL
        assert point_bound(inst) <= best.total_cost + 1e-9


def test_point_bound_declines_where_the_triangulation_proves_nothing():
    assert point_bound(uniform(20, 2, kind="MAN_2D")) is None
    assert point_bound(uniform(20, 2, kind="GEO")) is None


# -- the sweep ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("m", "depot"), [(1, (0, 0)), (4, (0, 0)), (7, (50, 50)), (3, (50, 0))])
def test_sectors_split_the_sites_by_angle_in_equal_shares(m, depot):
    inst = uniform(200, m, seed=1, depot=depot)
    xy = inst.coords.copy()
    parts = sectors(xy, 0, np.asarray(inst.sites), m)
    assert len(parts) == m
    assert sorted(np.concatenate(parts).tolist()) == list(inst.sites)
    assert max(map(len, parts)) - min(map(len, parts)) <= 1


def test_sites_on_one_ray_stay_in_one_sector():
    xy = np.array([[0, 0]] + [[i, i] for i in range(1, 7)] + [[i, 0] for i in range(1, 3)], float)
    parts = sectors(xy, 0, np.arange(1, 9), 2)
    ray = set(range(1, 7))
    assert any(ray <= set(p.tolist()) for p in parts)


def test_a_crowded_ray_is_split_rather_than_leave_a_robot_idle():
    xy = np.array([[0, 0]] + [[i, 2 * i] for i in range(1, 9)], float)  # all on one ray
    inst = PointInstance(xy, "EXACT_2D", n_robots=3)
    assert [len(p) for p in sectors(xy, 0, np.arange(1, 9), 3)] == [3, 2, 3]
    res = mrta_opt.solve(inst, "sweep")
    assert res.solution is not None and res.metrics.robots_used == 3


@pytest.mark.parametrize(("depot", "m"), [((0.0, 0.0), 5), ((50.0, 50.0), 6), ((100.0, 30.0), 3)])
def test_sweep_plans_are_valid_and_crossing_free(depot, m):
    inst = uniform(400, m, seed=4, depot=depot)
    res = mrta_opt.solve(inst, "sweep", seed=0)
    assert res.status is Status.FEASIBLE and res.solution is not None
    assert res.metrics.crossings == 0 and res.metrics.robots_used == m
    assert res.lower_bound == point_bound(inst) <= res.total_cost


def test_sweep_gives_the_same_plan_with_or_without_the_matrix():
    inst = uniform(150, 4, seed=7)
    a = make("sweep").solve(inst, seed=3)
    b = make("sweep").solve(inst.to_instance(), seed=3)
    assert a.solution == b.solution


def test_sweep_without_a_matrix_says_which_route_is_over_its_budget():
    inst = uniform(100, 3, seed=1, budgets=150.0)
    res = make("sweep").solve(inst)
    assert res.status is Status.NO_SOLUTION and res.solution is None
    assert res.message.startswith("budget: robot ") and "needs the cost matrix" in res.message
    dense = make("sweep").solve(inst.to_instance())  # the matrix lets it repair, or say why
    assert dense.solution is not None or dense.message


def test_solvers_that_need_a_matrix_refuse_a_point_instance():
    with pytest.raises(SolverError, match="does not support instances without a cost matrix"):
        mrta_opt.solve(uniform(20, 2), "cluster-ls")


# -- the command line -------------------------------------------------------------------------
def test_cli_solves_without_a_matrix(tmp_path, capsys):
    path = tmp_path / "u.tsp"
    xy = np.vstack([[0, 0], np.random.default_rng(0).uniform(0, 1000, (300, 2))])
    write_points(path, xy, "EUC_2D", robots=4)
    out = tmp_path / "plan.json"
    code, _, err = run_cli(
        capsys,
        "solve",
        str(path),
        "--solver",
        "sweep",
        "--no-matrix",
        "--output",
        str(out),
        "--plot",
        str(tmp_path / "r.png"),
        "-q",
    )
    assert code == 0, err
    record = json.loads(out.read_text())
    assert record["crossings"] == 0 and record["solver"] == "sweep"
    dense = tmp_path / "dense.json"
    code, _, _ = run_cli(
        capsys, "solve", str(path), "--solver", "sweep", "--output", str(dense), "-q"
    )
    assert code == 0
    same = json.loads(dense.read_text())  # the same plan, cost and bound with the matrix
    assert [same[k] for k in ("routes", "total_cost", "crossings")] == [
        record[k] for k in ("routes", "total_cost", "crossings")
    ]
    assert record["lower_bound"] <= same["lower_bound"]  # Held-Karp's ascent is stronger
    assert (tmp_path / "r.png").stat().st_size > 0


def test_cli_refuses_a_solver_that_needs_the_matrix(capsys):
    code, _, err = run_cli(capsys, "solve", str(PAPER), "--no-matrix", "--solver", "ga")
    assert code == 2
    assert err.strip().splitlines() == [
        "mrta-opt: error: solver ga: does not support instances without a cost matrix, which "
        "paper-s0 has; solvers that do: sweep"
    ]
