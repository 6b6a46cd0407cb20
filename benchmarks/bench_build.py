"""Benchmark: building a large instance (the n x n cost matrix and the Instance's checks).

Protocol
    * Sizes ``--sites`` (default 9,999 and 999 sites, depot added: n = 10,000 and 1,000 nodes);
      ``--small``: 1,999 sites. Uniform points in [0, 100]^2, seed 0, 20 robots, no budget.
    * ``first``: the first build of that size in the process (untimed before), once. At the
      first size it includes the operating system's first supply of that much memory (page
      faults), which a build in a fresh process pays and the repeats below may not: with the
      huge pages numpy asks for, allocating 10,000² floats took 0.06-0.96 s the first time in a
      process here, 0.05 s after. The matrix is built in plain pages
      (:func:`mrta_opt.io.distances._fresh_matrix`), so that this first build costs what the
      others do.
    * Timed, median of ``--repeats`` (default 3), each path in turn in the same run:
        - ``generate``: :func:`mrta_opt.generate.paper_instance` (points, the EXACT_2D matrix,
          the Instance and its checks);
        - ``read``: :func:`mrta_opt.load_instance` of the same instance written as a ``.vrp``
          file (NODE_COORD_SECTION, EXACT_2D), parsing included;
        - ``floor``: ``numpy.full((n, n), 1.0)``, allocating and writing n^2 floats once, the
          least any build of a dense matrix costs on this machine (the baseline of the ratios);
        - ``cdist``: ``scipy.spatial.distance.cdist`` of the points, a library's Euclidean
          matrix, for reference.
    * Checked: ``generate`` and ``read`` give the same matrix, and it equals ``cdist``'s to
      1e-12 (the matrix is computed as sqrt(dx*dx + dy*dy), exactly).
    * The target: 10,000 nodes built in 1 s or less (issue 12, target 3).

    python benchmarks/bench_build.py
    python benchmarks/bench_build.py --small
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

import mrta_opt
from mrta_opt.generate import paper_instance
from mrta_opt.io.tsplib import write

TARGET_S = 1.0
TARGET_NODES = 10_000


def median_time(func, repeats: int):
    times, out = [], None
    for _ in range(repeats):
        out = None  # the previous result freed before the next is built
        t = time.perf_counter()
        out = func()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def row(sites: int, repeats: int) -> None:
    from scipy.spatial.distance import cdist

    n = sites + 1
    generate = partial(paper_instance, sites=sites, robots=20, budget=None, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"u{n}.vrp"
        t = time.perf_counter()
        first = generate()
        t_first = time.perf_counter() - t
        write(first, path)
        first = None
        t_gen, inst = median_time(generate, repeats)
        t_read, read = median_time(partial(mrta_opt.load_instance, path), repeats)
    if not np.array_equal(read.cost, inst.cost):
        raise SystemExit(f"{n} nodes: the file's matrix differs from the generated one")
    read = None
    t_floor, _ = median_time(partial(np.full, (n, n), 1.0), repeats)
    t_cdist, ref = median_time(partial(cdist, inst.coords, inst.coords), repeats)
    err = float(np.max(np.abs(ref - inst.cost)))
    if err > 1e-12:
        raise SystemExit(f"{n} nodes: the matrix is {err:.3g} from cdist's")
    if n == TARGET_NODES:
        worst = max(t_gen, t_read)
        if worst > TARGET_S:
            verdict = f"missed (<= {TARGET_S:.0f} s)"
        elif t_first > TARGET_S:
            verdict = f"met after the first build, missed by it (<= {TARGET_S:.0f} s)"
        else:
            verdict = f"met, the first build too (<= {TARGET_S:.0f} s)"
    else:
        verdict = "-"
    print(
        f"{n:>7}{t_first:>9.3f}{t_gen:>12.3f}{t_read:>9.3f}{t_floor:>9.3f}{t_cdist:>9.3f}"
        f"{t_gen / t_floor:>11.1f}{t_read / t_floor:>12.1f}  {verdict}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sites", type=int, nargs="*", default=[9999, 999])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--small", action="store_true", help="1,999 sites only")
    args = ap.parse_args()
    sizes = [1999] if args.small else args.sites

    print(
        f"{'nodes':>7}{'first s':>9}{'generate s':>12}{'read s':>9}{'floor s':>9}{'cdist s':>9}"
        f"{'gen/floor':>11}{'read/floor':>12}  target"
    )
    for sites in sizes:
        row(sites, args.repeats)


if __name__ == "__main__":
    main()
