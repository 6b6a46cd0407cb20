"""The sweep's grid (mrta_opt.study.grid): range syntax, expansion counts and order, option
scoping, keys; and every refusal of `mrta-opt bench`, one line and exit 2 before any row."""

from __future__ import annotations

import itertools
import math
import shutil
import sqlite3

import pytest
from helpers import INSTANCES

from mrta_opt.cli import main
from mrta_opt.errors import InputError
from mrta_opt.generate import paper_instance
from mrta_opt.io import tsplib
from mrta_opt.solvers import make
from mrta_opt.study import grid
from mrta_opt.study.grid import Generated, Run
from mrta_opt.study.store import Store, instance_hash, run_key

P0, P1 = str(INSTANCES / "paper-s0.vrp"), str(INSTANCES / "paper-s1.vrp")


# --- ranges ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, values",
    [
        ("0:5", [0, 1, 2, 3, 4]),  # Python's range: the stop excluded
        ("20:201:20", list(range(20, 201, 20))),
        ("5", [5]),
        ("0,3,7", [0, 3, 7]),
        ("0:3,10", [0, 1, 2, 10]),
        ("3,1,3,1", [3, 1]),  # order kept, repeats dropped
        ("10:0:-3", [10, 7, 4, 1]),
    ],
)
def test_parse_range(text, values):
    assert grid.parse_range(text, "--seeds") == values


@pytest.mark.parametrize(
    "text, words",
    [
        ("0:x", "expected START:STOP[:STEP]"),
        ("", "expected START:STOP[:STEP]"),
        ("1:2:3:4", "expected START:STOP[:STEP]"),
        ("0.5", "expected START:STOP[:STEP]"),
        ("5:2", "'5:2' is empty"),
        ("0:5:0", "step 0"),
    ],
)
def test_parse_range_refuses(text, words):
    with pytest.raises(InputError, match="^--seeds: ") as exc:
        grid.parse_range(text, "--seeds")
    assert words in str(exc.value)


def test_parse_numbers():
    assert grid.parse_numbers("400,inf", "--budget") == [400.0, math.inf]
    assert grid.parse_numbers("none,1.5", "--time-limit", none=True) == [None, 1.5]
    with pytest.raises(InputError, match="--budget: expected a number"):
        grid.parse_numbers("none", "--budget")


# --- files -----------------------------------------------------------------------------------


def test_find_files_globs_in_sorted_order_each_file_once():
    found = grid.find_files([str(INSTANCES / "paper-s[3210].vrp"), P0])
    assert [p.rsplit("/", 1)[1] for p in found] == [f"paper-s{k}.vrp" for k in range(4)]
    with pytest.raises(InputError, match=r"zz\*\.vrp: no file matches"):
        grid.find_files([str(INSTANCES / "zz*.vrp")])
    with pytest.raises(InputError, match="missing.vrp: no such file"):
        grid.find_files(["missing.vrp"])
    with pytest.raises(InputError, match="is a directory"):
        grid.find_files([str(INSTANCES)])


# --- expansion -------------------------------------------------------------------------------


def test_expand_counts_and_order():
    files = [P0, P1]
    robots, budgets, solvers = [3, 4], [400.0, math.inf], ["cluster-2opt", "greedy"]
    limits, seeds = [None, 1.0], [0, 1, 2]
    runs = grid.expand(
        files,
        solvers=solvers,
        seeds=seeds,
        robots=robots,
        budgets=budgets,
        time_limits=limits,
        bound_time=0,
    )
    assert len(runs) == 2 * 2 * 2 * 2 * 2 * 3
    expected = itertools.product(files, robots, budgets, solvers, limits, seeds)
    got = [(r.source, r.robots, r.budget, r.solver, r.time_limit, r.seed) for r in runs]
    assert got == list(expected)  # sources outer ... seeds inner
    assert all(r.bound_time == 0 and not r.allow_idle and not r.uncross for r in runs)
    assert grid.expand(files, solvers=solvers, seeds=seeds) == grid.expand(
        files, solvers=solvers, seeds=seeds
    )


def test_expand_generated():
    sources = grid.generated([20, 49], [0, 1, 2])
    assert sources == [Generated(n, s) for n in (20, 49) for s in (0, 1, 2)]
    runs = grid.expand(sources, solvers=["greedy"], seeds=[0, 1])
    assert len(runs) == 2 * 3 * 2 and {r.robots for r in runs} == {4}  # generate's default
    runs = grid.expand(sources, solvers=["greedy"], robots=[3, 4, 5])
    assert len(runs) == 6 * 3
    # the paper's scenario gets its budget, other sizes none, as `mrta-opt generate`
    paper = grid.load(Run(Generated(49, 3), "greedy", robots=4))
    assert paper.name == "paper-s3" and set(paper.budgets) == {500.0}
    assert instance_hash(paper) == instance_hash(paper_instance(seed=3))
    small = grid.load(Run(Generated(20, 0), "greedy", robots=3))
    assert small.n_sites == 20 and small.n_robots == 3 and set(small.budgets) == {math.inf}
    room = grid.generated([10], [1], str(INSTANCES / "room-32-32-4.map"))[0]
    inst = grid.load(Run(room, "greedy", robots=2))
    assert inst.n_sites == 10 and inst.edge_weight_type == "GRID" and inst.paths


def test_options_go_to_the_solvers_that_have_them():
    runs = grid.expand(
        [P0],
        solvers=["cluster-2opt", "cluster-ls", "greedy"],
        options={"max_iter": 50, "stall": 20, "cluster-ls.stall": 30, "n_init": 2},
    )
    by_solver = {r.solver: r.options for r in runs}
    assert by_solver == {
        "cluster-2opt": {"max_iter": 50, "n_init": 2},
        "cluster-ls": {"stall": 30},  # SOLVER.KEY wins over KEY, whatever the order
        "greedy": {},
    }


@pytest.mark.parametrize(
    "options, words",
    [
        ({"bogus": 1}, "-O bogus: no solver of cluster-2opt, greedy has option 'bogus'"),
        ({"cluster-ls.stall": 3}, "-O cluster-ls.stall: cluster-ls is not one of --solvers"),
        ({"greedy.max_iter": 3}, "-O greedy.max_iter: solver greedy has no option 'max_iter'"),
    ],
)
def test_options_refused(options, words):
    with pytest.raises(InputError) as exc:
        grid.expand([P0], solvers=["cluster-2opt", "greedy"], options=options)
    assert str(exc.value).startswith(words)


# --- check: keys -----------------------------------------------------------------------------


def test_check_keys_runs_as_the_store_does(tmp_path):
    runs = grid.check(
        grid.expand(
            [P0],
            solvers=["cluster-2opt", "greedy"],
            seeds=[0, 1],
            robots=[3],
            budgets=[600.0],
            options={"n_init": 2},
            time_limits=[2.0],
            bound_time=0,
        )
    )
    assert len({r.key for r in runs}) == len(runs) == 4
    inst = tsplib.read(P0, robots=3, budget=600.0)  # the reader with the overrides
    for r in runs:
        assert r.instance_hash == instance_hash(inst)
        assert r.solver_name == r.solver
        assert r.settings == make(r.solver, **r.options).options()  # defaults included
        assert r.key == run_key(r.instance_hash, r.solver, r.settings, r.seed, 2.0, 0, False)
    assert runs[0].settings["n_init"] == 2 and runs[0].settings["max_iter"] == 100
    assert runs[0].instance_file == P0
    # one problem under two names is one problem: its runs go once
    copy = tmp_path / "copy.vrp"
    shutil.copy(P0, copy)
    both = grid.check(grid.expand([P0, str(copy)], solvers=["greedy"], seeds=[0, 1]))
    assert [r.source for r in both] == [P0, P0]


def test_check_refuses_a_malformed_file(tmp_path):
    bad = tmp_path / "bad.vrp"
    bad.write_text("NAME : bad\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n")
    with pytest.raises(InputError, match="bad.vrp: DIMENSION: 3 declared but NODE_COORD_SEC"):
        grid.check(grid.expand([str(bad)], solvers=["greedy"]))


@pytest.mark.parametrize(
    "change, words",
    [
        ({"seed": -1}, "seed: must be a non-negative integer"),
        ({"time_limit": -1.0}, "time_limit: must be > 0 seconds"),
        ({"time_limit": 0.0}, "time_limit: must be > 0 seconds"),
        ({"robots": 0}, "--robots: must be an integer >= 1"),
        ({"budget": -5.0}, "--budget: must be >= 0"),
        ({"budget": math.nan}, "--budget: must be >= 0"),
        ({"bound_time": -1.0}, "--bound-time: must be >= 0"),
        ({"solver": "nope"}, "solver: unknown solver 'nope'"),
        ({"options": {"restarts": 2}}, "solver greedy: unknown option(s) restarts"),
        ({"solver": "cluster-ls", "options": {"stall": -3}}, "stall: must be"),
        ({"source": Generated(0)}, "--sites: must be >= 1"),
    ],
)
def test_check_refuses(change, words):
    run = Run(P0, "greedy")
    with pytest.raises(InputError) as exc:
        grid.check([grid.dataclasses.replace(run, **change)])
    assert str(exc.value).startswith(words), str(exc.value)


# --- the command line refuses a bad grid before any row ----------------------------------------


def refused(capsys, tmp_path, *args, store=None) -> str:
    """Run `mrta-opt bench ARGS`: exit 2 with one line; the store untouched."""
    db = store or tmp_path / "r.db"
    code = main(["bench", "--jobs", "1", "--store", str(db), *map(str, args)])
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and err.count("\n") == 1 and err.startswith("mrta-opt: error: "), err
    if store is None:
        assert not db.exists(), "a refused grid must not create the store"
    return err


@pytest.mark.parametrize(
    "args, words",
    [
        ([P0, "--solvers", "nope"], "unknown solver 'nope'"),
        ([P0, "--solvers", "greedy,cluster-ls", "-O", "bogus=1"], "has option 'bogus'"),
        ([P0, "--solvers", "greedy", "-O", "cluster-ls.stall=3"], "not one of --solvers"),
        ([P0, "--solvers", "cluster-ls", "-O", "stall=-3"], "stall: must be"),
        ([P0, "--solvers", "greedy", "-O", "stall"], "expected [SOLVER.]KEY=VALUE"),
        (["/no/such.vrp", "--solvers", "greedy"], "/no/such.vrp: no such file"),
        ([str(INSTANCES / "zz*.vrp"), "--solvers", "greedy"], "no file matches"),
        ([P0, "--solvers", "greedy", "--time-limit", "-1"], "must be > 0 seconds"),
        ([P0, "--solvers", "greedy", "--time-limit", "1,x"], "--time-limit: expected"),
        ([P0, "--solvers", "greedy", "--budget", "-5"], "--budget: must be >= 0"),
        ([P0, "--solvers", "greedy", "--robots", "0"], "--robots: must be an integer >= 1"),
        ([P0, "--solvers", "greedy", "--seeds", "0:x"], "--seeds: expected START:STOP"),
        ([P0, "--solvers", "greedy", "--seeds", "5:2"], "--seeds: '5:2' is empty"),
        ([P0, "--solvers", "greedy", "--seeds", "-1"], "seed: must be a non-negative"),
        ([P0, "--solvers", "greedy", "--bound-time", "-1"], "--bound-time: must be >= 0"),
        ([P0, "--solvers", "greedy", "--jobs", "-1"], "--jobs: must be >= 0"),
        (["--solvers", "greedy"], "no instances"),
        (["--sites", "0", "--solvers", "greedy"], "--sites: must be >= 1"),
        (["--instance-seeds", "0:3", "--solvers", "greedy"], "needs --sites"),
        (["--sites", "20", "--map", "no.map", "--solvers", "greedy"], "--map no.map: no such"),
        ([P0, "--solvers", "no/such.py:Cls"], "no such file no/such.py"),
    ],
)
def test_bench_refuses_a_bad_grid(capsys, tmp_path, args, words):
    err = refused(capsys, tmp_path, *args)
    assert words in err, err


def test_bench_refuses_a_malformed_file(capsys, tmp_path):
    bad = tmp_path / "bad.vrp"
    bad.write_text("NAME : bad\nTYPE : CVRP\n")
    assert "bad.vrp: DIMENSION: missing" in refused(capsys, tmp_path, bad, "--solvers", "greedy")


def test_bench_refuses_a_store_it_cannot_write(capsys, tmp_path):
    err = refused(capsys, tmp_path, P0, "--solvers", "greedy", store=tmp_path / "no" / "r.db")
    assert "--store" in err and "cannot write: no directory" in err
    assert not (tmp_path / "no").exists()
    err = refused(capsys, tmp_path, P0, "--solvers", "greedy", store=tmp_path)
    assert "is a directory" in err
    junk = tmp_path / "junk.db"
    junk.write_text("not a database, but somebody's file\n")
    err = refused(capsys, tmp_path, P0, "--solvers", "greedy", store=junk)
    assert "not a results store" in err
    assert junk.read_text() == "not a database, but somebody's file\n"


def test_bench_refuses_a_store_of_a_newer_schema(capsys, tmp_path):
    db = tmp_path / "new.db"
    Store(db).close()
    with sqlite3.connect(db) as con:
        con.execute("UPDATE meta SET value='99' WHERE name='schema_version'")
    err = refused(capsys, tmp_path, P0, "--solvers", "greedy", store=db)
    assert "newer mrta-opt (store schema 99" in err
    with sqlite3.connect(db) as con:
        assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 0


def test_bench_without_solvers_is_a_usage_error(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["bench", P0, "--store", str(tmp_path / "r.db")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "the following arguments are required: --solvers" in err
    assert not (tmp_path / "r.db").exists()
