"""Instance generators (mrta_opt.generate) and `mrta-opt generate`: files written from the drawn
points without a distance matrix, and a default budget that keeps them solvable (issue 8)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import INSTANCES

import mrta_opt
import mrta_opt.generate as generate
from mrta_opt import load_instance
from mrta_opt.errors import InstanceError
from mrta_opt.io import tsplib
from mrta_opt.result import Status

ROOM = INSTANCES / "room-32-32-4.map"


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mrta_opt.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )


def coord_rows(path: Path) -> np.ndarray:
    lines = path.read_text().splitlines()
    start, stop = lines.index("NODE_COORD_SECTION") + 1, lines.index("DEPOT_SECTION")
    return np.array([[float(v) for v in line.split()[1:]] for line in lines[start:stop]])


def header(path: Path) -> dict[str, str]:
    out = {}
    for line in path.read_text().splitlines():
        if line == "NODE_COORD_SECTION":
            return out
        key, _, value = line.partition(" : ")
        out[key] = value
    return out


def test_20000_sites_are_written_in_seconds_without_a_matrix(tmp_path) -> None:
    path = tmp_path / "big.vrp"
    start = time.perf_counter()
    proc = run_cli("generate", "--sites", "20000", "--robots", "10", "-o", str(path))
    elapsed = time.perf_counter() - start
    assert proc.returncode == 0, proc.stderr
    assert elapsed < 15, elapsed  # a 20,000 x 20,000 matrix alone took over 30 s (issue 8)
    assert proc.stdout.strip() == f"wrote {path}: 20000 sites, 10 robots, budget unlimited"
    spec = header(path)
    assert spec["DIMENSION"] == "20001" and spec["VEHICLES"] == "10"
    assert spec["EDGE_WEIGHT_TYPE"] == "EXACT_2D" and "DISTANCE" not in spec
    assert np.array_equal(coord_rows(path), generate.uniform_points(20000, seed=0))


def test_writing_builds_no_matrix_and_no_paths(tmp_path, monkeypatch) -> None:
    def forbidden(*args, **kwargs):
        raise AssertionError("generating a file must not build distances or paths")

    monkeypatch.setattr(tsplib, "distance_matrix", forbidden)
    monkeypatch.setattr(generate, "distance_matrix", forbidden)
    monkeypatch.setattr(generate, "shortest_paths", forbidden)
    generate.write_uniform(tmp_path / "u.vrp", sites=500, robots=3, budget=None, seed=2)
    generate.write_grid(tmp_path / "g.vrp", ROOM, sites=200, robots=3, seed=2)
    assert header(tmp_path / "g.vrp")["EDGE_WEIGHT_TYPE"] == "GRID"


def test_written_files_read_back_as_the_instances(tmp_path) -> None:
    uniform = tmp_path / "u.vrp"
    generate.write_uniform(uniform, sites=2000, robots=7, budget=None, seed=4, size=1000.0)
    inst = load_instance(uniform)
    ref = generate.paper_instance(sites=2000, robots=7, budget=None, seed=4, size=1000.0)
    assert inst.name == ref.name == "uniform-n2000-m7-s4"
    assert inst.n_robots == 7 and np.isinf(inst.budgets).all()
    assert np.array_equal(inst.coords, ref.coords) and np.array_equal(inst.cost, ref.cost)

    grid = tmp_path / "sub" / "g.vrp"
    grid.parent.mkdir()
    generate.write_grid(grid, ROOM, sites=40, robots=3, budget=250.0, seed=1)
    inst, ref = load_instance(grid), generate.grid_instance(str(ROOM), 40, 3, 250.0, seed=1)
    assert inst.name == ref.name and inst.budgets.tolist() == [250.0] * 3
    assert np.array_equal(inst.coords, ref.coords) and np.array_equal(inst.cost, ref.cost)


def test_write_points_is_what_write_writes(tmp_path) -> None:
    for kind in ("EXACT_2D", "EUC_2D", "ATT"):
        inst = generate.paper_instance(sites=30, robots=3, budget=400, seed=1)
        coords = inst.coords * 10 if kind != "EXACT_2D" else inst.coords
        inst = mrta_opt.Instance(
            cost=tsplib.distance_matrix(coords, kind),
            coords=coords,
            n_robots=3,
            budgets=400,
            service_times=np.full(31, 2.5),
            name="w",
            edge_weight_type=kind,
            node_ids=tuple(range(10, 41)),
            depot=4,
        )
        tsplib.write(inst, tmp_path / "a.vrp", comment="c")
        tsplib.write_points(
            tmp_path / "b.vrp",
            coords,
            kind,
            robots=3,
            budget=400,
            service_time=2.5,
            depot=4,
            node_ids=tuple(range(10, 41)),
            name="w",
            comment="c",
        )
        assert (tmp_path / "a.vrp").read_text() == (tmp_path / "b.vrp").read_text(), kind


def test_bundled_instances_are_regenerated_byte_for_byte(tmp_path) -> None:
    # The paper's scenario gets its budget by default, so the recorded command needs no flag.
    for seed in (0, 7):
        out = tmp_path / f"paper-s{seed}.vrp"
        proc = run_cli("generate", "--seed", str(seed), "-o", str(out))
        assert proc.returncode == 0, proc.stderr
        assert out.read_text() == (INSTANCES / f"paper-s{seed}.vrp").read_text()
    shutil.copy(ROOM, tmp_path / ROOM.name)  # the file names its map relative to itself
    out = tmp_path / "room-s0.vrp"
    proc = run_cli("generate", "--map", str(tmp_path / ROOM.name), "--sites", "30", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == (INSTANCES / "room-s0.vrp").read_text()


def test_default_budget_is_the_papers_only_in_its_scenario() -> None:
    assert generate.default_budget(49, 4, 100.0) == 500.0
    assert generate.default_budget(50, 4, 100.0) is None
    assert generate.default_budget(49, 5, 100.0) is None
    assert generate.default_budget(49, 4, 1000.0) is None


@pytest.mark.parametrize(
    "args, budget",
    [
        ([], "500"),  # the paper's scenario
        (["--sites", "300", "--robots", "6", "--size", "1000"], None),
        (["--sites", "49", "--robots", "4", "--budget", "inf"], None),
        (["--map", str(ROOM), "--sites", "60", "--robots", "5"], None),
        (["--sites", "300", "--robots", "6", "--budget", "9000", "--size", "1000"], "9000"),
    ],
    ids=["paper", "larger", "paper unlimited", "map", "given"],
)
def test_generated_instance_with_default_budget_is_solvable(tmp_path, args, budget) -> None:
    path = tmp_path / "g.vrp"
    proc = run_cli("generate", *args, "--seed", "3", "-o", str(path))
    assert proc.returncode == 0, proc.stderr
    spec = header(path)
    assert spec.get("DISTANCE") == budget
    if budget is None and "--budget" in args:
        assert "--budget inf" in spec["COMMENT"]  # the comment reproduces the file
    inst = load_instance(path)
    res = mrta_opt.solve(inst, solver="greedy", seed=0, bound=None)
    assert res.status is Status.FEASIBLE and res.solution is not None
    assert all(res.route_costs) and len(res.route_costs) == inst.n_robots


def test_generate_help_documents_the_default_budget() -> None:
    proc = run_cli("generate", "--help")
    assert proc.returncode == 0
    text = " ".join(proc.stdout.split())
    assert "500" in text and "unlimited" in text and "solvable" in text


def test_generator_arguments_out_of_range_are_one_line(tmp_path) -> None:
    for args, field in [
        (["--sites", "0"], "sites"),
        (["--size", "0"], "size"),
        (["--robots", "0"], "robots"),
        (["--budget", "-5"], "budget"),
        (["--map", str(ROOM), "--sites", "5000"], "sites"),
        # numpy's own errors once (exit 4, "internal error"): a negative seed, an infinite square
        (["--seed", "-1"], "seed: must be a non-negative integer, got -1"),
        (["--map", str(ROOM), "--seed", "-2"], "seed"),
        (["--size", "inf"], "size: must be a finite number"),
    ]:
        proc = run_cli("generate", *args, "-o", str(tmp_path / "x.vrp"))
        assert proc.returncode == 2, (args, proc.stderr)
        assert proc.stderr.count("\n") == 1 and field in proc.stderr, proc.stderr
    with pytest.raises(InstanceError, match="sites"):
        generate.grid_cells(ROOM, 0)
    for seed in (-1, 1.5, True, None):
        with pytest.raises(InstanceError, match="seed"):
            generate.paper_instance(12, 2, seed=seed)
    assert generate.paper_instance(12, 2, seed=np.int64(5)).name == "uniform-n12-m2-s5"


@pytest.mark.slow
def test_20000_sites_read_back(tmp_path) -> None:
    path = tmp_path / "big.vrp"
    generate.write_uniform(path, sites=20000, robots=10, budget=None)
    inst = load_instance(path)  # a 3.2 GB matrix, built once
    assert inst.n_sites == 20000 and not inst.cost.flags.writeable
    assert inst.cost[0, 1] == pytest.approx(np.hypot(*inst.coords[1]))


# -- measurement types, sensors, speeds, objective (issue 10) -----------------------------------
TYPED = {"types": "A,B,C", "sensors": "A;B;C;A,B,C"}
PAPER_COMMENT = "mrta-opt generate --sites 49 --robots 4 --seed 0 --budget 500 {} --size 100; " + (
    "uniform in [0,100]^2, depot (0,0), numpy default_rng"
)
#: The bundled examples: the generator's options, and the flags their COMMENT records.
EXAMPLES = {
    "paper-typed-s0": (TYPED, "--types A,B,C --sensors 'A;B;C;A,B,C'"),
    "paper-speeds-s0": ({"speeds": "1,1,1.5,2"}, "--speeds 1,1,1.5,2"),
    "paper-makespan-s0": ({"objective": "makespan"}, "--objective makespan"),
}


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_bundled_examples_are_regenerated_byte_for_byte(tmp_path, name) -> None:
    options, flags = EXAMPLES[name]
    out = tmp_path / f"{name}.vrp"
    generate.write_uniform(out, 49, 4, 500.0, 0, 100.0, PAPER_COMMENT.format(flags), **options)
    assert out.read_text() == (INSTANCES / f"{name}.vrp").read_text()
    assert load_instance(out).name == name


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_bundled_examples_from_the_command_in_their_comment(tmp_path, name) -> None:
    if "--types" not in run_cli("generate", "--help").stdout:
        pytest.skip("mrta-opt generate has no --types, --sensors, --speeds, --objective yet")
    import shlex

    _, flags = EXAMPLES[name]
    out = tmp_path / f"{name}.vrp"
    args = shlex.split(f"--sites 49 --robots 4 --seed 0 --budget 500 {flags} --size 100")
    proc = run_cli("generate", *args, "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    assert out.read_text() == (INSTANCES / f"{name}.vrp").read_text()


def test_typed_files_read_back_as_the_instances(tmp_path) -> None:
    options = {**TYPED, "types_per_site": 2, "sensors": "A,B;B,C;A,C;all", "speeds": [1, 2, 1, 3]}
    path = tmp_path / "t.vrp"
    generate.write_uniform(path, 60, 4, None, 3, objective="makespan", **options)
    inst, ref = (
        load_instance(path),
        generate.paper_instance(60, 4, None, 3, objective="makespan", **options),
    )
    assert inst.name == ref.name == "uniform-n60-m4-typed-speeds-makespan-s3"
    assert inst.site_types == ref.site_types and inst.robot_sensors == ref.robot_sensors
    assert np.array_equal(inst.robot_speeds, ref.robot_speeds) and inst.objective == ref.objective
    assert all(len(t) == 2 for t in inst.site_types[1:]) and inst.site_types[0] == frozenset()
    assert inst.robot_sensors[3] == frozenset("ABC")
    assert inst.requirements == {"makespan", "robot-costs", "task-types"}

    grid = tmp_path / "g.vrp"
    generate.write_grid(grid, ROOM, 30, 3, seed=1, types=["x", "y"], sensors="x;y;x,y")
    inst, ref = (
        load_instance(grid),
        generate.grid_instance(str(ROOM), 30, 3, seed=1, types=["x", "y"], sensors="x;y;x,y"),
    )
    assert inst.name == ref.name == "room-32-32-4-n30-m3-typed-s1"
    assert inst.site_types == ref.site_types and np.array_equal(inst.allowed, ref.allowed)


def test_the_points_do_not_depend_on_the_options() -> None:
    plain = generate.paper_instance(seed=5)
    typed = generate.paper_instance(seed=5, types="A,B", types_per_site=2, speeds="2,1,1,1")
    assert np.array_equal(plain.coords, typed.coords)
    # each site one type by default, uniformly: about a third of 3000 sites each
    many = generate.paper_instance(3000, 4, None, seed=1, types="A,B,C")
    counts = [sum(t == frozenset(x) for t in many.site_types) for x in "ABC"]
    assert sum(counts) == 3000 and min(counts) > 900
    again = generate.paper_instance(3000, 4, None, seed=1, types="A,B,C")
    assert again.site_types == many.site_types  # the seed decides


@pytest.mark.parametrize(
    ("spec", "expected"),
    [
        ("all", None),
        (None, None),
        ("A,B", [{"A", "B"}] * 3),  # one group: every robot's
        ("A;B;all", [{"A"}, {"B"}, {"A", "B"}]),
        (" A , B ;B;", [{"A", "B"}, {"B"}, set()]),  # an empty group carries nothing
        ([["A"], ["B"], ["A", "B"]], [{"A"}, {"B"}, {"A", "B"}]),
    ],
)
def test_sensor_specs(spec, expected) -> None:
    got = generate.parse_sensors(spec, 3, ("A", "B"))
    assert got == (None if expected is None else tuple(frozenset(s) for s in expected))


@pytest.mark.parametrize(
    ("options", "field", "what"),
    [
        ({"types": ""}, "types", "at least one type"),
        ({"types": "A,,B"}, "types", "''"),
        ({"types": "A,A"}, "types", "A given twice"),
        ({"types": "A,b c"}, "types", "'b c'"),
        ({"types": "A,all"}, "types", "'all'"),
        ({"types": "A,B", "types_per_site": 3}, "types_per_site", "1..2"),
        ({"types": "A,B", "types_per_site": 0}, "types_per_site", "1..2"),
        ({"types": "A,B", "sensors": "A;B"}, "sensors", "2 groups for 4 robots"),
        ({"types": "A,B", "sensors": "A;B;A;D"}, "sensors", "robot 4: 'D' is not one of the types"),
        ({"types": "A,B", "sensors": "A;A;A;A"}, "sensors", "no robot carries type B"),
        ({"sensors": "A;B;A;B"}, "sensors", "give types too"),
        (
            {"types": "A,B,C", "types_per_site": 2, "sensors": "A,B;A,B;C;C"},
            "sensors",
            "done in one visit",
        ),
        ({"speeds": "1,2"}, "speeds", "2 speeds for 4 robots"),
        ({"speeds": "1,2,x,1"}, "speeds", "'x' is not a number"),
        ({"speeds": "1,0,1,1"}, "speeds", "'0' must be a number > 0"),
        ({"objective": "minmax"}, "objective", "'minmax'"),
    ],
)
def test_option_errors_name_the_option(tmp_path, options, field, what) -> None:
    for make in (
        lambda: generate.write_uniform(tmp_path / "x.vrp", 20, 4, None, 0, **options),
        lambda: generate.paper_instance(20, 4, None, 0, **options),
    ):
        with pytest.raises(InstanceError) as err:
            make()
        message = str(err.value)
        assert message.startswith(f"{field}: ") and what in message, message
    assert not (tmp_path / "x.vrp").exists()


def test_typed_paper_example_is_feasible_for_the_fleet() -> None:
    # robots 1..3 carry one sensor each, robot 4 all three: a route per sensor fits 500
    inst = load_instance(INSTANCES / "paper-typed-s0.vrp")
    assert inst.allowed[:, 1:].sum(axis=1).tolist() == [21, 13, 15, 49]
    assert inst.unreachable_sites().size == 0
