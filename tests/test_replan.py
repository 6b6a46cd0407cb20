"""Replanning at a time t: served sites stay served, failed robots stop, new sites join.

The exact answers are checked against a brute force of the *physical* problem written here from
the instance's data alone (each robot walks from where it is through its sites to the depot,
in its own matrix; a robot away from the depot pays its trip home even with nothing to do),
not against the encoding replan builds (robot start sites, depot rows), and against
``tests/bruteforce.py`` on that encoding.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from bruteforce import optimum
from helpers import INSTANCES, run_cli

import mrta_opt
from mrta_opt import InputError, Instance, Solution, ValidationError, validate
from mrta_opt.cli import main
from mrta_opt.conflicts import timetable, trajectory
from mrta_opt.instance import budget_limit
from mrta_opt.metrics import route_segments
from mrta_opt.solution import problems

PAPER = str(INSTANCES / "paper-s0.vrp")


# -- an independent model of the robots' progress and of the remaining problem -------------------
def walk_to(instance: Instance, route, k, t):
    """A working robot at time t: (served sites, node it goes on from, length travelled)."""
    c, d, s = instance.costs_of(k), instance.depot, instance.service_times
    pos, clock, length, served = d, 0.0, 0.0, []
    for v in [*route, d]:
        if clock >= t:  # it has not left pos by t
            break
        clock += instance.cost[pos, v] / instance.speed_of(k)
        length += c[pos, v]
        pos = v
        if v != d:
            served.append(v)
            clock += s[v]
            length += s[v]
    return served, pos, length


def physical_optimum(ext: Instance, alive, starts, travelled, todo) -> float:
    """Least total cost of the walks from each working robot's position through its share of
    ``todo`` to the depot, with travelled + walk length within the original budget."""
    d, service = ext.depot, ext.service_times
    memo: dict = {}

    def walk(k, sites):
        key = (k, sites)
        if key not in memo:
            c, best = ext.base_costs_of(k), math.inf
            s0 = starts[k]
            if not sites:
                best = c[s0, d] if s0 != d else 0.0
            for order in itertools.permutations(sites):
                tour = [s0, *order, d]
                best = min(best, float(sum(c[a, b] for a, b in itertools.pairwise(tour))))
            length = best + float(sum(service[v] for v in sites))
            ok = travelled[k] + length <= budget_limit(ext.budgets[k])
            if ext.site_types is not None:
                ok &= all(ext.site_types[v] <= ext.robot_sensors[k] for v in sites)
            memo[key] = best if ok else math.inf
        return memo[key]

    best = math.inf
    for assign in itertools.product(range(len(alive)), repeat=len(todo)):
        total = 0.0
        for j, k in enumerate(alive):
            total += walk(k, tuple(v for v, a in zip(todo, assign, strict=True) if a == j))
            if total >= best:
                break
        best = min(best, total)
    return best


def small_case(seed: int):
    """A small instance (<= 5 sites, 2-3 robots, some with speeds or service times), its milp
    plan, and a random event: a time, maybe a failure, new sites, a cancellation."""
    rng = np.random.default_rng(seed)
    n, m = int(rng.integers(3, 6)), int(rng.integers(2, 4))
    xy = rng.uniform(0, 100, size=(n + 1, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    kw = {}
    if seed % 3 == 1:
        kw["robot_speeds"] = rng.choice([1.0, 1.5, 2.0], size=m)
    if seed % 4 == 2:
        kw["service_times"] = np.r_[0.0, rng.uniform(0, 10, n)]
    trip = 2 * cost[0].max() + 10
    budget = None if seed % 2 else float(trip * rng.uniform(1.2, 2.0))
    inst = Instance(
        cost=cost,
        coords=xy,
        n_robots=m,
        budgets=budget,
        allow_idle=bool(seed % 5 == 0),
        edge_weight_type="EXACT_2D",
        name=f"case{seed}",
        **kw,
    )
    plan = mrta_opt.solve(inst, "milp", bound=0)
    assert plan.solution is not None
    ends = [timetable(inst, list(r), k)[1][-1] for k, r in enumerate(plan.solution.routes) if r]
    event = {
        "at_time": float(rng.uniform(0, 0.7 * max(ends))),  # mostly while robots are out
        "failed_robots": [int(rng.integers(m))] if rng.random() < 0.4 else [],
        "new_sites": rng.uniform(0, 100, size=(int(rng.integers(0, 3)), 2)),
        "cancelled_sites": [int(v) for v in rng.choice(np.arange(1, n + 1), 2, replace=False)]
        if rng.random() < 0.5
        else [],
    }
    return inst, plan, event


def check_replan(inst: Instance, plan, rp: mrta_opt.Replan, event) -> None:
    """What every replan guarantees, recomputed from the instance and the plan."""
    ext, t = rp.extended, event["at_time"]
    failed = set(event["failed_robots"])
    assert rp.failed == tuple(sorted(failed))
    validate(rp.instance, rp.result.solution)
    for k, route in enumerate(plan.solution.routes):
        if k in failed:
            assert rp.routes[k] == []  # a failed robot gets nothing more
            assert list(rp.served[k]) == list(route[: len(rp.served[k])])
            assert rp.travelled[k] <= inst.route_length(route, k) + 1e-9
        else:
            served, at, length = walk_to(inst, list(route), k, t)
            assert list(rp.served[k]) == served  # served sites stay served, in order
            assert rp.starts[k] == at
            assert rp.travelled[k] == pytest.approx(length, abs=1e-9)
    served = [v for s in rp.served for v in s]
    new = [v for r in rp.routes for v in r]
    cancelled = set(event["cancelled_sites"]) - set(served)
    assert set(rp.cancelled) == cancelled
    expected = set(ext.sites.tolist()) - cancelled
    assert sorted(served + new) == sorted(expected)  # every site exactly once
    assert set(rp.new_sites) <= set(new)
    assert (rp.totals <= ext.budget_limits).all()  # within the original budgets


@pytest.mark.parametrize("seed", range(30))
def test_milp_replan_is_the_optimum_of_what_remains(seed):
    inst, plan, event = small_case(seed)
    try:
        rp = mrta_opt.replan(inst, plan, solver="milp", bound=0, **event)
    except InputError as exc:
        assert "nothing to replan" in str(exc) or "no robot is left" in str(exc)
        return
    alive = [k for k in range(inst.n_robots) if k not in event["failed_robots"]]
    todo = [v for v in rp.extended.sites.tolist() if v not in {*sum(rp.served, ()), *rp.cancelled}]
    best = physical_optimum(rp.extended, alive, rp.starts, rp.travelled, todo)
    assert optimum(rp.instance).value == pytest.approx(best, rel=1e-9, abs=1e-9)
    if not math.isfinite(best):
        assert rp.result.status is mrta_opt.Status.INFEASIBLE
        return
    assert rp.result.status is mrta_opt.Status.OPTIMAL
    assert rp.result.total_cost == pytest.approx(best, rel=1e-7, abs=1e-7)
    check_replan(inst, plan, rp, event)
    heuristic = mrta_opt.replan(inst, plan, solver="cluster-ls", bound=0, **event)
    if heuristic.result.solution is not None:
        assert heuristic.result.total_cost >= best - 1e-7
        check_replan(inst, plan, heuristic, event)


EXACT = {"milp-three-index": ("milp", {"dp_sites": 0}), "subset-dp": ("subset-dp", {})}
HEURISTIC = {
    name: (name, {}) for name in ("ga", "greedy", "cluster-2opt", "ortools-routing", "pyvrp")
}
PEERS = {"ortools-routing": "ortools", "pyvrp": "pyvrp"}


@pytest.mark.parametrize("label", [*EXACT, *HEURISTIC])
def test_every_solver_of_robot_costs_and_task_types_honours_start_positions(label):
    """No solver was changed for start positions: they see robot-specific matrices and a task
    type per start site. Exact ones reach the physical optimum; the others stay valid."""
    name, options = {**EXACT, **HEURISTIC}[label]
    if name in PEERS:
        pytest.importorskip(PEERS[name])
    for seed in (3, 6, 9, 13):  # robots away from the depot, failures, new sites, speeds
        inst, plan, event = small_case(seed)
        rp = mrta_opt.replan(
            inst, plan, solver=name, bound=0, time_limit=0.5, seed=0, **event, **options
        )
        alive = [k for k in range(inst.n_robots) if k not in event["failed_robots"]]
        todo = [
            v for v in rp.extended.sites.tolist() if v not in {*sum(rp.served, ()), *rp.cancelled}
        ]
        best = physical_optimum(rp.extended, alive, rp.starts, rp.travelled, todo)
        assert math.isfinite(best) and rp.instance.robot_starts is not None
        assert rp.result.solution is not None, rp.result.message
        check_replan(inst, plan, rp, event)
        if label in EXACT:
            assert rp.result.total_cost == pytest.approx(best, rel=1e-7, abs=1e-7)
        else:
            assert rp.result.total_cost >= best - 1e-7


@pytest.mark.parametrize("seed", range(8))
def test_replan_at_zero_without_changes_is_solving_from_scratch(seed):
    inst, plan, _ = small_case(seed)
    rp = mrta_opt.replan(inst, plan, at_time=0, solver="milp", bound=0)
    assert rp.instance.robot_starts is None and rp.instance.allow_idle == inst.allow_idle
    assert rp.result.total_cost == pytest.approx(plan.total_cost, rel=1e-9)
    assert all(not s for s in rp.served) and rp.travelled == (0.0,) * inst.n_robots


def line_case():
    """Robot 0 goes to a site 100 east, robot 1 to one 10 north; a new site arrives next to
    robot 0's site while robot 0 is on its way there."""
    xy = np.array([[0.0, 0.0], [100.0, 0.0], [0.0, 10.0]])
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    inst = Instance(cost=cost, coords=xy, n_robots=2, budgets=300, edge_weight_type="EXACT_2D")
    plan = Solution.from_indices(inst, [[1], [2]])
    return inst, plan


def test_a_robot_away_from_the_depot_pays_its_way_home():
    inst, plan = line_case()
    rp = mrta_opt.replan(inst, plan, at_time=50, new_sites=[[100.0, 5.0]], solver="milp", bound=0)
    # robot 0 reaches site 1 at t = 100, then serves the new site on its way home; robot 1 is
    # home by then. Free idle robots would have sent robot 1 instead (20.0 against 105.12).
    assert rp.served == ((1,), (2,)) and rp.starts == (1, 0)
    assert rp.travelled == pytest.approx((100.0, 20.0))
    assert rp.routes == [[3], []]
    home = 5.0 + math.hypot(100.0, 5.0)
    assert rp.result.total_cost == pytest.approx(home)
    assert rp.totals == pytest.approx([100.0 + home, 20.0])
    assert rp.node_id_routes() == [[4], []]
    assert rp.plan == [[1, 3], [2]]


def test_a_failed_robot_stops_where_it_is():
    inst, plan = line_case()
    rp = mrta_opt.replan(inst, plan, at_time=50, failed_robots=[0], solver="milp", bound=0)
    assert rp.served == ((), (2,)) and rp.travelled == pytest.approx((50.0, 20.0))
    assert rp.stopped_at[0] == pytest.approx((50.0, 0.0))
    assert rp.routes == [[], [1]]  # robot 1, back home at t = 20, goes out again
    assert rp.totals == pytest.approx([50.0, 220.0])
    # with a budget that leaves robot 1 too little, site 1 cannot be served any more
    tight = inst.with_fleet(budget=210)
    rp = mrta_opt.replan(tight, plan, at_time=50, failed_robots=[0], solver="milp", bound=0)
    assert rp.result.status is mrta_opt.Status.INFEASIBLE and rp.routes is None


def test_the_start_shapes_costs_geometry_and_validation():
    inst, plan = line_case()
    rp = mrta_opt.replan(inst, plan, at_time=50, new_sites=[[100.0, 5.0]], solver="milp", bound=0)
    rem = rp.instance
    j = rp.nodes.index(1)  # robot 0's start site in the remaining problem
    assert rem.robot_starts[0] == j and rem.start_of(1) == rem.depot
    # the depot row of robot 0 is its start's row; the column to the depot is the depot's
    assert rem.costs_of(0)[rem.depot, j] == 0.0
    assert np.array_equal(rem.costs_of(0)[:, rem.depot], rem.base_cost[:, rem.depot])
    route = list(rp.result.solution.routes[0])
    times, points = trajectory(rem, route, 0)
    assert points[0] == pytest.approx([100.0, 0.0]) and times[1] == pytest.approx(5.0)
    p, q, robot, _, _ = route_segments(rem, [route, []])
    assert p[0] == pytest.approx([100.0, 0.0])  # the first leg is drawn from the start
    assert len(p) == 2
    # another robot may not serve robot 0's start, and costs are checked from the start
    with pytest.raises(ValidationError, match="where robot 0 starts"):
        validate(rem, Solution.from_indices(rem, [[], [j, *route[1:]]]))
    naive = Solution(((j, *route[1:]), ()), (1.0, 0.0), 1.0)
    with pytest.raises(ValidationError, match="recomputes to"):
        validate(rem, naive)


def test_paper_instance_with_a_failure_and_new_sites():
    inst = mrta_opt.load_instance(PAPER)
    plan = mrta_opt.solve(inst, "cluster-ls", bound=0)
    rng = np.random.default_rng(0)
    event = {
        "at_time": 100.0,
        "failed_robots": [0],
        "new_sites": rng.uniform(0, 100, size=(10, 2)),
        "cancelled_sites": [inst.index_of(5)],
    }
    rp = mrta_opt.replan(inst, plan, bound=0, **event)
    check_replan(inst, plan, rp, event)
    assert rp.instance.n_sites == len({*rp.extended.sites.tolist()} - {*sum(rp.served, ())}) - len(
        rp.cancelled
    ) + sum(1 for k in rp.robots if rp.starts[k] != inst.depot)
    assert rp.node_id_routes()[0] == [] and rp.extended.node_ids[-10:] == tuple(range(51, 61))


def test_a_replan_is_used_where_a_result_is():
    inst = mrta_opt.load_instance(PAPER)
    plan = mrta_opt.solve(inst, "cluster-ls", bound=0)
    rp = mrta_opt.replan(inst, plan, at_time=100.0, failed_robots=[1], bound=0)
    for name in ("status", "solution", "lower_bound", "gap", "metrics", "runtime_s", "total_cost"):
        assert getattr(rp, name) is getattr(rp.result, name)
    assert not problems(rp.instance, rp.solution)
    with pytest.raises(AttributeError):
        rp.no_such_field  # noqa: B018


def test_replan_refuses_bad_input():
    inst, plan = line_case()
    with pytest.raises(InputError, match="at_time"):
        mrta_opt.replan(inst, plan, at_time=-1)
    with pytest.raises(InputError, match="failed robots: 2"):
        mrta_opt.replan(inst, plan, at_time=1, failed_robots=[2])
    with pytest.raises(InputError, match="cancelled sites: 0"):
        mrta_opt.replan(inst, plan, at_time=1, cancelled_sites=[0])  # the depot
    with pytest.raises(InputError, match="plan: not a valid solution"):
        mrta_opt.replan(inst, [[1], []], at_time=1)
    with pytest.raises(InputError, match="no robot is left"):
        mrta_opt.replan(inst, plan, at_time=1, failed_robots=[0, 1])
    explicit = Instance(cost=inst.cost, n_robots=2, budgets=300)
    with pytest.raises(InputError, match="no coordinate distances"):
        mrta_opt.replan(explicit, plan.routes, at_time=1, new_sites=[[1.0, 1.0]])
    with pytest.raises(InputError, match="makespan"):
        mrta_opt.replan(inst.with_objective("makespan"), plan, at_time=1)


def test_replanning_twice():
    """A replanned problem is an instance like any other: replan it again later."""
    inst, plan = line_case()
    first = mrta_opt.replan(
        inst, plan, at_time=50, new_sites=[[100.0, 5.0]], solver="milp", bound=0
    )
    rem = first.instance
    again = mrta_opt.replan(rem, first.result, at_time=2, failed_robots=[1], solver="milp", bound=0)
    # robot 0 of the remaining problem is at (100, 0) at its time 0, halfway to the new site
    assert again.travelled[0] == pytest.approx(5.0) and again.result.total_cost == pytest.approx(
        math.hypot(100.0, 5.0)
    )


# -- the command line -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def plan_json(tmp_path_factory):
    path = tmp_path_factory.mktemp("replan") / "plan.json"
    assert main(["solve", PAPER, "--output", str(path), "-q", "--bound-time", "0"]) == 0
    return path


def test_cli_replans_a_recorded_plan(plan_json, tmp_path, capsys):
    sites = tmp_path / "new.txt"
    sites.write_text("# id x y\n100 90 90\n101 10 80  # a comment\n\n102 50 50\n")
    out_json = tmp_path / "replan.json"
    code, out, err = run_cli(
        capsys,
        "replan",
        str(plan_json),
        "--at",
        "100",
        "--fail-robot",
        "2",
        "--add-sites",
        str(sites),
        "--cancel",
        "5,6",
        "--bound-time",
        "0",
        "--output",
        str(out_json),
    )
    assert code == 0, err
    assert "1 failed robot(s), 3 new site(s)" in out and "robot 2: served" in out
    record = json.loads(out_json.read_text())
    robots = record["robots"]
    assert record["failed_robots"] == [2] and robots[2]["route"] == []
    assert {s["id"] for s in record["new_sites"]} == {100, 101, 102}
    recorded = json.loads(plan_json.read_text())
    ids = [v for r in robots for v in r["served"] + r["route"]]
    cancelled = set(record["cancelled"])
    assert cancelled <= {5, 6}
    expected = (set(range(2, 51)) | {100, 101, 102}) - cancelled
    assert sorted(ids) == sorted(expected)  # every site once
    for r, old in zip(robots, recorded["routes"], strict=True):
        assert r["served"] == old[: len(r["served"])]
        assert r["total"] <= 500 * (1 + 1e-9)
        assert r["total"] == pytest.approx(r["travelled"] + r["remaining"])
    assert robots[2]["travelled"] == pytest.approx(100.0)  # speed 1, stopped at t = 100


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--at", "-1"], "--at: must be a time >= 0"),
        (["--at", "10", "--fail-robot", "7"], "--fail-robot: 7 is not a robot"),
        (["--at", "10", "--cancel", "999"], "--cancel: '999' is not a site id"),
        (["--at", "10", "--cancel", "1"], "--cancel: 1 is the depot"),
        (["--at", "10", "--add-sites", "missing.txt"], "--add-sites missing.txt: file not found"),
        (["--at", "10", "--solver", "nope"], "nope"),
    ],
)
def test_cli_errors_are_one_line(plan_json, capsys, args, message):
    code, _, err = run_cli(capsys, "replan", str(plan_json), *args)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1


def test_cli_sites_file_errors_and_infeasible(plan_json, tmp_path, capsys):
    clash = tmp_path / "clash.txt"
    clash.write_text("5 90 90\n")
    code, _, err = run_cli(
        capsys, "replan", str(plan_json), "--at", "10", "--add-sites", str(clash)
    )
    assert code == 2 and f"--add-sites {clash}: id 5 is already a node id" in err
    bad = tmp_path / "bad.txt"
    bad.write_text("100 90\n")
    code, _, err = run_cli(capsys, "replan", str(plan_json), "--at", "10", "--add-sites", str(bad))
    assert code == 2 and "line 1: need 'ID X Y" in err and len(err.strip().splitlines()) == 1
    far = tmp_path / "far.txt"
    far.write_text("200 900 900\n")
    code, _, err = run_cli(
        capsys, "replan", str(plan_json), "--at", "10", "--add-sites", str(far), "-q"
    )
    assert code == 2 and "infeasible at 10 s" in err and len(err.strip().splitlines()) == 1


def test_start_positions_are_not_silently_lost_in_a_file(tmp_path):
    inst, plan = line_case()
    rp = mrta_opt.replan(inst, plan, at_time=50, solver="milp", bound=0)
    with pytest.raises(InputError, match="robot_starts"):
        mrta_opt.io.write(rp.instance, tmp_path / "remaining.vrp")


def test_start_type_tags_follow_the_starts():
    """A copy with other starts moves the ownership; without starts it is gone."""
    inst, plan = line_case()
    rem = mrta_opt.replan(inst, plan, at_time=50, solver="milp", bound=0).instance
    assert rem.has_task_types and not rem.may_serve(1, rem.robot_starts[0])
    plain = rem.replace(robot_starts=None)
    assert not plain.has_task_types and plain.may_serve(1, rem.robot_starts[0])
    assert np.array_equal(plain.costs_of(0), rem.base_cost)  # the depot row is the depot's


def test_sites_file_forms(tmp_path):
    from mrta_opt.io.sites import read_sites

    text = tmp_path / "new.txt"
    text.write_text("# id x y [types]\n7 1.5 2 A B\n\n8 3 4  # no types\n")
    sites = read_sites(text)
    assert sites.ids == (7, 8) and sites.coords.tolist() == [[1.5, 2.0], [3.0, 4.0]]
    assert sites.types == (frozenset({"A", "B"}), frozenset())
    points = read_sites(INSTANCES / "paper-s1.vrp")  # every node but the depot
    assert points.ids is None and points.coords.shape == (49, 2)
    twice = tmp_path / "twice.txt"
    twice.write_text("7 1 2\n7 3 4\n")
    with pytest.raises(InputError, match="line 2: id 7 is listed twice"):
        read_sites(twice)


def test_plot_draws_a_started_robot_from_its_start():
    from mrta_opt.plotting import plot_routes

    inst, plan = line_case()
    rp = mrta_opt.replan(inst, plan, at_time=50, new_sites=[[100.0, 5.0]], solver="milp", bound=0)
    fig = plot_routes(rp.instance, rp.result)  # robot-specific costs: each robot's own
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label().startswith("robot 0"))
    assert line.get_xydata()[0] == pytest.approx([100.0, 0.0])
    assert f"{5.0 + math.hypot(100.0, 5.0):.1f}" in line.get_label()
