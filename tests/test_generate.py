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
    ]:
        proc = run_cli("generate", *args, "-o", str(tmp_path / "x.vrp"))
        assert proc.returncode == 2, (args, proc.stderr)
        assert proc.stderr.count("\n") == 1 and field in proc.stderr, proc.stderr
    with pytest.raises(InstanceError, match="sites"):
        generate.grid_cells(ROOM, 0)


@pytest.mark.slow
def test_20000_sites_read_back(tmp_path) -> None:
    path = tmp_path / "big.vrp"
    generate.write_uniform(path, sites=20000, robots=10, budget=None)
    inst = load_instance(path)  # a 3.2 GB matrix, built once
    assert inst.n_sites == 20000 and not inst.cost.flags.writeable
    assert inst.cost[0, 1] == pytest.approx(np.hypot(*inst.coords[1]))
