"""Benchmark: 100,000 sites x 50 robots with no n x n matrix (issue 12, target 5).

Protocol
    * ``--sites`` uniform sites (default 100,000) in ``[0, --side]^2`` (default 1,000,000, the
      square of DIMACS's uniform E100k instances: in a 100 m square, EUC_2D rounds most legs
      between 100,000 neighbours to 0), depot at (0, 0), ``--robots`` robots (default 50), no
      budget, every robot used, EUC_2D; seed ``--seed``. ``--small``: 5,000 sites, 10 robots.
    * Each step in one fresh process, timed in turn:
        - ``write``: :func:`mrta_opt.io.tsplib.write_points` to a ``.tsp`` file;
        - ``read``: :func:`mrta_opt.load_instance` ``(matrix=False)``, a
          :class:`~mrta_opt.points.PointInstance` (the dense reader refuses the file: it says
          how much memory the matrix would need);
        - ``solve``: ``mrta_opt.solve(..., solver="sweep", time_limit=--time-limit)``, which
          includes the validator and the metrics (crossings included) and the bound
          (:func:`mrta_opt.bounds.point_bound`); each also timed alone afterwards;
        - ``plot``: :func:`mrta_opt.plotting.plot_routes` to a PNG.
    * Printed: each step's seconds, the cost, the bound and the gap, the crossings, the peak
      resident memory of the process (``ru_maxrss``), against the targets: a valid, crossing-free
      plan within 600 s and 8 GiB.

    python benchmarks/bench_large.py                      # 100,000 x 50, 540 s search
    python benchmarks/bench_large.py --small
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np

import mrta_opt
from mrta_opt.bounds import point_bound
from mrta_opt.errors import ResourceError
from mrta_opt.io.tsplib import write_points
from mrta_opt.metrics import evaluate

TARGET_S = 600.0
TARGET_GIB = 8.0


def timed(func):
    t = time.perf_counter()
    out = func()
    return out, time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sites", type=int, default=100_000)
    ap.add_argument("--robots", type=int, default=50)
    ap.add_argument("--side", type=float, default=1_000_000.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=540.0)
    ap.add_argument("--small", action="store_true", help="5,000 sites, 10 robots, 20 s")
    ap.add_argument("--plot", help="where to write the route plot (default: a temporary file)")
    args = ap.parse_args()
    if args.small:
        args.sites, args.robots, args.time_limit = 5_000, 10, 20.0

    start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    xy = np.vstack([[0.0, 0.0], rng.uniform(0, args.side, (args.sites, 2))])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"u{args.sites}.tsp"
        _, t_write = timed(lambda: write_points(path, xy, "EUC_2D", robots=args.robots))
        try:
            mrta_opt.load_instance(path)
            dense = "read (it fits here)"
        except ResourceError as exc:
            dense = f"refused: {exc}"
        inst, t_read = timed(lambda: mrta_opt.load_instance(path, matrix=False))
    res, t_solve = timed(
        lambda: mrta_opt.solve(inst, "sweep", seed=args.seed, time_limit=args.time_limit)
    )
    _, t_validate = timed(lambda: mrta_opt.validate(inst, res.solution))
    metrics, t_metrics = timed(lambda: evaluate(inst, res.solution))
    bound, t_bound = timed(lambda: point_bound(inst))

    import matplotlib

    matplotlib.use("Agg")
    from mrta_opt import plotting

    with tempfile.TemporaryDirectory() as tmp:
        out = args.plot or str(Path(tmp) / "routes.png")
        _, t_plot = timed(lambda: plotting.plot_routes(inst, res, out))
    total = time.perf_counter() - start
    peak_gib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 2**30
    dense_gib = 8 * (args.sites + 1) ** 2 / 2**30

    print(
        f"{args.sites} sites x {args.robots} robots, [0, {args.side:g}]^2, EUC_2D, seed "
        f"{args.seed}, sweep time limit {args.time_limit:g} s"
    )
    print(f"  dense reader: {dense}")
    print(f"  write {t_write:.2f} s, read {t_read:.2f} s (no matrix)")
    print(
        f"  solve {t_solve:.1f} s (search {res.runtime_s:.1f} s, status {res.status.value}): "
        f"cost {res.total_cost:.0f}, bound {bound:.0f}, gap {res.gap:.2%}"
    )
    print(
        f"  validate {t_validate:.2f} s, metrics {t_metrics:.2f} s, bound {t_bound:.2f} s, "
        f"plot {t_plot:.2f} s"
    )
    print(
        f"  crossings {metrics.crossings}, robots used {metrics.robots_used}, route costs "
        f"{min(metrics.route_costs):.0f}..{max(metrics.route_costs):.0f}, load balance "
        f"{metrics.load_balance:.0f}"
    )
    print(
        f"  whole run {total:.1f} s (target {TARGET_S:.0f} s: ratio {total / TARGET_S:.2f}), "
        f"peak memory {peak_gib:.2f} GiB (target {TARGET_GIB:.0f}: ratio "
        f"{peak_gib / TARGET_GIB:.2f}); the dense matrix: {dense_gib:.1f} GiB"
    )


if __name__ == "__main__":
    main()
