"""Benchmark: `mrta-opt bench` sweeps, one worker against two, and the store's cost per row.

Protocol
    * The grid: the ten paper-scenario instances (``instances/paper-s0..s9.vrp``, 49 sites, 4
      robots, budget 500) x {``cluster-2opt``, ``cluster-ls`` with ``-O cluster-ls.stall=None``
      (its 1000 ruin-and-recreate rounds, about 0.25 s)} x seeds 0..9 = 200 runs,
      ``--bound-time 0``, no time limit: every run stops by its own rule, so the work is the same
      whatever the number of workers (a time-limited run would take its limit on any share of a
      core, and flatter the speed-up).
    * Each sweep is the command a user runs, in a fresh process, into a fresh store:
      ``mrta-opt bench ... --jobs J --store FRESH.db -q``; wall time from start to exit
      (start-up, checking the grid, starting and warming the workers included). ``--jobs 1`` and
      ``--jobs 2`` alternate ``--repeats`` times, so a busy spell of the machine spreads over
      both; the figure is the median, the ratio is of the medians (target: >= 1.7 on two cores).
      The two stores must hold the same rows (all columns but runtime, loading, host, time).
    * Per-run overhead: 200 ``greedy`` runs (about 1 ms each) with ``--jobs 2``: the sweep's
      own seconds (its summary line) per run, what the machinery costs beyond the solves.
    * The store: ``Store.add`` of the 200 rows into a fresh store next to the others (one
      transaction each, WAL, synchronous=NORMAL), ms per row (target: <= 5 ms).

    python benchmarks/bench_sweep.py [--repeats 2]
    python benchmarks/bench_sweep.py --small   # CI smoke run: 2 instances, 12 runs, 1 repeat
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = Path(sys.executable).parent / "mrta-opt"  # the installed console script
CLI = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mrta_opt.cli"]
CIRCUMSTANCES = {"runtime_s", "load_s", "host", "created"}


def grids(small: bool) -> tuple[list[str], list[str]]:
    """(the timed grid, the overhead grid) as `mrta-opt bench` arguments."""
    files = [str(ROOT / "instances" / f"paper-s{k}.vrp") for k in range(2 if small else 10)]
    seeds = "0:3" if small else "0:10"
    timed = [*files, "--solvers", "cluster-2opt,cluster-ls", "-O", "cluster-ls.stall=None"]
    timed += ["--seeds", seeds, "--bound-time", "0"]
    overhead = [*files, "--solvers", "greedy", "--seeds", "0:3" if small else "0:20"]
    overhead += ["--bound-time", "0"]
    return timed, overhead


def sweep(args: list[str], store: Path, jobs: int) -> tuple[float, float, str]:
    """(wall seconds, the sweep's own seconds, summary line) of one `mrta-opt bench`."""
    t = time.perf_counter()
    proc = subprocess.run(
        [*CLI, "bench", *args, "--jobs", str(jobs), "--store", str(store), "-q"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        sys.exit(f"mrta-opt bench --jobs {jobs}: exit {proc.returncode}\n{proc.stderr}")
    line = proc.stdout.strip().splitlines()[-1]
    own = float(re.search(r"([\d.]+) s$", line).group(1))
    return wall, own, line


def rows(store: Path) -> dict[str, dict]:
    from mrta_opt.study.store import Store

    with Store(store, create=False) as db:
        return {r["key"]: {c: v for c, v in r.items() if c not in CIRCUMSTANCES} for r in db.rows()}


def store_cost(source: Path, target: Path) -> tuple[int, float]:
    """(rows, ms per row) of adding ``source``'s rows to a fresh store at ``target``."""
    from mrta_opt.study.store import Store

    with Store(source, create=False) as db:
        all_rows = db.rows()
    with Store(target) as db:
        t = time.perf_counter()
        for row in all_rows:
            db.add(row)
        elapsed = time.perf_counter() - t
    return len(all_rows), 1000 * elapsed / len(all_rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=2, help="sweeps per --jobs value")
    ap.add_argument("--small", action="store_true", help="a 12-run smoke run (CI)")
    args = ap.parse_args()
    repeats = 1 if args.small else args.repeats
    timed, overhead = grids(args.small)
    with tempfile.TemporaryDirectory(prefix="bench_sweep-") as tmp:
        tmp = Path(tmp)
        # untimed: the numba cache filled if cold, the files in the page cache
        sweep(timed[:1] + timed[timed.index("--solvers") :], tmp / "warm.db", 2)
        walls: dict[int, list[float]] = {1: [], 2: []}
        owns: dict[int, list[float]] = {1: [], 2: []}
        stores: dict[int, Path] = {}
        runs = ""
        for k in range(repeats):
            for jobs in (1, 2):
                stores[jobs] = tmp / f"jobs{jobs}-{k}.db"
                wall, own, line = sweep(timed, stores[jobs], jobs)
                walls[jobs].append(wall)
                owns[jobs].append(own)
                runs = line.split(" (")[0].removeprefix("bench: ")
        same = rows(stores[1]) == rows(stores[2])
        _, own, line = sweep(overhead, tmp / "overhead.db", 2)
        n_overhead = int(line.split()[1])
        n_rows, ms = store_cost(stores[1], tmp / "store-cost.db")
    w1, w2 = statistics.median(walls[1]), statistics.median(walls[2])
    o1, o2 = statistics.median(owns[1]), statistics.median(owns[2])
    print(
        f"mrta-opt bench, {runs} (49-site paper instances, cluster-2opt + cluster-ls), "
        f"{os.cpu_count()} CPUs, median of {repeats}"
    )
    print(f"{'':<12}{'wall s':>9}{'sweep s':>9}{'runs/s':>9}")
    n = int(runs.split()[0])
    for jobs, (w, o) in ((1, (w1, o1)), (2, (w2, o2))):
        print(f"--jobs {jobs:<5}{w:>9.2f}{o:>9.2f}{n / w:>9.1f}")
    print(f"speed-up --jobs 2 / --jobs 1: {w1 / w2:.2f}x wall, {o1 / o2:.2f}x sweep (target 1.7x)")
    print(f"rows identical across --jobs 1 and 2: {'yes' if same else 'NO'}")
    print(
        f"overhead: {n_overhead} greedy runs with --jobs 2 in {own:.2f} s: "
        f"{1000 * own / n_overhead:.1f} ms per run, solve included"
    )
    print(f"store: Store.add of {n_rows} rows: {ms:.2f} ms per row (target <= 5 ms)")


if __name__ == "__main__":
    main()
