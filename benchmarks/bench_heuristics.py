"""Benchmark: the paper's method and greedy on the bundled paper-scenario instances.

Times each solver in-process (median of ``--repeats`` solves after one warm-up) and prints the
median solve time, cost, load balance and crossings per instance, then a summary with the excess
over the proven optimum, ``(cost - optimum) / optimum`` (:func:`mrta_opt.metrics.excess`), where
``instances/optima.csv`` has it. Times include validation and metrics, not a lower bound.

    python benchmarks/bench_heuristics.py [--solvers cluster-2opt greedy] [--seeds 0 1 ...]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mrta_opt
from mrta_opt.io.optima import proven_optima
from mrta_opt.metrics import excess

ROOT = Path(__file__).resolve().parents[1]


def optima() -> dict[str, float]:
    return proven_optima(ROOT / "instances" / "optima.csv")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--solvers", nargs="+", default=["cluster-2opt", "greedy"])
    ap.add_argument("--seeds", nargs="+", type=int, default=list(range(10)))
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    best = optima()
    print(
        f"{'solver':<14}{'instance':<11}{'median ms':>10}{'cost':>10}{'excess %':>9}"
        f"{'balance':>9}{'cross':>6}"
    )
    summary = {}
    for solver in args.solvers:
        rows = []
        for seed in args.seeds:
            inst = mrta_opt.load_instance(ROOT / "instances" / f"paper-s{seed}.vrp")
            mrta_opt.solve(inst, solver=solver, seed=seed, bound=None)  # warm-up (imports)
            times = []
            for _ in range(args.repeats):
                t = time.perf_counter()
                res = mrta_opt.solve(inst, solver=solver, seed=seed, bound=None)
                times.append(time.perf_counter() - t)
            mt = res.metrics
            over = 100 * excess(mt.total_cost, best[inst.name]) if inst.name in best else None
            rows.append(
                (statistics.median(times), mt.total_cost, over, mt.load_balance, mt.crossings)
            )
            print(
                f"{solver:<14}{inst.name:<11}{1000 * rows[-1][0]:>10.2f}{mt.total_cost:>10.1f}"
                f"{'-' if over is None else f'{over:.1f}':>9}{mt.load_balance:>9.1f}"
                f"{mt.crossings:>6}"
            )
        excesses = [r[2] for r in rows if r[2] is not None]
        summary[solver] = (
            statistics.median(r[0] for r in rows),
            statistics.mean(r[1] for r in rows),
            statistics.mean(excesses) if excesses else None,
            statistics.mean(r[3] for r in rows),
            statistics.mean(r[4] for r in rows),
        )
    print("\nsummary over", len(args.seeds), "instances")
    print(
        f"{'solver':<14}{'median ms':>10}{'mean cost':>11}{'mean excess %':>14}"
        f"{'mean balance':>13}{'mean cross':>11}"
    )
    for solver, (t, c, e, b, x) in summary.items():
        print(
            f"{solver:<14}{1000 * t:>10.2f}{c:>11.1f}{'-' if e is None else f'{e:.1f}':>14}"
            f"{b:>13.1f}{x:>11.1f}"
        )
    if "cluster-2opt" in summary and "greedy" in summary:
        print(
            f"ratio cluster-2opt / greedy median time: "
            f"{summary['cluster-2opt'][0] / summary['greedy'][0]:.2f}"
        )


if __name__ == "__main__":
    main()
