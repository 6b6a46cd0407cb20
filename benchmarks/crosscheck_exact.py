"""Cross-check of the exact answers: every backend of ``milp`` and the subset DP on the same
random instances, and the heuristics against what they prove.

Protocol
    * Case ``s`` draws from ``numpy.random.default_rng(s)``: ``--sites LO HI`` sites (default
      14-35) and ``--robots LO HI`` robots (default 1-4); coordinates on a 0.1 grid in
      ``[0, 100]^2``, depot a random point; costs of one kind: unrounded Euclidean, TSPLIB
      ``nint`` (not metric), Euclidean times an asymmetric factor in ``[1, 1.4]`` (no
      coordinates), or Euclidean with three sites within 0.3 of the depot; the makespan in one
      case of five, else the total; idle robots allowed in three of ten; a budget of none,
      ``tight`` (1-1.3 times the farthest round trip, often infeasible) or ``mid`` (1.3-2.5
      times it). With ``--features``, also robot speeds or robot cost matrices, budgets per
      robot, service times, measurement types and robot starts (:func:`draw_features`; the
      rest of a case is drawn as without).
    * Solvers: ``milp`` with ``dp_sites=0`` on each backend (``--backends``), the subset DP
      (``milp`` with ``dp_sites=20``) up to 20 sites, and the heuristics of ``--heuristics``,
      each with ``seed=0`` and its time limit (``--limit``, default 20 s for the exact ones,
      ``--heuristic-limit``, default 2 s); a heuristic that does not support what a case has
      is left out of it. Times printed are each solver's clock (loading code, once per
      process, is outside it and shown apart).
    * A case is **wrong** if two proven optima differ (relative 1e-6), a solver says
      infeasible where another has a solution (a heuristic's infeasible is a proof too), a
      lower bound exceeds a proven optimum or a found value, or a solution beats a proven
      optimum. Each case prints one line; the exit
      status is 1 if any case is wrong.

    python benchmarks/crosscheck_exact.py --cases 60 --first 100 --sites 14 19
    python benchmarks/crosscheck_exact.py --cases 40 --first 500 --sites 20 36 \\
        --heuristics cluster-ls ga greedy
    python benchmarks/crosscheck_exact.py --features --cases 80 --first 100 --sites 6 16 \\
        --limit 10 --heuristics cluster-ls ga greedy
    python benchmarks/crosscheck_exact.py --features --cases 100 --sites 1 5 --robots 1 6 \\
        --limit 10 --heuristics cluster-ls ga greedy cluster-2opt
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from mrta_opt.instance import Instance
from mrta_opt.result import Result, Status
from mrta_opt.search.subsets import DP_MAX_SITES
from mrta_opt.solvers import make
from mrta_opt.solvers.base import missing_capabilities
from mrta_opt.solvers.registry import factories

KINDS = ("exact", "nint", "asym", "near")
DP_SITES = DP_MAX_SITES


def draw(
    seed: int, lo: int, hi: int, features: bool = False, robots: tuple[int, int] = (1, 4)
) -> tuple[Instance, str]:
    """Case ``seed``: the instance and a short description of what was drawn (``features``:
    with the fleet's and the tasks' options of :func:`draw_features` too)."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(lo, hi + 1)), int(rng.integers(robots[0], robots[1] + 1))
    kind = str(rng.choice(KINDS))
    xy = np.round(rng.uniform(0, 100, size=(n + 1, 2)), 1)
    if kind == "near":
        xy[1:4] = xy[0] + rng.uniform(-0.3, 0.3, size=(min(3, n), 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    if kind == "nint":
        cost = np.floor(cost + 0.5)
    elif kind == "asym":
        cost = cost * rng.uniform(1.0, 1.4, size=cost.shape)
        np.fill_diagonal(cost, 0.0)
    idle = bool(rng.random() < 0.3)
    objective = "makespan" if rng.random() < 0.2 else "sum"
    farthest = float((cost[0, 1:] + cost[1:, 0]).max())
    budget_kind = str(rng.choice(["none", "tight", "mid"]))
    budget = None
    if budget_kind != "none":
        lo, hi = (1.0, 1.3) if budget_kind == "tight" else (1.3, 2.5)
        budget = farthest * float(rng.uniform(lo, hi))
    extra, drawn = draw_features(seed, n, m, cost, budget) if features else ({}, "")
    inst = Instance(
        cost=cost,
        coords=None if kind == "asym" else xy,
        n_robots=m,
        budgets=extra.pop("budgets", budget),
        allow_idle=idle,
        objective=objective,
        name=f"case{seed}",
        **extra,
    )
    what = f"{n:>2} x {m} {kind:<5} {objective:<8} budget {budget_kind:<5}{' idle' if idle else ''}"
    return inst, what + drawn


def draw_features(
    seed: int, n: int, m: int, cost: np.ndarray, budget: float | None
) -> tuple[dict, str]:
    """The options of :class:`Instance` beyond costs and one budget, for case ``seed`` (from a
    generator of their own, so that the rest of the case is drawn as without them): each with
    its own chance, robot speeds in ``[0.6, 1.5]`` or robot cost matrices (the costs times a
    factor in ``[1, 1.5]`` per robot and arc), a budget per robot (0.7-1.3 times the drawn
    one), service times in ``[0, 5]``, two measurement types with sensors per robot (a site
    needs only what one robot carries) and robot starts at sites."""
    rng = np.random.default_rng([seed, 1])
    extra: dict = {}
    words = []
    fleet = rng.random()
    if m > 1 and fleet < 0.3:
        extra["robot_speeds"] = np.round(rng.uniform(0.6, 1.5, size=m), 2)
        words.append("speeds")
    elif m > 1 and fleet < 0.5:
        factor = rng.uniform(1.0, 1.5, size=(m, n + 1, n + 1))
        extra["robot_costs"] = cost[None] * factor
        words.append("robot-costs")
    if budget is not None and m > 1 and rng.random() < 0.5:
        extra["budgets"] = [budget * float(f) for f in rng.uniform(0.7, 1.3, size=m)]
        words.append("budgets/robot")
    if rng.random() < 0.3:
        service = np.round(rng.uniform(0.0, 5.0, size=n + 1), 1)
        service[0] = 0.0
        extra["service_times"] = service
        words.append("service")
    if rng.random() < 0.3:
        sensors = [frozenset(t for t in "ab" if rng.random() < 0.6) for _ in range(m)]
        # what a site needs some robot carries (Instance refuses a site nobody can serve)
        need = [
            frozenset(t for t in "ab" if rng.random() < 0.3) & sensors[rng.integers(m)]
            for _ in range(n)
        ]
        extra["site_types"] = [frozenset(), *need]
        extra["robot_sensors"] = sensors
        words.append("types")
    if rng.random() < 0.2:
        starts = rng.choice(np.arange(1, n + 1), size=min(m, n), replace=False)
        starts = np.r_[starts, np.zeros(m - len(starts), dtype=int)]  # more robots than sites
        extra["robot_starts"] = [int(s) if rng.random() < 0.6 else 0 for s in starts]
        if "site_types" in extra:  # a robot's start site is its own: it must be able to serve it
            for k, s in enumerate(extra["robot_starts"]):
                if s:
                    extra["site_types"][s] &= extra["robot_sensors"][k]
        words.append("starts")
    return extra, "".join(f" {w}" for w in words)


def run(name: str, inst: Instance, limit: float, **options) -> Result | str:
    try:
        return make(name, **options).solve(inst, seed=0, time_limit=limit)
    except Exception as exc:  # a solver's failure is a finding, not the end of the sweep
        return f"{type(exc).__name__}: {exc}"


def verdict(results: dict[str, Result | str], exact: set[str]) -> list[str]:
    """What is wrong with the answers of one case (empty: they agree)."""
    wrong = [f"{k} failed: {r}" for k, r in results.items() if isinstance(r, str)]
    done = {k: r for k, r in results.items() if not isinstance(r, str)}
    proven = {k: r.objective_value for k, r in done.items() if r.status is Status.OPTIMAL}
    proven = {k: v for k, v in proven.items() if k in exact}
    found = {k: r.objective_value for k, r in done.items() if r.solution is not None}
    # every solver's infeasible is a proof (the heuristics prove budgets too short too)
    infeasible = [k for k, r in done.items() if r.status is Status.INFEASIBLE]

    def tol(v: float) -> float:
        return 1e-6 * max(1.0, abs(v))

    if proven and max(proven.values()) - min(proven.values()) > tol(max(proven.values())):
        wrong.append(f"proven optima differ: {proven}")
    if infeasible and found:
        wrong.append(f"{', '.join(infeasible)} infeasible, but {', '.join(found)} found plans")
    best = min(proven.values(), default=None)
    for k, r in done.items():
        if r.lower_bound is None:
            continue
        for ref in ([best] if best is not None else []) + list(found.values()):
            if r.lower_bound > ref + tol(ref):
                wrong.append(f"{k}: bound {r.lower_bound:.10g} above a value {ref:.10g}")
                break
    if best is not None:
        wrong += [
            f"{k}: {v:.10g} below the proven optimum {best:.10g}"
            for k, v in found.items()
            if v < best - tol(best)
        ]
    return wrong


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--first", type=int, default=0, help="seed of the first case")
    ap.add_argument("--sites", type=int, nargs=2, default=[14, 35], metavar=("LO", "HI"))
    ap.add_argument("--robots", type=int, nargs=2, default=[1, 4], metavar=("LO", "HI"))
    ap.add_argument("--backends", nargs="+", default=["scip", "cbc", "highs"])
    ap.add_argument("--heuristics", nargs="*", default=[])
    ap.add_argument("--limit", type=float, default=20.0)
    ap.add_argument("--heuristic-limit", type=float, default=2.0)
    ap.add_argument(
        "--features", action="store_true",
        help="draw robot speeds or costs, budgets per robot, service times, task types, starts",
    )  # fmt: skip
    args = ap.parse_args(argv)

    bad = 0
    for seed in range(args.first, args.first + args.cases):
        inst, what = draw(seed, *args.sites, args.features, tuple(args.robots))
        runs = [(b, "milp", args.limit, {"backend": b, "dp_sites": 0}) for b in args.backends]
        if inst.n_sites <= DP_SITES:
            runs.insert(0, ("dp", "milp", args.limit, {"dp_sites": DP_SITES}))
        # a heuristic that does not support what the case has is left out of it
        runs += [
            (h, h, args.heuristic_limit, {})
            for h in args.heuristics
            if not missing_capabilities(factories()[h], inst)
        ]
        results: dict[str, Result | str] = {}
        cells = []
        for key, name, limit, options in runs:
            t = time.perf_counter()
            results[key] = r = run(name, inst, limit, **options)
            if isinstance(r, str):
                cells.append(f"{key} error {time.perf_counter() - t:.1f}s")
            else:  # the solver's clock; loading code (compiling, once) is outside it
                load = f" +{r.load_s:.0f}s load" if r.load_s and r.load_s >= 1 else ""
                cells.append(f"{key} {r.status.value} {r.runtime_s:.1f}s{load}")
        wrong = verdict(results, {"dp", *args.backends})
        bad += bool(wrong)
        print(f"case {seed:>4}  {what}  {'WRONG' if wrong else 'agree'}  " + ", ".join(cells))
        for line in wrong:
            print(f"    {line}")
        sys.stdout.flush()
    print(f"{args.cases} cases, {bad} wrong")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
