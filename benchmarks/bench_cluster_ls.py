"""Benchmark: ``cluster-ls`` against the paper's method (``cluster-2opt``) in the same run.

Protocol
    * paper-s0..s9 (49 sites, 4 robots, budget 500): instance ``paper-sS`` solved with seed
      ``S`` (``--seeds-per-instance K`` adds seeds ``S+100, S+200, ...``). Per solver and
      instance: median wall time of ``--repeats`` solves after one untimed warm-up, cost, excess
      over the proven optimum (``(cost - optimum) / optimum``, :func:`mrta_opt.metrics.excess`;
      ``instances/optima.csv``, status ``optimal``; ``--prove`` solves the missing ones with
      ``milp`` first), load balance, crossings. Summary: mean excess, mean crossings, mean load
      balance, median time. ``cluster-ls`` runs with its defaults (no time limit: it stops on
      its own stall criterion), unless ``--paper-time-limit`` is given. The last line is issue
      12's target 2: ``cluster-ls`` optimal on how many, the median and the slowest of the
      instances' median times against 50 ms, and the median's ratio to ``cluster-2opt``'s.
    * Held-out (``--held-out LO HI``): the same scenario drawn with seeds ``LO..HI``
      (:func:`mrta_opt.generate.paper_instance`, as ``mrta-opt generate --sites 49 --robots 4
      --budget 500 --seed S``), instances none of the defaults was chosen on, measured the same
      way against ``instances/optima-held-out.csv`` (seeds 10-99, proven by ``milp`` with SCIP
      and again with CBC; ``--prove`` solves missing ones). The summary also counts the solves
      that reach the optimum.
    * Scale (``--scale``, default ``200x4``): uniform sites in ``[0, 100]^2``, depot at the
      origin, no budget, every robot used, seed 0; each solver once with the size's time limit
      (200x4: 1 s, 1000x8: 5 s, 10000x20: 60 s; ``cluster-2opt`` ignores it). Reported: cost,
      excess over the best cost of the run, with ``--bound`` the gap ``(cost - bound) / cost``
      to :func:`mrta_opt.bounds.lower_bound` (:func:`mrta_opt.metrics.gap`), crossings, load
      balance, wall time.
    * Times are wall-clock seconds of ``mrta_opt.solve`` (validation and metrics included; no
      bound: ``bound=None``). The machine may be shared: compare solvers within one run, not
      across runs.

    python benchmarks/bench_cluster_ls.py                         # paper + 200x4
    python benchmarks/bench_cluster_ls.py --held-out 10 99 --no-paper --scale --repeats 1 \
        --seeds-per-instance 3
    python benchmarks/bench_cluster_ls.py --scale 200x4 1000x8 10000x20 --no-paper
    python benchmarks/bench_cluster_ls.py --solvers cluster-ls cluster-2opt pyvrp --bound
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import mrta_opt
from mrta_opt.generate import paper_instance
from mrta_opt.io.optima import proven_optima
from mrta_opt.metrics import excess, gap

ROOT = Path(__file__).resolve().parents[1]
INSTANCES = ROOT / "instances"
#: issue 12's target 2: the paper's ten, each at its proven optimum within this many seconds
TARGET_S = 0.05
SCALES = {"200x4": (200, 4, 1.0), "1000x8": (1000, 8, 5.0), "10000x20": (10_000, 20, 60.0)}


def optima(name: str = "optima.csv") -> dict[str, float]:
    return proven_optima(INSTANCES / name)


def timed(inst, solver, seed, time_limit=None):
    t = time.perf_counter()
    res = mrta_opt.solve(inst, solver=solver, seed=seed, time_limit=time_limit, bound=None)
    return res, time.perf_counter() - t


def paper(args, held_out: bool = False) -> None:
    if held_out:
        lo, hi = args.held_out
        best = optima("optima-held-out.csv")
        insts = [paper_instance(seed=s) for s in range(lo, hi + 1)]
        label = f"held-out paper-s{lo}..s{hi}"
    else:
        best = optima()
        insts = [mrta_opt.load_instance(INSTANCES / f"paper-s{s}.vrp") for s in range(10)]
        label = "paper-s0..s9"
    if args.prove:
        for inst in insts:
            if inst.name not in best:
                res = mrta_opt.solve(inst, solver="milp", seed=0, time_limit=600, bound=None)
                if res.status is mrta_opt.Status.OPTIMAL:
                    best[inst.name] = res.total_cost
                print(f"milp {inst.name}: {res.status.value} {res.total_cost}", flush=True)
    print(
        f"\n{label}{'' if best else ' (no optima: cost only)'}\n"
        f"{'solver':<16}{'instance':<11}{'seed':>5}{'median ms':>10}{'cost':>10}{'excess %':>9}"
        f"{'balance':>9}{'cross':>6}"
    )
    summary = {}
    for solver in args.solvers:
        timed(insts[0], solver, 0, args.paper_time_limit)  # untimed warm-up
        rows = []
        for inst in insts:
            s = int(inst.name.rsplit("-s", 1)[1])  # paper-sS is solved with seed S
            for extra in range(args.seeds_per_instance):
                seed = s + 100 * extra
                times = []
                for _ in range(args.repeats):
                    res, dt = timed(inst, solver, seed, args.paper_time_limit)
                    times.append(dt)
                if res.solution is None:
                    print(f"{solver:<16}{inst.name:<11}{seed:>5}  {res.status.value}")
                    continue
                mt = res.metrics
                over = 100 * excess(mt.total_cost, best[inst.name]) if inst.name in best else None
                rows.append((statistics.median(times), over, mt.load_balance, mt.crossings))
                print(
                    f"{solver:<16}{inst.name:<11}{seed:>5}{1000 * rows[-1][0]:>10.1f}"
                    f"{mt.total_cost:>10.2f}{'-' if over is None else f'{over:.2f}':>9}"
                    f"{mt.load_balance:>9.1f}{mt.crossings:>6}",
                    flush=True,
                )
        excesses = [r[1] for r in rows if r[1] is not None]
        summary[solver] = (
            statistics.mean(excesses) if excesses else None,
            statistics.mean(r[3] for r in rows) if rows else None,
            statistics.mean(r[2] for r in rows) if rows else None,
            statistics.median(r[0] for r in rows) if rows else None,
            len(rows),
            sum(1 for e in excesses if e <= 1e-7),  # percent: within 1e-9 of the optimum
            max(r[0] for r in rows) if rows else None,
        )
    print(
        f"\n{'solver':<16}{'mean excess %':>14}{'mean cross':>11}{'mean balance':>13}"
        f"{'median ms':>10}{'solved':>7}{'optimal':>8}"
    )
    for solver, (e, x, b, t, k, hit, _) in summary.items():
        print(
            f"{solver:<16}{'-' if e is None else f'{e:.3f}':>14}{x:>11.2f}{b:>13.1f}"
            f"{1000 * t:>10.1f}{k:>7}{'-' if e is None else hit:>8}"
        )
    if not held_out and "cluster-ls" in summary and summary["cluster-ls"][0] is not None:
        print(target_line(summary))


def target_line(summary: dict) -> str:
    """Issue 12's target 2 on paper-s0..s9: ``cluster-ls`` at the proven optimum on every one
    within 50 ms (the median and the slowest of the instances' median times against 50 ms; and
    the median against ``cluster-2opt``'s in the same run, the paper's method, when it ran)."""
    e, _, _, t, k, hit, slowest = summary["cluster-ls"]
    line = (
        f"target 2: cluster-ls optimal on {hit}/{k} (the proven optima); median"
        f" {1000 * t:.1f} ms, slowest {1000 * slowest:.1f} ms against {1000 * TARGET_S:.0f} ms"
        f" (ratios {t / TARGET_S:.2f}, {slowest / TARGET_S:.2f})"
    )
    base = summary.get("cluster-2opt")
    if base is not None and base[3]:
        line += f"; {t / base[3]:.1f}x cluster-2opt's median ({1000 * base[3]:.1f} ms)"
    return line


def scale(args) -> None:
    print(
        f"\nscale: uniform [0,100]^2, depot (0,0), no budget, every robot used, seed {args.seed}\n"
        f"{'size':<10}{'solver':<16}{'limit s':>8}{'time s':>8}{'cost':>11}{'excess best %':>14}"
        f"{'gap bound %':>12}{'cross':>6}{'balance':>9}  status"
    )
    for key in args.scale:
        n, m, limit = SCALES[key]
        t = time.perf_counter()
        inst = paper_instance(sites=n, robots=m, budget=None, seed=args.seed)
        build = time.perf_counter() - t
        for solver in args.solvers:  # warm-up on a small instance (imports, compiled kernels)
            timed(paper_instance(30, m, None, 1), solver, 0, 0.2)
        bound = None
        if args.bound:
            from mrta_opt.bounds import lower_bound

            bound = lower_bound(inst, time_limit=args.bound_time)
        rows = []
        for solver in args.solvers:
            res, dt = timed(inst, solver, args.seed, limit)
            rows.append((solver, res, dt))
        costs = [r.total_cost for _, r, _ in rows if r.solution is not None]
        best = min(costs) if costs else None
        for solver, res, dt in rows:
            if res.solution is None:
                print(f"{key:<10}{solver:<16}{limit:>8g}{dt:>8.2f}{'-':>11}  {res.status.value}")
                continue
            mt = res.metrics
            over_best = 100 * excess(mt.total_cost, best)
            to_bound = "-" if bound is None else f"{100 * gap(mt.total_cost, bound):.2f}"
            print(
                f"{key:<10}{solver:<16}{limit:>8g}{dt:>8.2f}{mt.total_cost:>11.2f}"
                f"{over_best:>14.2f}{to_bound:>12}{mt.crossings:>6}{mt.load_balance:>9.1f}"
                f"  {res.status.value}",
                flush=True,
            )
        note = f"  (instance built in {build:.1f} s"
        print(note + ("" if bound is None else f"; lower bound {bound:.2f}") + ")")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--solvers", nargs="+", default=["cluster-ls", "cluster-2opt"])
    ap.add_argument("--no-paper", dest="paper", action="store_false")
    ap.add_argument("--repeats", type=int, default=5, help="timed solves per paper instance")
    ap.add_argument("--seeds-per-instance", type=int, default=1)
    ap.add_argument("--paper-time-limit", type=float, default=None)
    ap.add_argument("--prove", action="store_true", help="milp for optima missing from the csv")
    ap.add_argument(
        "--held-out", type=int, nargs=2, metavar=("LO", "HI"),
        help="also the paper's scenario with seeds LO..HI (optima: instances/optima-held-out.csv)",
    )  # fmt: skip
    ap.add_argument(
        "--scale", nargs="*", default=["200x4"], choices=sorted(SCALES), help="scale runs"
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of the scale instances and runs")
    ap.add_argument("--bound", action="store_true", help="lower bound (gap) for the scale runs")
    ap.add_argument("--bound-time", type=float, default=60.0)
    args = ap.parse_args()
    if args.paper:
        paper(args)
    if args.held_out:
        paper(args, held_out=True)
    if args.scale:
        scale(args)


if __name__ == "__main__":
    main()
