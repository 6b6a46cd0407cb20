"""Running sweeps (mrta_opt.study.runner.sweep): rows into one store, resume, failures that store
nothing and are retried, a dead worker replaced, and the same rows whichever way runs are run."""

from __future__ import annotations

import dataclasses
import textwrap

import pytest
from helpers import BROKEN, INSTANCES

from mrta_opt.errors import InputError
from mrta_opt.solvers import register, unregister
from mrta_opt.solvers.greedy import Greedy
from mrta_opt.study import grid, runner
from mrta_opt.study.store import Store

FILES = [str(INSTANCES / f"paper-s{k}.vrp") for k in range(2)]
#: Columns that say where and how fast a run went, not what it found.
CIRCUMSTANCES = {"runtime_s", "load_s", "host", "created"}


def what(rows) -> dict[str, dict]:
    """Rows by key, without the columns that depend on where and when they ran."""
    return {r["key"]: {c: v for c, v in r.items() if c not in CIRCUMSTANCES} for r in rows}


def small_grid(seeds=range(3), **kw) -> list[grid.Run]:
    return grid.check(
        grid.expand(FILES, solvers=["cluster-2opt", "greedy"], seeds=seeds, bound_time=0, **kw)
    )


@pytest.fixture(scope="module")
def pooled(tmp_path_factory):
    """The small grid swept once on two worker processes: (runs, rows, report)."""
    db = tmp_path_factory.mktemp("pooled") / "r.db"
    runs = small_grid()
    events = []
    report = runner.sweep(runs, db, jobs=2, progress=events.append)
    with Store(db) as store:
        rows = store.rows()
    return runs, rows, report, events


def test_sweep_stores_one_row_per_run(pooled):
    runs, rows, report, events = pooled
    assert (report.total, report.new, report.skipped, report.failed) == (12, 12, 0, 0)
    assert report.ok and report.interrupted is None and report.elapsed_s > 0
    assert sorted(r["key"] for r in rows) == sorted(r.key for r in runs)
    assert {(r["instance"], r["solver"], r["seed"]) for r in rows} == {
        (f"paper-s{k}", s, seed)
        for k in range(2)
        for s in ("cluster-2opt", "greedy")
        for seed in range(3)
    }
    assert all(r["status"] == "feasible" and r["lower_bound"] is None for r in rows)
    assert all(r["load_s"] < 0.05 for r in rows), "workers load the solvers before any run"
    # progress: once before the first run, then once per run, counting up to the total
    assert [e["done"] for e in events] == list(range(13))
    assert events[0].get("run") is None and all(e["run"] is not None for e in events[1:])
    assert events[-1]["eta_s"] == 0 and all(e["error"] is None for e in events[1:])


def test_rerun_runs_nothing_new(pooled, tmp_path):
    runs, rows, _, _ = pooled
    db = tmp_path / "r.db"
    with Store(db) as store:
        store.add_all(rows)
    events = []
    report = runner.sweep(runs, db, jobs=2, progress=events.append)
    assert (report.total, report.new, report.skipped) == (12, 0, 12) and report.ok
    assert len(events) == 1 and events[0]["done"] == 12  # the start, and no run
    with Store(db) as store:
        assert len(store) == 12


def test_half_the_seeds_then_all_runs_only_the_rest(pooled, tmp_path):
    _, rows, _, _ = pooled
    db = tmp_path / "r.db"
    first = runner.sweep(small_grid(seeds=[0]), db, jobs=0)
    assert (first.total, first.new) == (4, 4)
    seen = []
    report = runner.sweep(
        small_grid(seeds=range(3)),
        db,
        jobs=0,
        progress=lambda e: seen.append(e["run"].seed) if e.get("run") else None,
    )
    assert (report.total, report.new, report.skipped) == (12, 8, 4)
    assert sorted(seen) == [1, 1, 1, 1, 2, 2, 2, 2]
    with Store(db) as store:  # in this process (jobs=0) as on workers: the same rows
        assert what(store.rows()) == what(rows)


def test_unchecked_runs_are_checked_first(tmp_path):
    runs = grid.expand(FILES[:1], solvers=["greedy"], seeds=[0, 1], bound_time=0)
    report = runner.sweep(runs, tmp_path / "r.db", jobs=0)
    assert report.new == 2
    with pytest.raises(InputError, match="--jobs: must be an integer >= 0"):
        runner.sweep(runs, tmp_path / "r.db", jobs=-2)


def test_failed_runs_store_nothing_and_are_retried(tmp_path):
    solver = tmp_path / "broken.py"
    solver.write_text(textwrap.dedent(BROKEN))
    marker = tmp_path / "broken.on"
    marker.touch()
    runs = grid.check(
        grid.expand(FILES[:1], solvers=["greedy", f"{solver}:Broken"], seeds=range(4), bound_time=0)
    )
    db = tmp_path / "r.db"
    events = []
    report = runner.sweep(runs, db, jobs=2, progress=events.append)
    assert (report.total, report.new, report.failed) == (8, 6, 2) and not report.ok
    reasons = {run.seed: reason for run, reason in report.failures}
    assert reasons == {
        1: "RuntimeError: boom on seed 1",
        2: "worker process killed by SIGKILL",
    }
    failed = {e["run"].seed: e for e in events if e.get("error")}
    assert 'raise RuntimeError("boom on seed 1")' in failed[1]["traceback"]
    assert failed[2]["traceback"] is None  # the worker died: no traceback to show
    with Store(db) as store:
        stored = {(r["solver"], r["seed"]) for r in store.rows()}
    assert stored == {("greedy", s) for s in range(4)} | {("broken", 0), ("broken", 3)}
    # the next sweep tries the failed runs again (fixed now), and only them
    marker.unlink()
    again = runner.sweep(runs, db, jobs=2)
    assert (again.new, again.skipped, again.failed) == (2, 6, 0) and again.ok
    with Store(db) as store:
        assert len(store) == 8


def test_failures_in_this_process(tmp_path):
    solver = tmp_path / "broken.py"
    solver.write_text(textwrap.dedent(BROKEN))
    (tmp_path / "broken.on").touch()
    runs = grid.check(grid.expand(FILES[:1], solvers=[f"{solver}:Broken"], seeds=[0, 1]))
    report = runner.sweep(runs, tmp_path / "r.db", jobs=0)
    assert (report.new, report.failed) == (1, 1)
    assert report.failures[0][1] == "RuntimeError: boom on seed 1"


def test_no_solution_and_infeasible_are_results(tmp_path):
    runs = grid.check(
        grid.expand(FILES[:1], solvers=["greedy"], budgets=[30.0, 60.0], bound_time=0)
    )
    report = runner.sweep(runs, tmp_path / "r.db", jobs=0)
    assert (report.new, report.failed) == (2, 0)
    with Store(tmp_path / "r.db") as store:
        rows = store.rows()
    assert {r["status"] for r in rows} <= {"infeasible", "no_solution"}
    assert all(r["total_cost"] is None and r["message"] for r in rows)


def test_an_edited_file_fails_its_runs(tmp_path):
    path = tmp_path / "p.vrp"
    path.write_text((INSTANCES / "paper-s0.vrp").read_text())
    runs = grid.check(grid.expand([str(path)], solvers=["greedy"], bound_time=0))
    path.write_text((INSTANCES / "paper-s1.vrp").read_text())
    report = runner.sweep(runs, tmp_path / "r.db", jobs=0)
    assert report.failed == 1
    assert "the instance changed since the sweep was planned" in report.failures[0][1]


def test_a_solver_registered_in_main_is_refused_for_workers(tmp_path):
    Main = dataclasses.make_dataclass("Main", [], bases=(Greedy,), namespace={"name": "main"})
    Main.__module__ = "__main__"
    register("test-main-solver", Main)
    try:
        runs = grid.check(grid.expand(FILES[:1], solvers=["test-main-solver"], bound_time=0))
        with pytest.raises(InputError, match="registered in the __main__ script"):
            runner.sweep(runs, tmp_path / "r.db", jobs=2)
        assert runner.sweep(runs, tmp_path / "r.db", jobs=0).new == 1  # in this process: fine
    finally:
        unregister("test-main-solver")


def test_dask_missing_is_one_line(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)  # import fails
    with pytest.raises(InputError) as exc:
        runner.require_dask()
    assert str(exc.value) == "--scheduler needs the dask extra: pip install 'mrta-opt[dask]'"
