"""The command line: solve, solvers, generate; and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers import INSTANCES, run_cli

import mrta_opt
from mrta_opt.cli import main
from mrta_opt.io.results import JSON_KEYS, OPTIONAL_KEYS

PAPER = str(INSTANCES / "paper-s0.vrp")


def test_solve_writes_json_sol_and_plot(tmp_path, capsys):
    out_json, out_sol, plot = tmp_path / "o.json", tmp_path / "o.sol", tmp_path / "r.png"
    code, out, err = run_cli(
        capsys,
        "solve",
        PAPER,
        "--output",
        str(out_json),
        "--sol",
        str(out_sol),
        "--plot",
        str(plot),
    )
    assert code == 0, err
    assert "status feasible" in out and "crossings" in out
    record = json.loads(out_json.read_text())
    assert tuple(record) == JSON_KEYS
    assert record["instance"] == "paper-s0" and record["n_robots"] == 4
    assert record["budgets"] == [500.0] * 4
    assert sorted(v for r in record["routes"] for v in r) == list(range(2, 51))
    assert record["total_cost"] == pytest.approx(sum(record["route_costs"]))
    sol = out_sol.read_text().splitlines()
    assert [line.split(":")[0] for line in sol[:-1]] == [f"Route #{k}" for k in range(1, 5)]
    clients = sorted(int(v) for line in sol[:-1] for v in line.split(":")[1].split())
    assert clients == list(range(1, 50))  # CVRPLIB numbers clients from the depot as 0
    assert float(sol[-1].split()[1]) == pytest.approx(record["total_cost"])
    assert plot.stat().st_size > 10_000


def test_overrides_and_allow_idle(tmp_path, capsys):
    out_json = tmp_path / "o.json"
    code, _, err = run_cli(
        capsys,
        "solve",
        PAPER,
        "--robots",
        "3",
        "--budget",
        "600",
        "--solver",
        "greedy",
        "--output",
        str(out_json),
    )
    assert code == 0, err
    record = json.loads(out_json.read_text())
    assert record["n_robots"] == 3 and record["budgets"] == [600.0] * 3
    assert record["solver"] == "greedy"


def test_solvers_lists_registry(capsys):
    code, out, _ = run_cli(capsys, "solvers")
    assert code == 0
    names = [line.split()[0] for line in out.splitlines()]
    assert {"cluster-2opt", "greedy"} <= set(names)


def test_generate_reads_back(tmp_path, capsys):
    path = tmp_path / "g.vrp"
    code, _, _ = run_cli(
        capsys,
        "generate",
        "--sites",
        "12",
        "--robots",
        "2",
        "--budget",
        "300",
        "--seed",
        "5",
        "-o",
        str(path),
    )
    assert code == 0
    from mrta_opt import load_instance
    from mrta_opt.generate import paper_instance

    inst, ref = load_instance(path), paper_instance(sites=12, robots=2, budget=300, seed=5)
    assert inst.n_sites == 12 and inst.n_robots == 2 and list(inst.budgets) == [300, 300]
    assert (inst.cost == ref.cost).all() and (inst.coords == ref.coords).all()


def test_bundled_paper_files_match_the_generator():
    from mrta_opt import load_instance
    from mrta_opt.generate import paper_instance

    for seed in range(10):
        inst = load_instance(INSTANCES / f"paper-s{seed}.vrp")
        assert (inst.coords == paper_instance(seed=seed).coords).all()
        assert inst.coords[inst.depot].tolist() == [0.0, 0.0]


@pytest.mark.parametrize(
    "args, field",
    [
        (["solve", "no/such/file.vrp"], "file not found"),
        (["solve", PAPER, "--robots", "0"], "robots"),
        (["solve", PAPER, "--budget", "-5"], "budget"),
        (["solve", PAPER, "--budget", "50"], "infeasible"),
        # every site alone fits, but 2 x 290 < the Held-Karp bound 592.864: proven after the search
        (["solve", PAPER, "--robots", "2", "--budget", "290"], "less than the 592.864"),
        (["solve", PAPER, "--solver", "nope"], "unknown solver 'nope'"),
        (["solve", PAPER, "-O", "colour=red"], "unknown option"),
        (["solve", PAPER, "--time-limit", "-1"], "time_limit"),
        (["solve", PAPER, "--seed", "-1"], "seed"),  # before loading code and progress lines
        (["solve", PAPER, "--budget", "abc"], "budget"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, field, capsys):
    try:
        code = main(args)
    except SystemExit as exc:  # argparse rejects a malformed value before main's own checks
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0], err
    assert "Traceback" not in err


def test_console_script_runs_as_a_process(tmp_path):
    bad = tmp_path / "bad.tsp"
    bad.write_text(
        "NAME : bad\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
        "1 0 0\n2 1 x\n3 2 2\nEOF\n"
    )
    proc = subprocess.run(
        [sys.executable, "-m", "mrta_opt.cli", "solve", str(bad)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert (
        proc.stderr.count("\n") == 1 and "bad.tsp" in proc.stderr and "Traceback" not in proc.stderr
    )


GOOD = (
    "NAME : t\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n"
    "1 0 0\n2 3 4\n3 6 0\nEOF\n"
)


@pytest.mark.parametrize(
    "text, field",
    [
        (GOOD.replace("NAME : t", "NAME : t\nCOLOUR : red"), "COLOUR"),
        (GOOD.replace("EUC_2D", "SPHERE_3D"), "EDGE_WEIGHT_TYPE"),
        (GOOD.replace("DIMENSION : 3", "DIMENSION : 4"), "DIMENSION"),
        (GOOD.replace("2 3 4", "2 3 four"), "four"),
        (GOOD.replace("NAME : t", "NAME : t\nVEHICLES : 0"), "VEHICLES"),
        (GOOD.replace("NAME : t", "NAME : t\nDISTANCE : -1"), "DISTANCE"),
    ],
)
def test_malformed_file_is_one_line_naming_file_and_field(tmp_path, capsys, text, field):
    path = tmp_path / "bad.vrp"
    path.write_text(text)
    code, _, err = run_cli(capsys, "solve", str(path))
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "bad.vrp" in err and field in err, err


def test_good_file_solves(tmp_path, capsys):
    path = tmp_path / "good.tsp"
    path.write_text(GOOD)
    code, out, _ = run_cli(capsys, "solve", str(path), "--robots", "2", "--solver", "greedy")
    assert code == 0
    # robots take turns: robot 0 to (3,4) (distance 5), robot 1 to (6,0) (distance 6)
    assert "total cost 22" in out  # 5 + 5 and 6 + 6


def test_safety_radius_reports_conflicts(capsys):
    code, out, _ = run_cli(capsys, "solve", PAPER, "--safety-radius", "2")
    assert code == 0
    line = next(s for s in out.splitlines() if s.startswith("conflicts within 2"))
    assert int(line.rsplit(":", 1)[1]) >= 0
    code, _, err = run_cli(capsys, "solve", PAPER, "--safety-radius", "0")
    assert code == 2 and "--safety-radius" in err


def test_schedule_prints_delays_and_conflicts_before_and_after(tmp_path, capsys):
    out_json, plot = tmp_path / "o.json", tmp_path / "routes.png"
    code, out, err = run_cli(
        capsys, "solve", PAPER, "--solver", "cluster-2opt", "--bound-time", "0",
        "--safety-radius", "2", "--schedule", "--output", str(out_json), "--plot", str(plot),
    )  # fmt: skip
    assert code == 0, err
    lines = out.splitlines()
    before = next(s for s in lines if s.startswith("conflicts within 2 at the same time:"))
    after = next(s for s in lines if s.startswith("conflicts within 2 at the same time after"))
    assert int(before.rsplit(":", 1)[1]) > 0 and int(after.rsplit(":", 1)[1]) == 0
    head = next(s for s in lines if s.startswith("schedule: makespan"))
    assert " s -> " in head and "sum of delays" in head
    assert sum(s.startswith("  robot ") and "leaves at" in s for s in lines) == 4
    record = json.loads(out_json.read_text())
    assert tuple(record) == JSON_KEYS + OPTIONAL_KEYS  # the usual keys first, unchanged
    assert record["conflicts"]["before"] == int(before.rsplit(":", 1)[1])
    assert record["conflicts"]["after"] == 0 and record["conflicts"]["radius"] == 2
    sched = record["schedule"]
    assert sched["status"] == "scheduled" and sched["sum_of_delays"] > 0
    keys = {"robot", "departure", "waits", "arrivals", "finish", "delay"}
    assert all(set(r) >= keys for r in sched["robots"])
    for r, route in zip(sched["robots"], record["routes"], strict=True):
        assert len(r["arrivals"]) == len(route)
    assert plot.stat().st_size > 10_000
    assert (tmp_path / "routes-timeline.png").stat().st_size > 5_000


def test_schedule_flags_need_their_partners(tmp_path, capsys):
    out_json = tmp_path / "o.json"
    code, _, _ = run_cli(capsys, "solve", PAPER, "--safety-radius", "2", "--output", str(out_json))
    assert code == 0
    record = json.loads(out_json.read_text())
    assert tuple(record) == (*JSON_KEYS, "conflicts") and "after" not in record["conflicts"]
    for args, flag in [
        (["--schedule"], "--schedule"),
        (["--safety-radius", "-1", "--schedule"], "--safety-radius"),
        (["--max-delay", "5"], "--max-delay"),
        (["--safety-radius", "1", "--schedule", "--max-delay", "-1"], "--max-delay"),
    ]:
        code, out, err = run_cli(capsys, "solve", PAPER, *args)
        assert code == 2 and flag in err and len(err.strip().splitlines()) == 1, err
        assert "instance" not in out  # refused before any solving


def test_schedule_needs_coordinates(tmp_path, capsys):
    path = tmp_path / "explicit.tsp"
    path.write_text(
        "NAME : explicit\nTYPE : TSP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
        "EDGE_WEIGHT_FORMAT : FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 2 3\n2 0 4\n3 4 0\nEOF\n"
    )
    code, out, err = run_cli(
        capsys, "solve", str(path), "--robots", "2", "--safety-radius", "1", "--schedule"
    )
    assert code == 2 and "--safety-radius" in err and "no coordinates" in err
    assert "total cost" not in out


def test_unschedulable_within_max_delay_exits_1(tmp_path, capsys):
    # one site each, 0.6 apart at the end of the same ray: whichever robot follows the other
    # out meets it head-on as it comes back, unless it waits until the other is home
    pts = [(0, 0), (10, 0.3), (10, -0.3)]
    path = tmp_path / "ray.vrp"
    path.write_text(
        "NAME : ray\nTYPE : CVRP\nDIMENSION : 3\nEDGE_WEIGHT_TYPE : EXACT_2D\nVEHICLES : 2\n"
        "NODE_COORD_SECTION\n"
        + "".join(f"{k + 1} {x} {y}\n" for k, (x, y) in enumerate(pts))
        + "DEPOT_SECTION\n1\n-1\nEOF\n"
    )
    out_json = tmp_path / "o.json"
    args = ["solve", str(path), "--safety-radius", "2", "--schedule", "--bound-time", "0"]
    code, out, err = run_cli(capsys, *args, "--max-delay", "10", "--output", str(out_json))
    assert code == 1 and "no conflict-free schedule within a delay of 10 s" in err, err
    assert "robot 0" in err and "robot 1" in err
    record = json.loads(out_json.read_text())
    assert record["schedule"]["status"] == "unschedulable"
    assert {record["schedule"]["robot"], record["schedule"]["other"]} == {0, 1}
    code, out, err = run_cli(capsys, *args)
    assert code == 0 and "after the schedule: 0" in out, err
    # the second leaves as the first comes back within the clearance: 20 + 20 - 2 * 2 or so
    head = next(s for s in out.splitlines() if s.startswith("schedule: makespan"))
    before, after = (float(v) for v in head.split("makespan ")[1].split(" s (")[0].split(" s -> "))
    assert before == pytest.approx(20.01, abs=0.01) and after == pytest.approx(36.0, abs=0.5)


def test_gap_comes_with_a_bound_unless_skipped(tmp_path, capsys):
    out_json = tmp_path / "o.json"
    code, _, _ = run_cli(capsys, "solve", PAPER, "--output", str(out_json))
    record = json.loads(out_json.read_text())
    assert code == 0 and 0 < record["lower_bound"] <= record["total_cost"]
    assert record["gap"] == pytest.approx(1 - record["lower_bound"] / record["total_cost"])
    # the proven optimum of paper-s0 lies between the bound and the heuristic's cost
    assert record["lower_bound"] <= 721.754397 <= record["total_cost"] + 1e-6
    code, _, _ = run_cli(capsys, "solve", PAPER, "--output", str(out_json), "--bound-time", "0")
    record = json.loads(out_json.read_text())
    assert record["lower_bound"] is None and record["gap"] is None


def test_uncross_removes_crossings_and_cost(tmp_path, capsys):
    plain, fixed = tmp_path / "a.json", tmp_path / "b.json"
    paper = ["solve", PAPER, "--solver", "cluster-2opt"]  # the default has no crossings
    assert run_cli(capsys, *paper, "--output", str(plain))[0] == 0
    assert run_cli(capsys, *paper, "--uncross", "--output", str(fixed))[0] == 0
    a, b = json.loads(plain.read_text()), json.loads(fixed.read_text())
    assert a["crossings"] > 0 and b["crossings"] == 0
    assert b["total_cost"] < a["total_cost"]
    assert max(b["route_costs"]) <= 500 + 1e-9


def test_api_and_cli_give_the_same_bound_by_default(tmp_path, capsys):
    out_json = tmp_path / "o.json"
    assert run_cli(capsys, "solve", PAPER, "--output", str(out_json))[0] == 0
    record = json.loads(out_json.read_text())
    res = mrta_opt.solve(mrta_opt.load_instance(PAPER))  # the same defaults
    assert res.lower_bound is not None and record["lower_bound"] is not None
    assert res.lower_bound == pytest.approx(record["lower_bound"], rel=1e-3)
    assert res.gap == pytest.approx(record["gap"], abs=1e-3)
    assert mrta_opt.solve(mrta_opt.load_instance(PAPER), bound=None).lower_bound is None


def test_loading_code_is_not_charged_to_a_time_limit(tmp_path):
    # In a fresh process the numba kernels and scikit-learn take longer to load than the whole
    # 0.1 s search: loaded before the clock starts, the answer is the warm one.
    out_json = tmp_path / "o.json"
    args = ["solve", PAPER, "--solver", "cluster-ls", "--time-limit", "0.1", "--bound-time", "0"]
    proc = subprocess.run(
        [sys.executable, "-m", "mrta_opt.cli", *args, "--output", str(out_json)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert "s loading code)" in proc.stdout
    fresh = json.loads(out_json.read_text())
    inst = mrta_opt.load_instance(PAPER)
    mrta_opt.solve(inst, solver="cluster-ls", time_limit=0.1, bound=None)  # loaded
    warm = mrta_opt.solve(inst, solver="cluster-ls", time_limit=0.1, bound=None)
    assert warm.load_s < 0.05 < fresh["load_s"]
    assert fresh["total_cost"] == pytest.approx(warm.total_cost, rel=1e-9)
    assert fresh["total_cost"] == pytest.approx(721.754397, rel=1e-6)  # the proven optimum
    assert fresh["runtime_s"] < 0.1 + 0.5
