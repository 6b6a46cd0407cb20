"""`mrta-opt bench` as a user runs it: a sweep stopped by SIGINT or SIGTERM leaves no worker
behind and every returned row stored once, and the same command resumes it to exactly the rows
of an uninterrupted sweep; failures (a solver that raises, a worker that dies) are reported,
exit 1 and are retried; the Dask path gives the same rows as local processes."""

from __future__ import annotations

import io
import logging
import os
import re
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from helpers import BROKEN, INSTANCES

from mrta_opt.cli import main
from mrta_opt.study.bench_cli import _Progress
from mrta_opt.study.store import Store

SCRIPT = Path(sys.executable).parent / "mrta-opt"  # the installed console script
CLI = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mrta_opt.cli"]
PAPER = [str(INSTANCES / f"paper-s{k}.vrp") for k in range(4)]
CIRCUMSTANCES = {"runtime_s", "load_s", "host", "created"}

#: A deterministic solver whose runs take a while (greedy's answer after a pause), so that a
#: signal lands while runs are under way.
PACED = """
import time
from dataclasses import dataclass

from mrta_opt.solvers.greedy import Greedy


@dataclass
class Paced(Greedy):
    name = "paced"
    pause: float = 0.2

    def _solve(self, instance, ctx):
        time.sleep(self.pause)
        return super()._solve(instance, ctx)
"""


def what(rows) -> dict[str, dict]:
    return {r["key"]: {c: v for c, v in r.items() if c not in CIRCUMSTANCES} for r in rows}


def rows_of(db: Path) -> list[dict]:
    with Store(db, create=False) as store:
        return store.rows()


def count_rows(db: Path) -> int:
    if not db.exists():
        return 0
    try:
        with sqlite3.connect(db, timeout=5) as con:
            return con.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    except sqlite3.Error:  # the store is being created
        return 0


def bench(*args, cwd: Path, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*CLI, "bench", *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=timeout
    )


# --- processes, from /proc -------------------------------------------------------------------


def _stat(pid: int) -> tuple[int, str, int] | None:
    """(parent pid, state, start time) of a live process, None if there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()
    return int(fields[1]), fields[0], int(fields[19])


def descendants(root: int) -> dict[int, int]:
    """Every process below ``root``: pid -> start time (to tell a reused pid)."""
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit() and (st := _stat(int(entry))) is not None:
            parent[int(entry)] = st
    found, frontier = {}, {root}
    while frontier:
        kids = {p for p, (pp, _, _) in parent.items() if pp in frontier and p not in found}
        found.update({p: parent[p][2] for p in kids})
        frontier = kids
    return found


def still_running(family: dict[int, int]) -> list[int]:
    alive = []
    for pid, start in family.items():
        st = _stat(pid)
        if st is not None and st[2] == start and st[1] != "Z":
            alive.append(pid)
    return alive


# --- the kill tests --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("bench")
    (d / "paced.py").write_text(textwrap.dedent(PACED))
    return d


def grid_args(workdir: Path) -> list[str]:
    """36 short runs: 4 instances x (cluster-2opt, greedy, paced) x 3 seeds."""
    return [
        *PAPER,
        "--solvers",
        f"cluster-2opt,greedy,{workdir / 'paced.py'}:Paced",
        "--seeds",
        "0:3",
        "--bound-time",
        "0",
        "--jobs",
        "2",
    ]


@pytest.fixture(scope="module")
def reference(workdir) -> dict[str, dict]:
    """The rows of the grid swept without interruption."""
    done = bench(*grid_args(workdir), "--store", workdir / "reference.db", cwd=workdir)
    assert done.returncode == 0, done.stderr
    assert "36 runs (36 new, 0 already in" in done.stdout
    rows = rows_of(workdir / "reference.db")
    assert len(rows) == 36
    return what(rows)


@pytest.mark.parametrize(
    "sig, to_group",
    [(signal.SIGINT, True), (signal.SIGTERM, False)],
    ids=["SIGINT to the process group (Ctrl-C)", "SIGTERM to the sweep"],
)
def test_interrupted_sweep_resumes_to_the_same_rows(workdir, reference, tmp_path, sig, to_group):
    db = tmp_path / "r.db"
    proc = subprocess.Popen(
        [*CLI, "bench", *grid_args(workdir), "--store", str(db)],
        cwd=workdir,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a shell gives a command
    )
    family: dict[int, int] = {}
    deadline = time.monotonic() + 90
    while count_rows(db) < 3:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no rows after 90 s"
        family.update(descendants(proc.pid))
        time.sleep(0.02)
    family.update(descendants(proc.pid))
    (os.killpg if to_group else os.kill)(proc.pid, sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    last = err.strip().splitlines()[-1]
    m = re.fullmatch(
        r"bench: interrupted after (\d+) of 36 runs; rerun the same command to resume", last
    )
    assert m, err
    assert "Traceback" not in err and out == ""
    # the workers are gone (the forkserver, its workers and the resource tracker)
    assert len(family) >= 3, family
    deadline = time.monotonic() + 10
    while still_running(family) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not still_running(family), f"left behind: {still_running(family)}"
    # every row returned is stored once, and no more were done than said
    rows = rows_of(db)
    assert 3 <= len(rows) == int(m.group(1)) < 36
    assert len({r["key"] for r in rows}) == len(rows)
    assert len({(r["instance"], r["solver"], r["seed"]) for r in rows}) == len(rows)
    assert all(what([r])[r["key"]] == reference[r["key"]] for r in rows)
    # the same command again does the rest: every run once, as the uninterrupted sweep
    again = bench(*grid_args(workdir), "--store", db, cwd=workdir)
    assert again.returncode == 0, again.stderr
    assert f"36 runs ({36 - len(rows)} new, {len(rows)} already in" in again.stdout
    assert what(rows_of(db)) == reference


def test_dask_local_cluster_gives_the_same_rows(workdir, reference, tmp_path):
    pytest.importorskip("distributed")
    db = tmp_path / "dask.db"
    args = [*PAPER[:2], "--solvers", "cluster-2opt,greedy", "--seeds", "0:3", "--bound-time", "0"]
    done = bench(*args, "--scheduler", "local", "--jobs", "2", "--store", db, cwd=workdir)
    assert done.returncode == 0, done.stderr
    assert "12 runs (12 new, 0 already in" in done.stdout
    assert "on Dask (local, 2 workers)" in done.stderr
    rows = what(rows_of(db))
    assert len(rows) == 12 and all(rows[k] == reference[k] for k in rows)
    again = bench(*args, "--scheduler", "local", "--jobs", "2", "--store", db, cwd=workdir)
    assert "12 runs (0 new, 12 already in" in again.stdout


def test_dask_scheduler_by_address(workdir, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    db = tmp_path / "dask.db"
    args = [PAPER[2], "--solvers", "cluster-2opt,greedy", "--seeds", "0:3", "--bound-time", "0"]
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, dashboard_address=None, silence_logs=logging.ERROR
    ) as cluster:
        done = bench(*args, "--scheduler", cluster.scheduler_address, "--store", db, cwd=workdir)
    assert done.returncode == 0, done.stderr
    assert "6 runs (6 new, 0 already in" in done.stdout
    rows = what(rows_of(db))
    assert len(rows) == 6 and all(rows[k] == reference[k] for k in rows)


# --- failures --------------------------------------------------------------------------------


def test_failures_are_reported_exit_1_and_retried(tmp_path):
    (tmp_path / "broken.py").write_text(textwrap.dedent(BROKEN))
    marker = tmp_path / "broken.on"
    marker.touch()
    args = [PAPER[0], "--solvers", "greedy,broken.py:Broken", "--seeds", "0:4", "--jobs", "2"]
    args += ["--bound-time", "0", "--store", "r.db"]
    done = bench(*args, cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    assert (
        done.stdout
        == "bench: 8 runs (6 new, 0 already in r.db), 2 failed, " + (done.stdout.rsplit(", ", 1)[1])
    )
    failed = [line for line in done.stderr.splitlines() if line.startswith("bench: failed: ")]
    assert sorted(failed) == [
        f"bench: failed: {PAPER[0]} broken.py:Broken seed 1: RuntimeError: boom on seed 1",
        f"bench: failed: {PAPER[0]} broken.py:Broken seed 2: worker process killed by SIGKILL",
    ]
    assert "Traceback" not in done.stderr  # -v shows it
    rows = rows_of(tmp_path / "r.db")
    assert sorted((r["solver"], r["seed"]) for r in rows if r["solver"] == "broken") == [
        ("broken", 0),
        ("broken", 3),
    ]
    marker.unlink()  # fixed: the same command retries the two, and only them
    again = bench(*args, cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "8 runs (2 new, 6 already in r.db), 0 failed" in again.stdout
    assert len(rows_of(tmp_path / "r.db")) == 8


# --- output ----------------------------------------------------------------------------------


def test_quiet_prints_the_summary_only(tmp_path, capsys):
    args = ["bench", PAPER[0], "--solvers", "greedy", "--seeds", "0:2", "--bound-time", "0"]
    args += ["--jobs", "0", "--store", str(tmp_path / "r.db")]
    assert main([*args, "-q"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and re.fullmatch(
        r"bench: 2 runs \(2 new, 0 already in .*r\.db\), 0 failed, [\d.]+ s\n", out
    )
    assert main(args) == 0
    out, err = capsys.readouterr()
    assert "2 runs (0 new, 2 already in" in out
    assert err.startswith("bench: 2 runs, 2 already in")


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_rewritten_in_place_on_a_terminal(monkeypatch):
    monkeypatch.setattr("mrta_opt.study.bench_cli.REDRAW_INTERVAL_S", 0.0)

    class Run:
        def label(self):
            return "paper-s0.vrp greedy seed 1"

    stream = _Terminal()
    progress = _Progress(stream, "r.db", show=True, verbose=False)
    progress.jobs = 2
    base = {"total": 3, "new": 0, "skipped": 0, "failed": 0, "elapsed_s": 1.0, "eta_s": None}
    progress({**base, "done": 0})
    progress({**base, "done": 1, "new": 1, "run": Run(), "error": None})
    progress({**base, "done": 2, "failed": 1, "run": Run(), "error": "ValueError: x"})
    progress({**base, "done": 3, "new": 2, "failed": 1, "run": Run(), "error": None})
    progress.close()
    text = stream.getvalue()
    assert text.startswith("bench: 3 runs, 0 already in r.db; running 3 on 2 worker processes\n")
    assert "\rbench: 1/3 runs, 0 failed, 1 s" in text
    assert "bench: failed: paper-s0.vrp greedy seed 1: ValueError: x\n" in text
    assert "\rbench: 3/3 runs, 1 failed, 1 s" in text
    assert text.endswith("\r")  # the progress line erased for the summary
    quiet = _Terminal()
    progress = _Progress(quiet, "r.db", show=False, verbose=False)
    progress({**base, "done": 2, "failed": 1, "run": Run(), "error": "ValueError: x"})
    assert quiet.getvalue() == "bench: failed: paper-s0.vrp greedy seed 1: ValueError: x\n"
