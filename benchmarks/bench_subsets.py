"""Benchmark: the subset DP's assignment (first robot in ``2^n``, robots alike on the subsets
with the lowest site) against the plain ``3^n``-per-robot assignment it replaced, in the same
run.

Protocol: uniform sites in ``[0, 100]^2`` (numpy ``default_rng(seed)``), depot at the
origin, Euclidean costs, every robot used; per size, the fleet alike (one budget, 1.5 times
the farthest round trip, so that some subsets are over it) and, with ``--own-costs``, robots
with cost matrices of their own (the costs times a factor in ``[1, 1.5]`` per robot and arc:
not alike, so only the first robot's shortcut applies). Each variant solves once untimed
(compilation), then is timed as the median of ``--repeats`` whole :func:`solve_subsets`
calls (Held-Karp and the assignment), for both objectives with ``--makespan``. Printed: both
times, their ratio and whether the two optima are equal (to 1e-9 relative); exits 1 if they
differ.

    python benchmarks/bench_subsets.py                       # 16 and 18 sites x 2, 4, 8
    python benchmarks/bench_subsets.py --small               # CI: 14 sites x 2, 4
    python benchmarks/bench_subsets.py --own-costs --makespan
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from numba import njit

from mrta_opt.instance import Instance
from mrta_opt.search import subsets as S


@njit(cache=True)
def _plain(weight, allow_empty, use_max):  # pragma: no cover - compiled
    """The assignment before: every submask of every mask for every robot but the last;
    ``+`` or, with ``use_max``, ``max`` (the makespan)."""
    m, full = weight.shape
    inf = np.inf
    g = np.full(full, inf)
    g[0] = 0.0
    choice = np.zeros((m, full), dtype=np.int32)
    for k in range(m):
        h = np.full(full, inf)
        w = weight[k]
        for mask in range(full):
            if k == m - 1 and mask != full - 1:
                continue
            sub = mask
            while True:
                if (sub != 0 or allow_empty) and w[sub] < inf:
                    rest = g[mask ^ sub]
                    if use_max:
                        val = rest if rest > w[sub] else w[sub]
                    else:
                        val = rest + w[sub]
                    if val < h[mask]:
                        h[mask] = val
                        choice[k, mask] = sub
                if sub == 0:
                    break
                sub = (sub - 1) & mask
        g = h
    return g[full - 1], choice


def plain_assign(weight, allow_empty, alike):
    return _plain(weight, allow_empty, False)


def plain_assign_max(weight, allow_empty, alike):
    return _plain(weight, allow_empty, True)


def instance(n: int, m: int, own_costs: bool, objective: str, seed: int) -> Instance:
    rng = np.random.default_rng(seed)
    xy = np.r_[[[0.0, 0.0]], rng.uniform(0, 100, size=(n, 2))]
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    budget = 1.5 * float((cost[0, 1:] + cost[1:, 0]).max())
    extra = {}
    if own_costs:
        extra["robot_costs"] = cost[None] * rng.uniform(1.0, 1.5, size=(m, n + 1, n + 1))
    return Instance(cost=cost, coords=xy, n_robots=m, budgets=budget, objective=objective, **extra)


def timed(inst: Instance, plain: bool, repeats: int) -> tuple[float, float]:
    saved = S._assign, S._assign_max
    if plain:
        S._assign, S._assign_max = plain_assign, plain_assign_max
    try:
        value, _ = S.solve_subsets(inst)
        times = []
        for _ in range(repeats):
            t = time.perf_counter()
            S.solve_subsets(inst)
            times.append(time.perf_counter() - t)
    finally:
        S._assign, S._assign_max = saved
    return value, statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sites", type=int, nargs="+", default=[16, 18])
    ap.add_argument("--robots", type=int, nargs="+", default=[2, 4, 8])
    ap.add_argument("--own-costs", action="store_true", help="also robots with own matrices")
    ap.add_argument("--makespan", action="store_true", help="also the makespan")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--small", action="store_true", help="CI: 14 sites x 2 and 4 robots")
    args = ap.parse_args(argv)
    if args.small:
        args.sites, args.robots = [14], [2, 4]

    fleets = [False, True] if args.own_costs else [False]
    objectives = ["sum", "makespan"] if args.makespan else ["sum"]
    head = f"{'sites':>5} {'robots':>6} {'fleet':<9} {'objective':<9} {'value':>10} "
    head += f"{'plain s':>9} {'now s':>9} {'ratio':>7}  same"
    print(head)
    bad = 0
    for n in args.sites:
        for m in args.robots:
            for own in fleets:
                for objective in objectives:
                    inst = instance(n, m, own, objective, args.seed)
                    old, t_old = timed(inst, True, args.repeats)
                    new, t_new = timed(inst, False, args.repeats)
                    same = old == new or abs(old - new) <= 1e-9 * max(1.0, abs(old))
                    bad += not same
                    print(
                        f"{n:>5} {m:>6} {'own' if own else 'alike':<9} {objective:<9} "
                        f"{new:>10.3f} {t_old:>9.3f} {t_new:>9.3f} {t_old / t_new:>7.1f}  "
                        f"{'yes' if same else 'NO'}",
                        flush=True,
                    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
