"""Acceptance: LKH-3's 40 best min-sum mTSP tours (instances/lkh3-minsum/) evaluate to their
published values exactly, and, imported into a store, sit in the summary beside a solver of
ours. Plus the exit codes of ``mrta-opt evaluate``."""

from __future__ import annotations

import csv
import functools
import json
from pathlib import Path

import pytest
from helpers import INSTANCES

import mrta_opt
from mrta_opt.cli import main
from mrta_opt.instance import Instance
from mrta_opt.io import tsplib
from mrta_opt.io.solutions import read_solution
from mrta_opt.study import results
from mrta_opt.study.store import Store, make_row

LKH3 = INSTANCES / "lkh3-minsum"


def _rows() -> list[tuple[str, int, int, Path]]:
    with open(LKH3 / "lkh3_minsum_nonempty_tsplib_int.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return [
        (
            r["instance"],
            int(r["m"]),
            int(r["value"]),
            LKH3 / f"{r['instance']}.{r['m']}.{r['value']}.tour",
        )
        for r in rows
    ]


ROWS = _rows()


@functools.cache
def tsp(name: str) -> Instance:
    return tsplib.read(INSTANCES / f"{name}.tsp")


def test_the_shipped_benchmark_is_whole() -> None:
    assert len(ROWS) == 40 and all(path.exists() for *_, path in ROWS)
    assert sorted(p.name for p in LKH3.glob("*.tour")) == sorted(path.name for *_, path in ROWS)


@pytest.mark.parametrize(("name", "m", "value", "path"), ROWS, ids=[p.stem for *_, p in ROWS])
def test_lkh3_tour_reproduces_its_value(name: str, m: int, value: int, path: Path) -> None:
    inst = tsp(name).with_fleet(robots=m)  # no budget, every robot used (allow_idle False)
    res = results.evaluate_solution(inst, path, bound_time=0)
    assert res.total_cost == value  # integer costs: exactly
    assert res.metrics.robots_used == m and all(res.metrics.route_costs)
    assert res.metrics.crossings is not None


def test_evaluate_cli_exit_codes(tmp_path: Path, capsys) -> None:
    tsp_file, tour = str(INSTANCES / "eil51.tsp"), str(LKH3 / "eil51.5.468.tour")
    out = tmp_path / "e.json"
    assert main(["evaluate", tsp_file, tour, "--robots", "5", "--output", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "instance eil51: 50 sites, 5 robots" in printed and "total cost 468  bound" in printed
    assert "(LKH-3 mTSP tour): valid, 5 of 5 robots used" in printed
    record = json.loads(out.read_text())
    assert record["total_cost"] == 468 and record["lower_bound"] <= 468
    assert record["options"] == {"file": "eil51.5.468.tour"}
    # the record is a solution file too
    inst = tsp("eil51").with_fleet(robots=5)
    assert read_solution(inst, out).total_cost == 468

    def fails(*args: str) -> str:
        assert main(["evaluate", *args]) == 2
        captured = capsys.readouterr()
        assert captured.err.startswith("mrta-opt: error: ") and captured.err.count("\n") == 1
        assert captured.out == ""
        return captured.err

    assert "5 non-empty routes, but eil51 is read with 3 robots" in fails(
        tsp_file, tour, "--robots", "3", "--bound-time", "0"
    )
    assert "over its budget" in fails(tsp_file, tour, "--robots", "5", "--budget", "100")
    bad = tmp_path / "bad.tour"
    bad.write_text("TOUR_SECTION\n1 2 2\n-1\n")
    assert f"{bad}: TOUR_SECTION: node 2 appears twice" in fails(tsp_file, str(bad))
    assert "file not found" in fails(tsp_file, str(tmp_path / "none.sol"))
    assert "--store" in fails(tsp_file, tour, "--robots", "5", "--store", str(tmp_path / "no.db"))
    assert "--bound-time" in fails(tsp_file, tour, "--robots", "5", "--bound-time", "-1")


def test_lkh3_beside_our_solver_in_the_summary(tmp_path: Path, capsys) -> None:
    db = tmp_path / "results.db"
    for name, m, _, path in ROWS:
        args = ["results", "import", str(INSTANCES / f"{name}.tsp"), str(path), "-q"]
        assert main([*args, "--robots", str(m), "--solver", "lkh3", "--store", str(db)]) == 0
    assert capsys.readouterr().out.count("1 new, 0 stored already") == 40
    ours = [("eil51", 3), ("berlin52", 5)]
    with Store(db) as store:
        for name, m in ours:
            inst = tsp(name).with_fleet(robots=m)
            res = mrta_opt.solve(inst, solver="cluster-2opt", bound=1.0)
            store.add(make_row(inst, res, time_limit=None, bound_time=1.0))
        assert len(store) == 42

    table = results.summary(db)
    lkh3, cl = table.loc["lkh3"], table.loc["cluster-2opt"]
    assert (lkh3.runs, lkh3.instances, lkh3.solved) == (40, 40, 1.0)
    assert (cl.runs, cl.instances, cl.solved) == (2, 2, 1.0)
    assert lkh3.solved_best + cl.solved_best >= 40  # every problem has a best, ties count twice
    assert lkh3.solved_best >= 38
    # our bounds give gaps on the two shared problems, for both solvers
    assert 0 <= lkh3.gap_mean <= cl.gap_mean and lkh3.gap_max < 0.05
    assert main(["results", "summary", "--store", str(db)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines[1:]] == ["cluster-2opt", "lkh3"]
