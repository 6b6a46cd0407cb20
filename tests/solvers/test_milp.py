"""The exact solver ``milp``: options, statuses, time limit, TSPLIB optima."""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np
import pytest
from bruteforce import brute_force

from mrta_opt.errors import SolverError
from mrta_opt.instance import Instance
from mrta_opt.result import Status
from mrta_opt.search.subsets import DP_MAX_SITES
from mrta_opt.solvers import available, make

TSPLIB = Path("/work/shared/reference/tsplib")
BACKENDS = ["scip", "cbc", "highs"]
#: CI runs ``MRTA_SMALL=1 pytest -m slow``: the slow tests then run at a reduced size.
SMALL = os.environ.get("MRTA_SMALL") == "1"
DEFAULT_BACKEND = make("milp").backend


def euclid(points, **kw) -> Instance:
    xy = np.asarray(points, dtype=float)
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    return Instance(cost=cost, coords=xy, **kw)


def tsplib_instance(name: str) -> Instance:
    """A TSPLIB EUC_2D file, first node as depot, one robot (nint distances)."""
    try:
        from mrta_opt.io.tsplib import read

        return read(TSPLIB / f"{name}.tsp")
    except Exception:  # the reader is someone else's; parse coordinates here if it fails
        rows, on = [], False
        for line in (TSPLIB / f"{name}.tsp").read_text().splitlines():
            if line.strip().startswith("NODE_COORD_SECTION"):
                on = True
            elif line.strip() == "EOF":
                break
            elif on and line.strip():
                rows.append([float(v) for v in line.split()[1:3]])
        xy = np.array(rows)
        d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
        return Instance(cost=np.floor(d + 0.5), coords=xy, name=name)


def test_registered():
    assert "milp" in available()


@pytest.mark.parametrize(
    "options, field",
    [
        ({"backend": "gurobi"}, "backend"),
        ({"formulation": "four_index"}, "formulation"),
        ({"threads": 0}, "threads"),
        ({"threads": 1.5}, "threads"),
        # no backend of OR-Tools' build takes a thread count per solve: CBC's build has no
        # threads (it printed "No match for threads" on stdout), HiGHS failed with
        # "threads not supported for HiGHS solver"
        ({"threads": 2}, "threads"),
        ({"threads": 2, "backend": "cbc"}, "threads"),
        ({"threads": 2, "backend": "highs"}, "threads"),
        ({"rel_gap": -0.1}, "rel_gap"),
        ({"rel_gap": 1.0}, "rel_gap"),
        ({"warm_start": "nope"}, "warm_start"),
        ({"root_cuts": -1}, "root_cuts"),
        ({"max_vars": 0}, "max_vars"),
        ({"dp_sites": DP_MAX_SITES + 1}, "dp_sites"),
        ({"dp_hard_sites": DP_MAX_SITES + 1}, "dp_hard_sites"),
        ({"dp_hard_sites": -1}, "dp_hard_sites"),
    ],
)
def test_bad_options(options, field):
    with pytest.raises(SolverError, match=f"^{field}:"):
        make("milp", **options)


def test_two_index_refuses_different_budgets():
    inst = euclid([[0, 0], [1, 0], [0, 1], [1, 1]], n_robots=2, budgets=[10, 20])
    with pytest.raises(SolverError, match="different budgets need three_index"):
        make("milp", dp_sites=0, formulation="two_index").solve(inst)


def test_two_index_refuses_asymmetric():
    cost = np.array([[0, 1, 2], [5, 0, 1], [2, 1, 0]], float)
    with pytest.raises(SolverError, match="symmetric"):
        make("milp", dp_sites=0, formulation="two_index").solve(Instance(cost=cost))


def test_model_too_large_is_an_error_not_a_hang():
    rng = np.random.default_rng(0)
    inst = euclid(rng.uniform(0, 100, (120, 2)), n_robots=20)
    with pytest.raises(SolverError, match="max_vars"):
        make("milp", formulation="three_index", warm_start=None).solve(inst)
    # with a warm start the answer is the heuristic's solution with the Held-Karp bound
    res = make("milp", formulation="three_index").solve(inst, time_limit=2)
    assert res.status in (Status.FEASIBLE, Status.TIME_LIMIT) and res.solution is not None
    assert "max_vars" in res.message and res.lower_bound <= res.total_cost


@pytest.mark.parametrize("backend", BACKENDS)
def test_twelve_sites_on_a_circle(backend):
    """Points in convex position: the optimal tour is the polygon, whatever the order given."""
    rng = np.random.default_rng(3)
    angles = np.sort(rng.uniform(0, 2 * np.pi, 13))
    xy = 50 * np.c_[np.cos(angles), np.sin(angles)]
    perimeter = float(np.hypot(*(xy - np.roll(xy, 1, axis=0)).T).sum())
    order = rng.permutation(13)
    inst = euclid(xy[order])
    res = make("milp", dp_sites=0, backend=backend, warm_start=None).solve(inst)
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(perimeter)
    assert res.gap == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("formulation", ["two_index", "three_index"])
def test_budget_infeasible_is_proven(backend, formulation):
    # each site alone fits the budget, but one robot cannot serve all four
    inst = euclid([[0, 0], [10, 0], [0, 10], [-10, 0], [0, -10]], n_robots=1, budgets=25)
    res = make("milp", dp_sites=0, backend=backend, formulation=formulation, warm_start=None).solve(
        inst
    )
    assert res.status is Status.INFEASIBLE
    assert res.solution is None


@pytest.mark.parametrize("backend", BACKENDS)
def test_service_times_count_against_budgets(backend):
    rng = np.random.default_rng(11)
    xy = rng.uniform(0, 100, (7, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    service = np.r_[0, rng.uniform(5, 20, 6)]
    inst = Instance(
        cost=cost,
        coords=xy,
        n_robots=2,
        service_times=service,
        budgets=0.8 * brute_force(Instance(cost=cost))[0],
        allow_idle=True,
    )
    best, _ = brute_force(inst)
    res = make("milp", dp_sites=0, backend=backend, warm_start=None).solve(inst)
    if math.isinf(best):
        assert res.status is Status.INFEASIBLE
    else:
        assert res.status is Status.OPTIMAL and res.total_cost == pytest.approx(best)


@pytest.mark.parametrize("warm_start", ["cluster-2opt", "greedy", "cluster-ls", "auto"])
def test_warm_start(warm_start):
    if warm_start == "cluster-ls" and "cluster-ls" not in available():
        pytest.skip("cluster-ls not registered")
    rng = np.random.default_rng(5)
    inst = euclid(np.r_[[[50, 50]], rng.uniform(0, 100, (20, 2))], n_robots=3, budgets=250)
    res = make("milp", dp_sites=0, warm_start=warm_start).solve(inst, seed=1)
    ref = make("milp", dp_sites=0, warm_start=None).solve(inst)
    assert res.status is ref.status
    if ref.status is Status.OPTIMAL:
        assert res.total_cost == pytest.approx(ref.total_cost)


def test_auto_warm_start_prefers_cluster_ls():
    from mrta_opt.solvers.milp import _warm_start_name

    expected = "cluster-ls" if "cluster-ls" in available() else "cluster-2opt"
    assert make("milp").warm_start == "auto"
    assert _warm_start_name("auto") == expected
    assert _warm_start_name("greedy") == "greedy" and _warm_start_name(None) is None


@pytest.mark.parametrize("backend", ["cbc", "highs"])
def test_resolve_loop_keeps_the_warm_start_as_cutoff(backend):
    """A warm start that is already optimal is returned (not lost between rounds) and proved."""
    rng = np.random.default_rng(7)
    # budget binding: 532.0 against 496.7 without it
    inst = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (14, 2))], n_robots=2, budgets=330)
    ref = make("milp", backend="scip", warm_start=None).solve(inst, time_limit=30)
    assert ref.status is Status.OPTIMAL
    res = make("milp", dp_sites=0, backend=backend, warm_start="auto").solve(
        inst, seed=0, time_limit=30
    )
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(ref.total_cost)
    # the proof is "nothing cheaper than the cutoff row, best - 1e-6 best": that is the bound
    assert ref.total_cost * (1 - 2e-6) <= res.lower_bound <= res.total_cost


def test_large_sets_use_the_tsp_bound():
    """Sets over the Held-Karp size ask the solver's TSP bound when the 1-tree falls short."""
    from mrta_opt.models import TwoIndex
    from mrta_opt.models.cuts import HELD_KARP_MAX

    rng = np.random.default_rng(1)
    n = HELD_KARP_MAX + 5
    inst = euclid(np.r_[[[0, 0]], rng.uniform(0, 10, (n, 2))], n_robots=2, budgets=1e4)
    form = TwoIndex(inst)
    calls = []

    def oracle(nodes, limit):
        calls.append((list(nodes), limit))
        return 2 * limit  # claims the tour is too long

    form.tsp_bound = oracle
    S = list(range(1, n + 1))
    assert form.needs_two_robots(S)
    assert len(calls) == 1 and calls[0][0][0] == inst.depot
    assert form.needs_two_robots(S) and len(calls) == 1  # cached
    small = list(range(1, HELD_KARP_MAX))
    assert not form.needs_two_robots(small) and len(calls) == 1  # Held-Karp, exact


def test_idle_robots_get_empty_routes():
    inst = euclid([[0, 0], [1, 0], [2, 0], [3, 0]], n_robots=3, allow_idle=True)
    res = make("milp", dp_sites=0, warm_start=None).solve(inst)
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(6.0)
    assert len(res.solution.routes) == 3 and res.solution.robots_used == 1


@pytest.mark.parametrize("backend", BACKENDS)
def test_time_limit_reports_incumbent_and_bound(backend):
    rng = np.random.default_rng(2)
    inst = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (150, 2))], n_robots=6, budgets=330)
    limit = 4.0
    res = make("milp", dp_sites=0, backend=backend).solve(inst, time_limit=limit)
    assert res.status is Status.TIME_LIMIT
    assert res.runtime_s <= 1.1 * limit + 2
    assert res.solution is not None and res.lower_bound is not None
    assert 0 < res.lower_bound <= res.total_cost and res.gap > 0


def _seventeen(**kw) -> Instance:
    rng = np.random.default_rng(7)
    return euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (17, 2))], n_robots=3, **kw)


@pytest.mark.parametrize(
    "kw",
    [
        {"objective": "makespan"},  # the three-index model
        {"budgets": 300.0},  # two-index, with a budget
        {"budgets": [300.0, 400.0, 500.0]},  # budgets per robot: three-index
    ],
)
def test_the_dp_takes_what_the_mip_proves_slowly_up_to_18_sites(kw):
    inst = _seventeen(**kw)
    res = make("milp").solve(inst, time_limit=60)
    assert "subset DP (17 sites <= dp_hard_sites" in res.message
    # a verdict, the one the DP gives when asked for by dp_sites (its answers are checked
    # against brute force in tests/solvers/test_subset_dp.py)
    assert res.status in (Status.OPTIMAL, Status.INFEASIBLE)
    by_dp = make("milp", dp_sites=18).solve(inst, time_limit=60)
    assert by_dp.status is res.status and by_dp.objective_value == res.objective_value


def test_the_mip_keeps_what_it_proves_fast_and_dp_sites_0_turns_the_dp_off():
    easy = make("milp").solve(_seventeen(), time_limit=60)  # two-index, no budget
    assert easy.status is Status.OPTIMAL and "subset DP" not in easy.message
    for options in ({"dp_sites": 0}, {"dp_hard_sites": 0}, {"dp_hard_sites": 16}):
        res = make("milp", **options).solve(_seventeen(budgets=300.0), time_limit=60)
        assert "subset DP" not in res.message, options
    # nor does the DP start when its estimate does not fit the limit (18 x 8: about 4 s)
    rng = np.random.default_rng(3)
    big = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (18, 2))], n_robots=8, budgets=300.0)
    res = make("milp").solve(big, time_limit=1.0)
    assert "subset DP" not in res.message


def test_cbc_limit_is_scaled_to_the_cpu_share(monkeypatch):
    # CBC counts CPU seconds: with three jobs on two cores each gets two thirds of a core, and
    # a limit of 19.2 CPU seconds took 29.4 s on the clock
    from mrta_opt.solvers import milp

    monkeypatch.setattr(milp.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(milp.os, "getloadavg", lambda: (3.0, 3.0, 3.0))
    assert milp._cpu_share() == pytest.approx(2 / 3)
    monkeypatch.setattr(milp.os, "getloadavg", lambda: (1.5, 1.0, 1.0))
    assert milp._cpu_share() == 1.0  # a core to spare
    monkeypatch.setattr(milp.os, "getloadavg", lambda: (500.0, 1.0, 1.0))
    assert milp._cpu_share() == 0.1  # never below a tenth

    def unknown():
        raise OSError("no load average here")

    monkeypatch.setattr(milp.os, "getloadavg", unknown)
    assert milp._cpu_share() == 1.0
    # and the MIP's limit is what the share leaves of the clock's
    seen = []
    monkeypatch.setattr(milp, "_cpu_share", lambda: 0.5)
    inst = euclid([[0, 0], [3, 0], [0, 4], [3, 4]], n_robots=1)
    form = make("milp").build(inst)
    cbc = milp._Cbc(form.model, 0.0)
    set_limit = cbc.solver.SetTimeLimit
    cbc.solver = _Recorder(cbc.solver, seen, set_limit)
    assert cbc.solve(8.0).kind == "optimal"
    assert seen == [4000]


class _Recorder:
    """A pywraplp solver that records the time limits it is given."""

    def __init__(self, solver, seen, set_limit):
        self._solver, self._seen, self._set = solver, seen, set_limit

    def SetTimeLimit(self, ms):  # noqa: N802 (pywraplp's name)
        self._seen.append(ms)
        self._set(ms)

    def __getattr__(self, name):
        return getattr(self._solver, name)


@pytest.mark.slow
@pytest.mark.parametrize("backend", [DEFAULT_BACKEND] if SMALL else BACKENDS)
@pytest.mark.parametrize(
    "name, optimum", [("eil51", 426)] + ([] if SMALL else [("berlin52", 7542)])
)
def test_tsplib_optima(backend, name, optimum):
    inst = tsplib_instance(name)
    assert inst.n_robots == 1
    res = make("milp", dp_sites=0, backend=backend, warm_start=None).solve(inst, time_limit=300)
    assert res.status is Status.OPTIMAL
    assert res.total_cost == pytest.approx(optimum)
    assert res.lower_bound == pytest.approx(optimum)


OPTIMA = Path(__file__).resolve().parents[2] / "instances" / "optima.csv"


def paper_optima() -> dict[str, float]:
    with open(OPTIMA) as fh:
        return {
            r["instance"]: float(r["value"]) for r in csv.DictReader(fh) if r["status"] == "optimal"
        }


HELD_OUT = OPTIMA.parent / "optima-held-out.csv"


def test_held_out_optima_name_the_generated_instances_and_lie_above_their_bounds():
    # the held-out table of bench_cluster_ls.py --held-out: paper_instance(seed=S) for
    # S = 10..99, each value proven (SCIP, checked again by CBC) and above Held-Karp
    from mrta_opt.bounds import held_karp_bound
    from mrta_opt.generate import paper_instance

    with open(HELD_OUT) as fh:
        rows = list(csv.DictReader(fh))
    assert [r["instance"] for r in rows] == [f"paper-s{s}" for s in range(10, 100)]
    for r in rows:
        inst = paper_instance(seed=int(r["instance"][len("paper-s") :]))
        assert inst.name == r["instance"] and r["status"] == "optimal"
        # proven: the bound within milp's optimality tolerance (1e-6 relative) of the value
        value, bound = float(r["value"]), float(r["bound"])
        assert value - 1e-6 * value <= bound <= value + 1e-9
        assert held_karp_bound(inst, time_limit=1.0) <= value


@pytest.mark.slow
def test_held_out_optima_proven_again():
    # the held-out instances where cluster-ls's default rule misses most: by over 1% at some
    # seed (paper-s45, s49), or at every seed it was measured with (paper-s51, s76)
    from mrta_opt.generate import paper_instance

    with open(HELD_OUT) as fh:
        table = {r["instance"]: float(r["value"]) for r in csv.DictReader(fh)}
    for s in (45, 49, 51) + (() if SMALL else (76,)):  # paper-s76: about 19 s here
        res = make("milp").solve(paper_instance(seed=s), seed=0, time_limit=60)
        assert res.status is Status.OPTIMAL
        assert res.total_cost == pytest.approx(table[f"paper-s{s}"], rel=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("backend", [DEFAULT_BACKEND] if SMALL else BACKENDS)
def test_paper_instances_proven_within_60s(backend):
    """The issue's target: every paper instance proved in <= 60 s (CBC included).

    Full size: paper-s0..s9 with every backend; ``MRTA_SMALL=1``: s1 and s2 (the two CBC used
    to time out on) with the default backend.
    """
    from mrta_opt.io.tsplib import read

    optima = paper_optima()
    for s in [1, 2] if SMALL else range(10):
        name = f"paper-s{s}"
        inst = read(OPTIMA.parent / f"{name}.vrp")
        res = make("milp", dp_sites=0, backend=backend).solve(inst, seed=0, time_limit=60)
        assert res.status is Status.OPTIMAL, (name, res.status, res.gap)
        assert res.total_cost == pytest.approx(optima[name], rel=1e-6), name
        # proven within milp's relative tolerance 1e-6: a re-solve loop's bound is the cutoff
        # row best * (1 - 1e-6) itself, which pytest.approx(rel=1e-6) misses by a rounding
        assert res.total_cost * (1 - 1e-6) - 1e-9 <= res.lower_bound <= res.total_cost, name
        assert res.runtime_s <= 60 * 1.1 + 2, name


@pytest.mark.slow
def test_uniform_sites_no_budget_proven():
    """200 uniform sites, 4 robots, no budget (``MRTA_SMALL=1``: 60 sites), default backend.

    The issue's target is 60 s, met by the benchmark on seeds 0-4 (6-51 s, see the ``milp``
    module docstring) but with little margin on a shared machine, so the test allows 300 s and
    checks the proof.
    """
    n, limit = (60, 60) if SMALL else (200, 300)
    for seed in [0] if SMALL else [0, 1]:
        rng = np.random.default_rng(seed)
        inst = euclid(np.r_[[[0.0, 0.0]], rng.uniform(0, 100, size=(n, 2))], n_robots=4)
        res = make("milp", dp_sites=0).solve(inst, seed=0, time_limit=limit)
        assert res.status is Status.OPTIMAL, (seed, res.status, res.gap)
        assert res.gap == pytest.approx(0, abs=1e-9)


@pytest.mark.parametrize("heuristic", ["cluster-2opt", "greedy"])
def test_no_heuristic_below_a_proven_optimum(heuristic):
    import csv

    from mrta_opt.io.tsplib import read

    with open(OPTIMA) as fh:
        rows = [r for r in csv.DictReader(fh) if r["status"] == "optimal"]
    assert rows
    for row in rows:
        inst = read(OPTIMA.parent / f"{row['instance']}.vrp")
        res = make(heuristic).solve(inst, seed=0)
        if res.solution is not None:
            assert res.total_cost >= float(row["value"]) * (1 - 1e-9), row["instance"]


@pytest.mark.parametrize("small", [True, False])
def test_warm_start_runs_by_its_stall_rule_up_to_the_small_size(monkeypatch, small):
    """Up to ``_SMALL_SITES`` sites the warm start runs by its stall rule (no limit); above, it
    gets its share of the time limit (a MIP that may not finish keeps its answer)."""
    import mrta_opt.solvers.milp as milp_module

    rng = np.random.default_rng(3)
    inst = euclid(np.r_[[[0, 0]], rng.uniform(0, 100, (12, 2))], n_robots=2)
    monkeypatch.setattr(milp_module, "_SMALL_SITES", inst.n_sites if small else inst.n_sites - 1)
    heuristic = type(make(milp_module._warm_start_name("auto", inst)))
    limits = []
    solve = heuristic.solve

    def recorded(self, instance, *, seed=None, time_limit=None, **kw):
        limits.append(time_limit)
        return solve(self, instance, seed=seed, time_limit=time_limit, **kw)

    monkeypatch.setattr(heuristic, "solve", recorded)
    res = make("milp", dp_sites=0, backend=DEFAULT_BACKEND).solve(inst, seed=0, time_limit=20)
    assert res.status is Status.OPTIMAL
    assert len(limits) == 1
    if small:
        assert limits[0] is None
    else:
        assert 0 < limits[0] <= milp_module._WARM_SHARE * 20
