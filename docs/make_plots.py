"""Redraw the pictures in docs/: every plot type on a 49-site, a 1,000-site and a grid instance.

    python docs/make_plots.py            # about a minute; timings vary, so do the traces

Routes: the paper's method on paper-s0 (its crossings), cluster-ls on the grid instance room-s0
(obstacles, paths along the cells, conflicts within 1 cell), cluster-2opt with 30 robots on 1,000
uniform sites (colours and line styles). Traces: every registered solver on paper-s0, and four
on the 1,000 sites. PNGs are reduced to 256 colours to stay small.
"""

from __future__ import annotations

from pathlib import Path

from PIL import Image

import mrta_opt
from mrta_opt import plotting
from mrta_opt.conflicts import find_conflicts
from mrta_opt.generate import paper_instance

DOCS = Path(__file__).resolve().parent
INSTANCES = DOCS.parent / "instances"


def write(fig, name: str) -> None:
    path = DOCS / name
    plotting.save(fig, path)
    Image.open(path).convert("RGB").quantize(colors=256).save(path, optimize=True)
    print(f"{path.relative_to(DOCS.parent)}: {path.stat().st_size // 1024} KB")


def main() -> None:
    paper = mrta_opt.load_instance(INSTANCES / "paper-s0.vrp")
    res = mrta_opt.solve(paper, solver="cluster-2opt", seed=0)
    write(plotting.plot_routes(paper, res), "routes-paper-s0.png")
    names = [n for n in mrta_opt.solvers.available() if n != "subset-dp"]  # <= 18 sites
    runs = [mrta_opt.solve(paper, solver=n, seed=0, time_limit=2) for n in names]
    write(plotting.plot_trace(runs), "trace-paper-s0.png")

    room = mrta_opt.load_instance(INSTANCES / "room-s0.vrp")
    res = mrta_opt.solve(room, solver="cluster-ls", seed=0, time_limit=2)
    conflicts = find_conflicts(room, res.solution, radius=1.0)
    write(plotting.plot_routes(room, res, conflicts=conflicts), "routes-room-s0.png")

    wide = paper_instance(1000, 30, None, seed=0)
    res = mrta_opt.solve(wide, solver="cluster-2opt", seed=0)
    write(plotting.plot_routes(wide, res), "routes-uniform-1000-m30.png")
    big = paper_instance(1000, 8, None, seed=0)
    runs = [
        mrta_opt.solve(big, solver=n, seed=0, time_limit=10)
        for n in ("cluster-2opt", "greedy", "cluster-ls", "ga")
    ]
    write(plotting.plot_trace(runs), "trace-uniform-1000.png")
    write(plotting.plot_routes(big, runs[2]), "routes-uniform-1000.png")


if __name__ == "__main__":
    main()
