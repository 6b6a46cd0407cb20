"""The exact solver ``milp``: options, statuses, time limit, TSPLIB optima."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from bruteforce import brute_force

from mrta_opt.errors import SolverError
from mrta_opt.instance import Instance
from mrta_opt.result import Status
from mrta_opt.solvers import available, make

TSPLIB = Path("/work/shared/reference/tsplib")
BACKENDS = ["scip", "cbc", "highs"]


def euclid(points, **kw) -> Instance:
    xy = np.asarray(points, dtype=float)
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=xy, **kw)


def tsplib_instance(name: str) -> Instance:
    """A TSPLIB EUC_2D file, first node as depot, one robot (nint distances)."""
    try:
        from mrta_opt.io.tsplib import read

        return read(TSPLIB / f"{name}.tsp")
    except Exception:  # the reader is someone else's; parse coordinates here if it fails
        rows, on = [], False
        for line in (TSPLIB / f"{name}.tsp").read_text().splitlines():
            if line.strip().startswith("NODE_COORD_SECTION"):
                on = True
            elif line.strip() == "EOF":
                break
            elif on and line.strip():
                rows.append([float(v) for v in line.split()[1:3]])
        xy = np.array(rows)
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        return Instance(cost=np.floor(d + 0.5), coords=xy, name=name)


def test_registered():
    assert "milp" in available()


@pytest.mark.parametrize(
    "options, field",
    [
        ({"backend": "gurobi"}, "backend"),
        ({"formulation": "four_index"}, "formulation"),
        ({"threads": 0}, "threads"),
        ({"threads": 1.5}, "threads"),
        ({"rel_gap": -0.1}, "rel_gap"),
        ({"rel_gap": 1.0}, "rel_gap"),
        ({"warm_start": "nope"}, "warm_start"),
        ({"root_cuts": -1}, "root_cuts"),
        ({"max_vars": 0}, "max_vars"),
    ],
)
def test_bad_options(options, field):
    with pytest.raises(SolverError, match=f"^{field}:"):
        make("milp", **options)


def test_two_index_refuses_different_budgets():
    inst = euclid([[0, 0], [1, 0], [0, 1], [1, 1]], n_robots=2, budgets=[10, 20])
    with pytest.raises(SolverError, match="different budgets need three_index"):
        make("milp", formulation="two_index").solve(inst)


def test_two_index_refuses_asymmetric():
    cost = np.array([[0, 1, 2], [5, 0, 1], [2, 1, 0]], float)
    with pytest.raises(SolverError, match="symmetric"):
        make("milp", formulation="two_index").solve(Instance(cost=cost))


def test_model_too_large_is_an_error_not_a_hang():
    rng = np.random.default_rng(0)
    inst = euclid(rng.uniform(0, 100, (120, 2)), n_robots=20)
    with pytest.raises(SolverError, match="max_vars"):
        make("milp", formulation="three_index").solve(inst)


@pytest.mark.parametrize("backend", BACKENDS)
def test_twelve_sites_on_a_circle(backend):
    """Points in convex position: the optimal tour is the polygon, whatever the order given."""
    rng = np.random.default_rng(3)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 13))
    xy = 50 * np.c_[np.cos(angles), np.sin(angles)]
    perimeter = float(np.hypot(*(xy - np.roll(xy, 1, axis=0)).T).sum())
    order = rng.permutation(13)
    inst = euclid(xy[order])
    res = make("milp", backend=backend, warm_start=None).solve(inst)
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(perimeter)
    assert res.gap == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("formulation", ["two_index", "three_index"])
def test_budget_infeasible_is_proven(backend, formulation):
    # each site alone fits the budget, but one robot cannot serve all four
    inst = euclid([[0, 0], [10, 0], [0, 10], [-10, 0], [0, -10]], n_robots=1, budgets=25)
    res = make("milp", backend=backend, formulation=formulation, warm_start=None).solve(inst)
    assert res.status is Status.INFEASIBLE
    assert res.solution is None


@pytest.mark.parametrize("backend", BACKENDS)
def test_service_times_count_against_budgets(backend):
    rng = np.random.default_rng(11)
    xy = rng.uniform(0, 100, (7, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    service = np.r_[0, rng.uniform(5, 20, 6)]
    inst = Instance(cost=cost, coords=xy, n_robots=2, service_times=service,
                    budgets=0.8 * brute_force(Instance(cost=cost))[0], allow_idle=True)
    best, _ = brute_force(inst)
    res = make("milp", backend=backend, warm_start=None).solve(inst)
    if math.isinf(best):
        assert res.status is Status.INFEASIBLE
    else:
        assert res.status is Status.OPTIMAL and res.total_cost == pytest.approx(best)


@pytest.mark.parametrize("warm_start", ["cluster-2opt", "greedy"])
def test_warm_start(warm_start):
    rng = np.random.default_rng(5)
    inst = euclid(np.r_[[[50, 50]], rng.uniform(0, 100, (20, 2))], n_robots=3, budgets=250)
    res = make("milp", warm_start=warm_start).solve(inst, seed=1)
    ref = make("milp", warm_start=None).solve(inst)
    assert res.status is ref.status
    if ref.status is Status.OPTIMAL:
        assert res.total_cost == pytest.approx(ref.total_cost)


def test_idle_robots_get_empty_routes():
    inst = euclid([[0, 0], [1, 0], [2, 0], [3, 0]], n_robots=3, allow_idle=True)
    res = make("milp", warm_start=None).solve(inst)
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(6.0)
    assert len(res.solution.routes) == 3 and res.solution.robots_used == 1


@pytest.mark.parametrize("backend", ["scip", "cbc"])
def test_time_limit_reports_incumbent_and_bound(backend):
    rng = np.random.default_rng(2)
    inst = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (150, 2))], n_robots=6, budgets=330)
    limit = 4.0
    res = make("milp", backend=backend).solve(inst, time_limit=limit)
    assert res.status is Status.TIME_LIMIT
    assert res.runtime_s <= 1.1 * limit + 2
    assert res.solution is not None and res.lower_bound is not None
    assert 0 < res.lower_bound <= res.total_cost and res.gap > 0


@pytest.mark.slow
@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("name, optimum", [("eil51", 426), ("berlin52", 7542)])
def test_tsplib_optima(backend, name, optimum):
    inst = tsplib_instance(name)
    assert inst.n_robots == 1
    res = make("milp", backend=backend, warm_start=None).solve(inst, time_limit=300)
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(optimum)
    assert res.lower_bound == pytest.approx(optimum)


OPTIMA = Path(__file__).resolve().parents[2] / "instances" / "optima.csv"


@pytest.mark.skipif(not OPTIMA.exists(), reason="instances/optima.csv not written yet")
@pytest.mark.parametrize("heuristic", ["cluster-2opt", "greedy"])
def test_no_heuristic_below_a_proven_optimum(heuristic):
    import csv

    from mrta_opt.io.tsplib import read

    with open(OPTIMA) as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] == "optimal"]
    assert rows
    for row in rows:
        inst = read(OPTIMA.parent / f"{row['instance']}.vrp")
        res = make(heuristic).solve(inst, seed=0)
        if res.solution is not None:
            assert res.total_cost >= float(row["value"]) * (1 - 1e-9), row["instance"]
