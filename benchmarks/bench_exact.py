"""Prove paper instances and TSPLIB single-robot cases with the exact solver, per backend.

Protocol: fixed seed 0 (for the warm start; default ``auto`` = cluster-ls when registered, else
cluster-2opt), fixed time limit per solve, one solve per (instance, backend), run one at a
time. Prints a table: instance, backend, status, value, bound, gap, time, and per backend a
summary of the paper and the uniform cases: how many proved optimal, the median and slowest
time (a solve that ends at its limit counts it) and their ratios to issue 12's targets for
200 sites x 4 robots (median 5 s, every seed 20 s). Record the machine load (``uptime``) with
the figures: the reference machine has 2 shared cores.

Examples
--------
python benchmarks/bench_exact.py                       # paper-s0..s9 with scip and cbc
python benchmarks/bench_exact.py --backend scip --tsplib eil51 berlin52
python benchmarks/bench_exact.py --write-optima instances/optima.csv --backend scip
python benchmarks/bench_exact.py --paper --uniform 200 --uniform-seeds 5 --robots 4 \
    --backend scip --time-limit 150                    # 200 uniform sites, no budget
python benchmarks/bench_exact.py --paper --uniform 200 --uniform-seeds 5 --robots 4 \
    --budget 450 --backend scip --time-limit 60        # the same with a budget that binds
python benchmarks/bench_exact.py --backend scip cbc highs --time-limit 100  # per-backend table

``instances/optima.csv`` (instance, n_robots, budget, value, bound, status, time_s, backend,
formulation) was written by ``python benchmarks/bench_exact.py --backend scip --time-limit 300
--write-optima instances/optima.csv``.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from pathlib import Path

import numpy as np

from mrta_opt.instance import Instance
from mrta_opt.io.tsplib import read
from mrta_opt.solvers import make

ROOT = Path(__file__).resolve().parents[1]
TSPLIB = Path("/work/shared/reference/tsplib")


#: issue 12's targets for the uniform cases: median and slowest proof, seconds
TARGET_MEDIAN_S, TARGET_MAX_S = 5.0, 20.0


def uniform_instance(
    n_sites: int, robots: int, seed: int, budget: float = float("inf")
) -> Instance:
    """``n_sites`` uniform in ``[0, 100]^2`` (seed ``seed``), the depot at the origin, every
    robot used; ``budget`` per robot (the name says it when finite)."""
    xy = np.r_[[[0.0, 0.0]], np.random.default_rng(seed).uniform(0, 100, size=(n_sites, 2))]
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    name = f"uniform{n_sites}-s{seed}" + ("" if np.isinf(budget) else f"-B{budget:g}")
    return Instance(cost=cost, coords=xy, n_robots=robots, budgets=budget, name=name)


def summary(label: str, results: list, targets: bool) -> str:
    """How many of ``results`` were proved optimal (or infeasible), the median and slowest time
    (every solve: one that ends at its limit counts its limit) and, with ``targets``, their
    ratios to the targets."""
    times = [r.runtime_s for r in results]
    proved = sum(r.status.value == "optimal" for r in results)
    infeasible = sum(r.status.value == "infeasible" for r in results)
    median, slowest = statistics.median(times), max(times)
    text = f"{label}: proved optimal {proved}/{len(results)}"
    if infeasible:
        text += f", infeasible {infeasible}"
    if targets:
        text += (
            f", median {median:.2f} s (target {TARGET_MEDIAN_S:g} s: ratio"
            f" {median / TARGET_MEDIAN_S:.2f}), max {slowest:.2f} s (target {TARGET_MAX_S:g} s:"
            f" ratio {slowest / TARGET_MAX_S:.2f})"
        )
    else:
        text += f", median {median:.2f} s, max {slowest:.2f} s"
    gaps = [r.gap for r in results if r.status.value != "optimal" and r.gap is not None]
    if gaps:
        text += f", worst gap left {100 * max(gaps):.2f}%"
    return text


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--backend", nargs="+", default=["scip", "cbc"])
    ap.add_argument(
        "--paper",
        nargs="*",
        type=int,
        default=list(range(10)),
        help="paper-sN seeds from instances/ (default 0..9; none to skip)",
    )
    ap.add_argument("--tsplib", nargs="*", default=[], help="TSPLIB names, one robot")
    ap.add_argument("--uniform", type=int, default=0, help="also N uniform sites, no budget")
    ap.add_argument("--uniform-seeds", type=int, default=3)
    ap.add_argument(
        "--budget",
        type=float,
        default=float("inf"),
        help="each robot's budget on the uniform instances (default: none)",
    )
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--formulation", default="auto")
    ap.add_argument("--warm-start", default="auto", help="heuristic, auto, or none")
    ap.add_argument(
        "--node-cuts",
        choices=["default", "on", "off"],
        default="default",
        help="SCIP: separate subtour/budget cuts at fractional nodes too",
    )
    ap.add_argument("--write-optima", type=Path, help="write proven paper optima to this CSV")
    args = ap.parse_args(argv)

    cases: list[tuple[str, Instance]] = []
    for s in args.paper:
        cases.append((f"paper-s{s}", read(ROOT / "instances" / f"paper-s{s}.vrp")))
    for name in args.tsplib:
        cases.append((name, read(TSPLIB / f"{name}.tsp")))
    for s in range(args.uniform_seeds if args.uniform else 0):
        inst = uniform_instance(args.uniform, args.robots, s, args.budget)
        cases.append((inst.name, inst))

    warm = None if args.warm_start == "none" else args.warm_start
    rows = []
    head = (
        f"{'instance':<24}{'backend':<8}{'status':<12}{'value':>12}{'bound':>12}{'gap':>9}"
        f"{'time_s':>9}"
    )
    print(head)
    print("-" * len(head))
    for backend in args.backend:
        for name, inst in cases:
            extra = {} if args.node_cuts == "default" else {"node_cuts": args.node_cuts == "on"}
            solver = make(
                "milp", backend=backend, formulation=args.formulation, warm_start=warm, **extra
            )
            res = solver.solve(inst, seed=0, time_limit=args.time_limit)
            value = "-" if res.total_cost is None else f"{res.total_cost:.4f}"
            bound = "-" if res.lower_bound is None else f"{res.lower_bound:.4f}"
            gap = "-" if res.gap is None else f"{100 * res.gap:.3f}%"
            print(
                f"{name:<24}{backend:<8}{res.status.value:<12}{value:>12}{bound:>12}{gap:>9}"
                f"{res.runtime_s:>9.2f}",
                flush=True,
            )
            rows.append((name, inst, backend, res))
    for backend in args.backend:
        for kind in ("paper", "uniform"):
            results = [r for n, _, b, r in rows if b == backend and n.startswith(kind)]
            if results:
                print(summary(f"{backend}: {kind}", results, targets=kind == "uniform"))

    if args.write_optima:
        best: dict[str, tuple] = {}
        for name, inst, backend, res in rows:
            if not name.startswith("paper") or res.solution is None:
                continue
            if name not in best or (
                res.status.value == "optimal" and best[name][3].status.value != "optimal"
            ):
                best[name] = (name, inst, backend, res)
        with open(args.write_optima, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(
                [
                    "instance",
                    "n_robots",
                    "budget",
                    "value",
                    "bound",
                    "status",
                    "time_s",
                    "backend",
                    "formulation",
                ]
            )
            for name in sorted(best):
                _, inst, backend, res = best[name]
                w.writerow(
                    [
                        name,
                        inst.n_robots,
                        f"{float(inst.budgets[0]):g}",
                        f"{res.total_cost:.6f}",
                        f"{res.lower_bound:.6f}",
                        res.status.value,
                        f"{res.runtime_s:.2f}",
                        backend,
                        make("milp", formulation=args.formulation).build(inst).name,
                    ]
                )
        print(
            f"wrote {args.write_optima} (python benchmarks/bench_exact.py "
            + " ".join(sys.argv[1:] if argv is None else argv)
            + ")"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
