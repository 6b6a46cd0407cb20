"""Tests of reading the store (mrta_opt.study.results): summary figures on a hand-built store,
export, import of solution files, and scoring against the store's references."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import euclidean
from scipy import stats

from mrta_opt.cli import main
from mrta_opt.errors import InputError, ValidationError
from mrta_opt.io.results import sol_text
from mrta_opt.io.tsplib import write
from mrta_opt.result import Result, Status
from mrta_opt.solution import Solution
from mrta_opt.solvers import finalize
from mrta_opt.study import results
from mrta_opt.study.store import COLUMNS, Store, instance_hash, make_row

COORDS = [[0, 0], [1, 3], [4, 1], [3, 4], [-2, 2], [-3, -1], [2, -3]]


def problem(m: int = 2, **kw):
    """A small problem; ``m`` gives problems that differ (another hash) on the same points."""
    return euclidean(COORDS, n_robots=m, name=f"p{m}", **kw)


def some_result(inst, solver: str, seed: int = 0) -> Result:
    sites = list(range(1, inst.n_nodes))
    routes = [sites[k :: inst.n_robots] for k in range(inst.n_robots)]
    sol = Solution.from_indices(inst, routes)
    return finalize(inst, Result(sol, Status.FEASIBLE, solver=solver, seed=seed))


def row(inst, solver, cost, *, bound=None, status="feasible", seed=0, crossings=0, runtime=1.0):
    """A store row with made-up figures: the summary's arithmetic is what is tested."""
    r = make_row(inst, some_result(inst, solver, seed))
    r.update(
        total_cost=cost,
        lower_bound=bound,
        status=status if cost is not None else "no_solution",
        crossings=None if cost is None else crossings,
        runtime_s=runtime,
    )
    if cost is None:
        r.update(routes=None, route_costs=None, makespan=None, load_balance=None)
    return r


@pytest.fixture
def store(tmp_path: Path) -> Path:
    """Three problems, solvers a, b, c, d with known gaps.

    best bounds: P2 90 (a's bound), P3 190 (b's optimum), P4 40 (b's bound);
    best costs: P2 100 (a and c tie, c within 1e-12), P3 190, P4 50.
    """
    p2, p3, p4 = problem(2), problem(3), problem(4)
    rows = [
        row(p2, "a", 100.0, bound=90.0, crossings=2, runtime=1.0),
        row(p2, "a", 120.0, seed=1, crossings=4, runtime=3.0),
        row(p3, "a", 200.0, crossings=0, runtime=2.0),
        row(p4, "a", None, runtime=6.0),
        row(p2, "b", 110.0, crossings=1),
        row(p3, "b", 190.0, status="optimal", crossings=1),
        row(p4, "b", 50.0, bound=40.0, crossings=1),
        row(p2, "c", 100.0 * (1 + 1e-12)),  # a tie within BEST_RTOL
        row(p2, "d", 100.0 * (1 + 1e-6)),  # not a tie
    ]
    path = tmp_path / "r.db"
    with Store(path) as db:
        assert db.add_all(rows) == len(rows)
    return path


def test_summary_figures(store: Path) -> None:
    table = results.summary(store)
    assert list(table.columns) == list(results.SUMMARY_COLUMNS)
    assert list(table.index) == ["a", "b", "c", "d"]
    a, b, c = table.loc["a"], table.loc["b"], table.loc["c"]

    assert (a.runs, a.instances, a.solved, a.optimal) == (4, 3, 0.75, 0)
    gaps = np.array([(100 - 90) / 100, (120 - 90) / 120, (200 - 190) / 200])
    half = stats.t.ppf(0.975, 2) * gaps.std(ddof=1) / math.sqrt(3)
    assert a.gap_mean == pytest.approx(gaps.mean())
    assert (a.gap_ci_low, a.gap_ci_high) == pytest.approx((gaps.mean() - half, gaps.mean() + half))
    assert a.gap_max == pytest.approx(0.25)
    assert a.excess_mean == pytest.approx(np.mean([0, 0.2, 10 / 190]))
    assert a.crossings_mean == pytest.approx(2.0)  # the row without a solution has none
    assert a.runtime_mean == pytest.approx(3.0)
    assert a.solved_best == 1  # P2 only (its best seed; P3 is b's, P4 a did not solve)

    assert (b.runs, b.solved, b.optimal, b.solved_best) == (3, 1.0, 1, 2)
    assert b.gap_mean == pytest.approx(np.mean([20 / 110, 0.0, 0.2]))
    assert b.gap_max == pytest.approx(0.2)

    assert c.solved_best == 1  # the tie counts for a and for c
    assert math.isnan(c.gap_ci_low) and math.isnan(c.gap_ci_high)  # one gap: no interval
    assert c.gap_mean == pytest.approx(0.1)
    assert table.loc["d", "solved_best"] == 0


def test_summary_by_several_columns(store: Path) -> None:
    table = results.summary(store, by=("solver", "n_robots"))
    assert table.index.names == ["solver", "n_robots"]
    assert table.loc[("a", 2), "runs"] == 2 and table.loc[("a", 2), "solved_best"] == 1
    assert table.loc[("b", 3), "solved_best"] == 1 and table.loc[("b", 2), "solved_best"] == 0
    assert int(table["runs"].sum()) == 9
    with pytest.raises(InputError, match="--by: no column 'colour'"):
        results.summary(store, by="colour")


def test_summary_cli(store: Path, capsys) -> None:
    assert main(["results", "summary", "--store", str(store)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:3] == ["solver", "runs", "instances"] and "gap_ci95" in out[0]
    assert [line.split()[0] for line in out[1:]] == ["a", "b", "c", "d"]
    assert "75%" in out[1] and "25.00%" in out[1]  # solved, max gap
    assert len({len(line) for line in out[:3]}) == 1  # aligned
    assert main(["results", "summary", "--store", str(store), "--by", "solver,n_robots"]) == 0
    assert "n_robots" in capsys.readouterr().out


def test_missing_store_is_one_line(tmp_path: Path, capsys) -> None:
    for action in (["summary"], ["export", "--csv", str(tmp_path / "x.csv")]):
        assert main(["results", *action, "--store", str(tmp_path / "none.db")]) == 2
        err = capsys.readouterr().err
        assert err == f"mrta-opt: error: --store {tmp_path / 'none.db'}: no such file\n"
    assert not (tmp_path / "none.db").exists()


def test_empty_store(tmp_path: Path, capsys) -> None:
    Store(tmp_path / "e.db").close()
    assert results.summary(tmp_path / "e.db").empty
    assert main(["results", "summary", "--store", str(tmp_path / "e.db")]) == 0
    assert "no rows" in capsys.readouterr().out


# -- export -------------------------------------------------------------------------------------
def test_export_csv_round_trip(store: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "all.csv"
    assert main(["results", "export", "--csv", str(out), "--store", str(store)]) == 0
    assert "wrote 9 rows" in capsys.readouterr().out
    back = pd.read_csv(out)
    frame = results.frame(store)
    assert len(back) == 9 and list(back.columns) == list(frame.columns)
    assert {"best_cost", "best_bound", "optimum", "gap", "excess"} <= set(back.columns)
    assert np.allclose(back["gap"], frame["gap"], equal_nan=True)


def test_parquet_without_pyarrow(store: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow raises ImportError
    out = tmp_path / "all.parquet"
    assert main(["results", "export", "--parquet", str(out), "--store", str(store)]) == 2
    assert (
        capsys.readouterr().err == "mrta-opt: error: --parquet needs pyarrow: pip install pyarrow\n"
    )
    assert not out.exists()


def test_parquet(store: Path, tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    out = tmp_path / "all.parquet"
    assert main(["results", "export", "--parquet", str(out), "--store", str(store)]) == 0
    back = pd.read_parquet(out)
    assert len(back) == 9 and list(back.columns) == list(results.frame(store).columns)


# -- import -------------------------------------------------------------------------------------
def sol_file(tmp_path: Path, inst, name: str, shift: int = 0) -> Path:
    """A .sol of a valid solution of ``inst`` (``shift`` gives another one)."""
    sites = list(range(1, inst.n_nodes))
    sites = sites[shift:] + sites[:shift]
    sol = Solution.from_indices(inst, [sites[k :: inst.n_robots] for k in range(inst.n_robots)])
    path = tmp_path / name
    path.write_text(sol_text(inst, Result(sol, Status.FEASIBLE)))
    return path


def test_import_is_idempotent(tmp_path: Path) -> None:
    inst, db = problem(2), tmp_path / "r.db"
    one, two = sol_file(tmp_path, inst, "one.sol"), sol_file(tmp_path, inst, "two.sol", 1)
    assert results.import_solutions(db, inst, [one, two], solver="ext") == [True, True]
    assert results.import_solutions(db, inst, [one], solver="ext") == [False]
    with Store(db) as store:
        rows = store.rows()
    assert len(rows) == 2
    assert {r["source"] for r in rows} == {"import"} and {r["status"] for r in rows} == {"feasible"}
    assert {r["options"] for r in rows} == {'{"file":"one.sol"}', '{"file":"two.sol"}'}
    assert all(r["instance_hash"] == instance_hash(inst) and r["runtime_s"] == 0 for r in rows)
    # the same file under another solver name is another row
    assert results.import_solutions(db, inst, [one], solver="other") == [True]


def test_import_refuses_a_same_named_file_with_other_routes(tmp_path: Path) -> None:
    inst, db = problem(2), tmp_path / "r.db"
    results.import_solutions(db, inst, [sol_file(tmp_path, inst, "s.sol")], solver="ext")
    (tmp_path / "b").mkdir()
    other = sol_file(tmp_path / "b", inst, "s.sol", 2)
    with pytest.raises(InputError, match="other routes from a file named 's.sol'"):
        results.import_solutions(db, inst, [other], solver="ext")
    assert len(Store(db).rows()) == 1


def test_import_writes_nothing_if_a_file_is_bad(tmp_path: Path, capsys) -> None:
    inst, db = problem(2), tmp_path / "r.db"
    good = sol_file(tmp_path, inst, "good.sol")
    bad = tmp_path / "bad.sol"
    bad.write_text("Route #1: 1 2\n")  # misses sites
    inst_file = tmp_path / "p.tsp"
    write(inst, inst_file)
    args = ["results", "import", str(inst_file), str(good), str(bad), "--solver", "ext"]
    assert main([*args, "--robots", "2", "--store", str(db)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"mrta-opt: error: {bad}: not a valid solution") and err.count("\n") == 1
    assert len(Store(db).rows()) == 0
    assert main([*args[:-3], "--solver", "ext", "--robots", "2", "--store", str(db)]) == 0
    assert "1 new, 0 stored already" in capsys.readouterr().out


# -- scoring --------------------------------------------------------------------------------------
def test_evaluate_against_the_store(tmp_path: Path) -> None:
    inst, db = problem(2), tmp_path / "r.db"
    sol = some_result(inst, "x").solution
    cost = sol.total_cost
    with Store(db) as store:
        store.add(row(inst, "exact", cost * 1.1, bound=cost * 0.8))
        store.add(row(inst, "heur", cost * 0.95, bound=cost * 0.9, seed=1))
    res = results.evaluate_solution(inst, sol, store=db, bound_time=0)
    assert res.lower_bound == pytest.approx(cost * 0.9) and res.status is Status.FEASIBLE
    assert res.gap == pytest.approx(0.1)
    assert "best known cost" in res.message and "excess 5.26%" in res.message
    assert res.metrics.total_cost == pytest.approx(cost) and res.metrics.crossings is not None


def test_evaluate_computes_a_bound_without_a_store() -> None:
    inst = problem(2)
    sol = some_result(inst, "x").solution
    res = results.evaluate_solution(inst, sol, bound_time=1.0)
    assert 0 < res.lower_bound <= sol.total_cost and res.gap is not None
    assert results.evaluate_solution(inst, sol, bound_time=0).lower_bound is None


def test_evaluate_invalid_solution_is_input_error() -> None:
    inst = problem(2)
    sol = Solution.from_indices(inst, [[1, 2], [3]])  # sites 5, 6, 7 not served
    with pytest.raises(InputError) as err:
        results.evaluate_solution(inst, sol, bound_time=0)
    assert not isinstance(err.value, ValidationError)
    assert "not a valid solution of p2" in str(err.value) and "not served" in str(err.value)


def test_frame_columns(store: Path) -> None:
    frame = results.frame(store)
    assert list(frame.columns)[: len(COLUMNS)] == list(COLUMNS) and len(frame) == 9
    with Store(store) as db:  # a Store object works as well as a path
        assert len(results.frame(db)) == 9
