"""Benchmark: min-sum plans where the budget binds, ``cluster-ls`` against its baseline without
restarts that dissolve a route, in the same run.

Protocol
    * Instances: ``paper_instance(sites, robots, budget, seed=i)`` for ``i`` in
      ``0..instances-1`` (what ``mrta-opt generate --sites N --robots M --budget B --seed i``
      writes): uniform sites in ``[0, 100]^2``, depot at the origin, every robot used.
    * Each solver spec (``NAME`` or ``NAME:KEY=VALUE,...`` with the options as ``-O`` reads
      them) solves each instance with seeds ``0..seeds-1``, one solve after the other, with
      ``--time-limit`` (``none``: the solvers' own stopping rules).
    * Reference: per instance, the best cost any solve of the run found (with ``--milp S``,
      also what ``milp`` proves as a lower bound in S seconds, so that the excess over the best
      found is put next to the gap still open). Reported per solver: mean and largest excess
      over that best, the mean of each instance's worst seed, median wall time, and the ratio
      of the mean excess to the first solver's (the baseline).
    * Times are wall-clock seconds of ``mrta_opt.solve`` (validation and metrics included, no
      bound). The machine may be shared: compare solvers within one run.

    python benchmarks/bench_budgets.py                                   # 200 x 4, budget 450
    python benchmarks/bench_budgets.py --time-limit 1
    python benchmarks/bench_budgets.py --sites 1000 --robots 8 --budget 500 --instances 5 \\
        --seeds 2 --time-limit 5
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import mrta_opt
from mrta_opt.cli import _option as parse_option
from mrta_opt.generate import paper_instance

BASELINE = "cluster-ls:dissolve=false"


def parse_spec(spec: str) -> tuple[str, dict]:
    """``NAME`` or ``NAME:KEY=VALUE,...`` -> ``(name, options)``."""
    name, _, rest = spec.partition(":")
    options = dict(parse_option(item) for item in rest.split(",") if item)
    return name, options


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sites", type=int, default=200)
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--budget", type=float, default=450.0)
    ap.add_argument("--instances", type=int, default=10)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--time-limit", default="none", help="seconds, or none (stopping rules)")
    ap.add_argument("--solvers", nargs="+", default=[BASELINE, "cluster-ls"])
    ap.add_argument("--milp", type=float, default=0.0, help="seconds of milp for a bound")
    args = ap.parse_args(argv)
    limit = None if args.time_limit.lower() == "none" else float(args.time_limit)
    specs = [(spec, *parse_spec(spec)) for spec in args.solvers]
    insts = [
        paper_instance(args.sites, args.robots, args.budget, seed=i) for i in range(args.instances)
    ]
    for _, name, options in specs:  # compiled kernels and imports before the clock
        mrta_opt.solve(insts[0], solver=name, seed=0, bound=None, iterations=5, **options)
    costs: dict[str, list[list[float]]] = {spec: [] for spec, _, _ in specs}
    times: dict[str, list[float]] = {spec: [] for spec, _, _ in specs}
    bounds: list[float | None] = []
    for inst in insts:
        for spec, name, options in specs:
            row = []
            for seed in range(args.seeds):
                t = time.perf_counter()
                res = mrta_opt.solve(
                    inst, solver=name, seed=seed, time_limit=limit, bound=None, **options
                )
                times[spec].append(time.perf_counter() - t)
                row.append(res.total_cost if res.solution is not None else float("inf"))
            costs[spec].append(row)
        bound = None
        if args.milp > 0:
            res = mrta_opt.solve(inst, solver="milp", time_limit=args.milp, bound=None)
            bound = res.lower_bound
        bounds.append(bound)
    best = [min(min(costs[spec][i]) for spec, _, _ in specs) for i in range(len(insts))]
    for spec, _, _ in specs:
        failed = sum(c == float("inf") for row in costs[spec] for c in row)
        if failed:
            print(
                f"bench_budgets: {spec} found no plan in {failed} solve(s): a budget of "
                f"{args.budget:g} may be too tight for {args.robots} robots",
                file=sys.stderr,
            )
            return 2
    print(
        f"{args.sites} sites x {args.robots} robots, budget {args.budget:g}, instances "
        f"0..{args.instances - 1}, seeds 0..{args.seeds - 1}, time limit "
        f"{'none' if limit is None else f'{limit:g} s'}"
    )
    print("instance  best found" + ("  milp bound  open gap" if args.milp > 0 else ""))
    for i, b in enumerate(best):
        extra = ""
        if bounds[i] is not None:
            extra = f"  {bounds[i]:10.2f}  {100 * (b - bounds[i]) / b:7.2f}%"
        print(f"{i:8d}  {b:10.2f}{extra}")
    print()
    print(
        "solver                          mean excess   max excess  mean worst  median time  ratio"
    )
    first = None
    for spec, _, _ in specs:
        ex = [[100 * (c / best[i] - 1) for c in row] for i, row in enumerate(costs[spec])]
        mean = statistics.fmean(e for row in ex for e in row)
        first = mean if first is None else first
        ratio = mean / first if first > 0 else (1.0 if mean == 0 else float("inf"))
        worst = statistics.fmean(max(r) for r in ex)
        print(
            f"{spec:30s} {mean:11.3f}% {max(max(r) for r in ex):11.2f}% {worst:10.3f}% "
            f"{statistics.median(times[spec]):10.3f} s  {ratio:5.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
