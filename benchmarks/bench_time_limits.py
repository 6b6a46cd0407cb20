"""Benchmark: does every solver return within its time limit, at every size up to 10,000 sites?

Protocol
    * Instances from the project's generator (:func:`mrta_opt.generate.paper_instance`, seed 0):
      sites uniform in ``[0, 100]^2``, depot at ``(0, 0)``, unrounded Euclidean costs.
      49 sites x 4 robots with budget 500 (the paper's scenario, ``instances/paper-s0.vrp``),
      200 x 4, 1,000 x 8 and 10,000 x 20 without a budget.
    * Time limits (``--limit SIZE=SECONDS`` overrides): 2 s at 49 and 200 sites, 5 s at 1,000,
      20 s at 10,000. The allowance is ``limit + max(0.5 s, 10% of limit)`` (issue 7).
    * Per solver, one untimed warm-up solve on a 12-site instance first, without a time limit
      so that every phase runs (imports, numba JIT compilation, which can take ~15 s on a cold
      cache), then per size the wall time of
      ``solver.solve(instance, seed=0, time_limit=T)``, which includes validation and metrics
      (``finalize``). ``solve_s`` is the solver's own ``runtime_s`` (before ``finalize``), so
      ``wall - solve_s`` is what validation and metrics (crossings) took.
    * Instance generation is not timed (each size is built once). Rows print as they finish;
      ``OVER`` marks a wall time above the allowance. No assertions.

    python benchmarks/bench_time_limits.py                          # every size and solver
    python benchmarks/bench_time_limits.py --sizes 49 200 --solvers greedy ga
    python benchmarks/bench_time_limits.py --sizes 10000 --limit 10000=10
"""

from __future__ import annotations

import argparse
import functools
import gc
import sys
import time

from mrta_opt import solvers
from mrta_opt.generate import paper_instance

#: sites -> (robots, budget, default time limit in seconds)
SIZES: dict[int, tuple[int, float | None, float]] = {
    49: (4, 500.0, 2.0),
    200: (4, None, 2.0),
    1000: (8, None, 5.0),
    10000: (20, None, 20.0),
}
DEFAULT_SOLVERS = [
    "cluster-2opt",
    "greedy",
    "cluster-ls",
    "ga",
    "ortools-routing",
    "pyvrp",
    "milp",
]


def allowance(limit: float) -> float:
    """The largest acceptable wall time for a solve under ``limit`` seconds (issue 7)."""
    return limit + max(0.5, 0.1 * limit)


@functools.cache
def instance(sites: int):
    robots, budget, _ = SIZES[sites]
    return paper_instance(sites=sites, robots=robots, budget=budget, seed=0)


def warm_up(solver) -> float:
    t = time.perf_counter()
    # no time limit: every solver stops by its own rule on 12 sites, after running (and so
    # compiling) every phase of its search; a time limit could skip phases
    solver.solve(paper_instance(sites=12, robots=3, budget=300.0, seed=1), seed=0)
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", nargs="+", type=int, default=list(SIZES), choices=list(SIZES))
    ap.add_argument("--solvers", nargs="+", default=None, help=f"default: {DEFAULT_SOLVERS}")
    ap.add_argument(
        "--limit", action="append", default=[], metavar="SIZE=SECONDS",
        help="time limit for one size, e.g. --limit 10000=10 (repeatable)",
    )  # fmt: skip
    args = ap.parse_args(argv)

    known = solvers.available()
    names = args.solvers or [s for s in DEFAULT_SOLVERS if s in known]
    unknown = [s for s in names if s not in known]
    if unknown:
        ap.error(f"unknown solver(s) {', '.join(unknown)}; available: {', '.join(known)}")
    limits = {n: SIZES[n][2] for n in SIZES}
    for item in args.limit:
        size, _, value = item.partition("=")
        try:
            limits[int(size)] = float(value)
        except ValueError:
            ap.error(f"--limit: expected SIZE=SECONDS, got {item!r}")

    print(
        f"{'solver':<16} {'sites':>6} {'robots':>6} {'limit':>6} {'wall':>7} {'solve_s':>7} "
        f"{'final':>6} {'allow':>6}  {'':4} {'status':<12} {'cost':>10}  message"
    )
    over = 0
    for name in names:
        solver = solvers.make(name)
        try:
            warm = warm_up(solver)
        except Exception as exc:  # a broken solver is reported, the others still run
            print(f"{name:<16} warm-up failed: {type(exc).__name__}: {exc}")
            continue
        print(f"# {name}: warm-up {warm:.2f} s", file=sys.stderr, flush=True)
        for sites in args.sizes:
            inst = instance(sites)
            limit = limits[sites]
            gc.collect()
            t = time.perf_counter()
            try:
                res = solver.solve(inst, seed=0, time_limit=limit)
                error = None
            except Exception as exc:
                res, error = None, f"{type(exc).__name__}: {exc}"
            wall = time.perf_counter() - t
            late = wall > allowance(limit)
            over += late
            if res is None:
                status, cost, solve_s, message = "error", "-", "-", error
            else:
                status = res.status.value
                cost = "-" if res.solution is None else f"{res.solution.total_cost:.1f}"
                solve_s = f"{res.runtime_s:.2f}"
                message = (res.message or "")[:70]
            final = "-" if res is None else f"{wall - res.runtime_s:.2f}"
            print(
                f"{name:<16} {sites:>6} {inst.n_robots:>6} {limit:>6.1f} {wall:>7.2f} "
                f"{solve_s:>7} {final:>6} {allowance(limit):>6.1f}  {'OVER' if late else '':4} "
                f"{status:<12} {cost:>10}  {message}",
                flush=True,
            )
            del res
    print(f"# {over} solve(s) over the allowance", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
