"""Benchmark: start-up, what a user waits for from the shell.

Protocol
    * Each command runs ``--repeats`` times in a fresh process (round-robin, so a busy spell
      of the machine spreads over all of them); the figure is the median wall time, and its
      ratio to ``python -c pass`` measured in the same run (the interpreter's own start-up on
      this machine at this moment: compare ratios across runs, not seconds).
    * Commands: ``python -c pass``, ``python -c "import mrta_opt"``, ``mrta-opt solvers``,
      ``mrta-opt solve instances/paper-s0.vrp`` (default solver and lower bound, no plot), the
      same with ``--bound-time 0``, and with ``--solver cluster-ls`` (default stopping rule).
      For the solves, the ``loading`` column is the median of the solver's own report of
      loading its code before its clock started (``Result.load_s``), ``solve`` its
      ``runtime_s``.
    * The numba kernels are cached on disk (``__pycache__``); one untimed run of each command
      first, so a cold cache (compilation) is not measured.

    python benchmarks/bench_startup.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "instances" / "paper-s0.vrp")
SCRIPT = Path(sys.executable).parent / "mrta-opt"  # the installed console script
CLI = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "mrta_opt.cli"]


def commands(out: str) -> dict[str, list[str]]:
    return {
        "python -c pass": [sys.executable, "-c", "pass"],
        "import mrta_opt": [sys.executable, "-c", "import mrta_opt"],
        "mrta-opt solvers": [*CLI, "solvers"],
        "mrta-opt solve paper-s0": [*CLI, "solve", PAPER, "--output", out],
        "  --bound-time 0": [*CLI, "solve", PAPER, "--bound-time", "0", "--output", out],
        "  --solver cluster-ls": [*CLI, "solve", PAPER, "--solver", "cluster-ls", "--output", out],
    }


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {proc.returncode}\n{proc.stdout}{proc.stderr}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = str(Path(tmp) / "result.json")
        cmds = commands(out)
        walls: dict[str, list[float]] = {name: [] for name in cmds}
        reports: dict[str, list[tuple[float, float]]] = {name: [] for name in cmds}
        for cmd in cmds.values():  # untimed: fills the numba cache if it is cold
            _run(cmd)
        for _ in range(args.repeats):
            for name, cmd in cmds.items():
                t = time.perf_counter()
                _run(cmd)
                walls[name].append(time.perf_counter() - t)
                if "--output" in cmd:
                    record = json.loads(Path(out).read_text())
                    reports[name].append((record.get("load_s", 0.0), record["runtime_s"]))
    base = statistics.median(walls["python -c pass"])
    print(f"python {sys.version.split()[0]}, {args.repeats} runs each, median wall seconds")
    print(f"{'command':<26}{'wall s':>8}{'ratio':>8}{'loading s':>11}{'solve s':>9}")
    for name, times in walls.items():
        wall = statistics.median(times)
        mine = reports[name]
        load = f"{statistics.median(r[0] for r in mine):.3f}" if mine else "-"
        solve = f"{statistics.median(r[1] for r in mine):.3f}" if mine else "-"
        print(f"{name:<26}{wall:>8.3f}{wall / base:>8.1f}{load:>11}{solve:>9}")


if __name__ == "__main__":
    main()
