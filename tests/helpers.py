"""Test helpers: small instances built in memory, and where the instance files live."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from mrta_opt.instance import Instance

ROOT = Path(__file__).resolve().parents[1]
INSTANCES = ROOT / "instances"
REFERENCE = ROOT.parent / "shared" / "reference"


def euclidean(coords, **kw) -> Instance:
    """An unrounded Euclidean instance on ``coords`` (the first point is the depot)."""
    c = np.asarray(coords, dtype=float)
    cost = np.hypot(*(c[:, None, :] - c[None, :, :]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=c, **kw)


def stranded() -> Instance:
    """Three sites, two robots, budget 30: each site alone fits (out and back 20), but no robot
    can chain two of them (10 + 14.14 + 10), so there is no plan. The two budgets together (60)
    cover the Held-Karp bound (54.14), so nothing proves that: a search fails with its reason."""
    return euclidean([[0, 0], [10, 0], [-10, 0], [0, 10]], n_robots=2, budgets=30)


def uniform(n_sites: int, seed: int = 0, **kw) -> Instance:
    """Depot at the origin, ``n_sites`` sites uniform in [0, 100]^2."""
    rng = np.random.default_rng(seed)
    return euclidean(np.vstack([[0.0, 0.0], rng.uniform(0, 100, (n_sites, 2))]), **kw)


def benchmark_script(name: str):
    """The module ``benchmarks/<name>.py``, loaded from its file (benchmarks is no package)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def paper_files() -> list[Path]:
    """The bundled paper-scenario instances, seed order."""
    found = [p for p in INSTANCES.glob("paper-s*.vrp") if re.fullmatch(r"paper-s\d+", p.stem)]
    return sorted(found, key=lambda p: int(p.stem.split("-s")[1]))


#: A plug-in solver file (tests/study): greedy, broken on purpose while a ``broken.on`` file
#: lies beside it: seed 1 raises, seed 2 kills its own process (a crashed worker).
BROKEN = '''
"""Greedy, broken on purpose while the marker file exists: seed 1 raises, seed 2 kills its
own process (a crashed worker)."""

import os
import signal
from dataclasses import dataclass
from pathlib import Path

from mrta_opt.solvers.greedy import Greedy

MARKER = Path(__file__).with_name("broken.on")


@dataclass
class Broken(Greedy):
    name = "broken"

    def _solve(self, instance, ctx):
        if MARKER.exists() and ctx.seed == 1:
            raise RuntimeError("boom on seed 1")
        if MARKER.exists() and ctx.seed == 2:
            os.kill(os.getpid(), signal.SIGKILL)
        return super()._solve(instance, ctx)
'''


def fleet_instance(
    seed: int, objective: str, costs: str, types: bool, max_sites: int = 7, max_robots: int = 3
) -> Instance:
    """A small random instance for the brute-force tests of the split and of ``ga``: Euclidean,
    rounded (no triangle inequality) or an asymmetric matrix; ``costs`` ``"identical"``,
    ``"speeds"`` or ``"matrices"`` (one per robot); with ``types``, sensors from A, B, C per
    robot and sites needing one or two types some robot carries; budgets none, one for all, or
    per robot, from loose to binding; idle robots allowed or not."""
    rng = np.random.default_rng(seed)
    n_sites, m = int(rng.integers(1, max_sites + 1)), int(rng.integers(1, max_robots + 1))
    xy = rng.uniform(0, 100, (n_sites + 1, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    kind = int(rng.integers(3))
    if kind == 1:
        cost = np.floor(cost / 20 + 0.5) * 20
    elif kind == 2:
        cost = rng.integers(0, 60, cost.shape).astype(float)
    kw: dict = {"cost": cost, "coords": xy if kind == 0 else None, "n_robots": m}
    if costs == "speeds":
        kw["robot_speeds"] = rng.choice([0.5, 1.0, 1.5, 2.0], m)
    elif costs == "matrices":
        kw["robot_costs"] = np.stack([cost * rng.uniform(0.5, 2, cost.shape) for _ in range(m)])
    if types:
        sensors = [frozenset(t for t in "ABC" if rng.random() < 0.5) or {"A"} for _ in range(m)]
        sensors = [frozenset(s) for s in sensors]
        need = []
        for _ in range(n_sites):
            carried = sorted(sensors[int(rng.integers(m))])
            size = int(rng.integers(1, min(2, len(carried)) + 1))
            need.append(frozenset(rng.choice(carried, size, replace=False)))
        kw["site_types"] = [frozenset(), *need]
        kw["robot_sensors"] = sensors
    kw["allow_idle"] = bool(rng.integers(2))
    kw["objective"] = objective
    base = Instance(**kw)
    trips = np.array([[base.route_length([s], k) for s in base.sites] for k in range(m)])
    how = int(rng.integers(4))
    if how == 1:
        return base.with_fleet(budget=float(trips.max() * rng.uniform(0.8, 2.5)))
    if how >= 2:
        budgets = [float(trips[k].max() * rng.uniform(0.6, 2.5)) for k in range(m)]
        return base.with_fleet(budget=budgets)
    return base


def random_fleets(count: int, costs: str, types: bool):
    """``count`` small min-sum :func:`fleet_instance` draws, each with a random plan: every
    site on a robot drawn at random (budgets and sensors not checked), as ``(instance,
    routes)``."""
    for seed in range(count):
        inst = fleet_instance(seed, "sum", costs, types, max_sites=9, max_robots=4)
        owner = np.random.default_rng(seed).integers(inst.n_robots, size=inst.n_sites)
        sites = inst.sites.tolist()
        yield inst, [[s for s, o in zip(sites, owner, strict=True) if o == k]
                     for k in range(inst.n_robots)]  # fmt: skip


def run_cli(capsys, *args):
    """``mrta-opt ARGS`` in this process: ``(exit code, stdout, stderr)``."""
    from mrta_opt.cli import main

    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err
