"""The table of proven optima (``instances/optima.csv``) that the benchmarks measure excess
against (:func:`mrta_opt.metrics.excess`, ``(cost - optimum) / optimum``).

Columns: ``instance, n_robots, budget, value, bound, status, time_s, backend, formulation``, one
row per instance, written by ``benchmarks/bench_exact.py --write-optima``.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path


def read_optima(path: str | os.PathLike[str]) -> dict[str, dict[str, str]]:
    """Rows of the table by instance name; ``{}`` when the file does not exist."""
    path = Path(path)
    if not path.exists():
        return {}
    with path.open(newline="") as f:
        return {row["instance"]: row for row in csv.DictReader(f)}


def proven_optima(path: str | os.PathLike[str]) -> dict[str, float]:
    """Optimal values of the instances whose status is ``optimal``."""
    return {
        name: float(row["value"])
        for name, row in read_optima(path).items()
        if row.get("status") == "optimal"
    }
