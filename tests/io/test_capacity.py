"""CVRPLIB capacities: refused where they would limit a route, ignored only when asked, with one
warning (issue 8)."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mrta_opt import load_instance
from mrta_opt.errors import InstanceError

REPO = Path(__file__).resolve().parents[2]
CVRPLIB = REPO / "tests" / "data" / "cvrplib"
REFERENCE = REPO.parent / "shared" / "reference" / "cvrplib"


def vrp(tmp_path: Path, capacity: str | None, demands: list[str] | None) -> Path:
    lines = ["NAME : cap", "TYPE : CVRP", "DIMENSION : 4", "EDGE_WEIGHT_TYPE : EUC_2D"]
    if capacity is not None:
        lines.append(f"CAPACITY : {capacity}")
    lines += ["VEHICLES : 2", "NODE_COORD_SECTION", "1 0 0", "2 3 4", "3 6 8", "4 0 8"]
    if demands is not None:
        lines += ["DEMAND_SECTION", *demands]
    lines += ["DEPOT_SECTION", "1", "-1", "EOF"]
    path = tmp_path / "cap.vrp"
    path.write_text("\n".join(lines) + "\n")
    return path


def cmt_files() -> list[Path]:
    files = sorted(CVRPLIB.glob("CMT*.vrp"))
    if REFERENCE.is_dir():
        files += sorted(REFERENCE.glob("CMT*.vrp"))
    return files


@pytest.mark.parametrize("path", cmt_files(), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_capacitated_files_are_refused_naming_file_and_field(path: Path) -> None:
    with pytest.raises(InstanceError) as info:
        load_instance(path)
    message = str(info.value)
    assert message.startswith(f"{path}: CAPACITY: ")
    assert "capacities are not part of this problem" in message
    assert "ignore_capacity=True" in message and "--ignore-capacity" in message
    assert "\n" not in message


def test_ignore_capacity_reads_the_rest_and_warns_once(caplog) -> None:
    with caplog.at_level(logging.WARNING, logger="mrta_opt.io"):
        inst = load_instance(CVRPLIB / "CMT1.vrp", ignore_capacity=True)
    assert inst.n_nodes == 51 and inst.n_robots == 1
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1
    record = warnings[0]
    assert record.name.startswith("mrta_opt.io")
    text = record.getMessage()
    assert "CMT1.vrp" in text and "CAPACITY 160" in text and "777" in text and "ignored" in text


@pytest.mark.parametrize(
    "capacity, demands",
    [
        ("10", ["1 0", "2 0", "3 0", "4 0"]),  # all-zero demands: nothing to carry
        ("100", None),  # CAPACITY without demands: nothing to carry
        (None, ["1 0", "2 5", "3 7", "4 9"]),  # demands without CAPACITY: no limit stated
        ("3", ["1 0", "2 1", "3 1", "4 1"]),  # one vehicle carries everything: never binds
        ("3", ["1 40", "2 1", "3 1", "4 1"]),  # the depot's demand carries nothing
    ],
    ids=["zero demands", "no demands", "no capacity", "fits one vehicle", "depot demand"],
)
def test_capacity_that_cannot_bind_is_read_silently(tmp_path, caplog, capacity, demands) -> None:
    with caplog.at_level(logging.DEBUG, logger="mrta_opt"):
        inst = load_instance(vrp(tmp_path, capacity, demands))
    assert inst.n_nodes == 4 and inst.n_robots == 2
    assert not caplog.records


def test_binding_capacity_on_a_small_file(tmp_path) -> None:
    path = vrp(tmp_path, "2", ["1 0", "2 1", "3 1", "4 1"])
    with pytest.raises(
        InstanceError, match=r"cap\.vrp: CAPACITY: 2, with site demands totalling 3"
    ):
        load_instance(path)
    inst = load_instance(path, ignore_capacity=True)
    assert np.isinf(inst.budgets).all()


@pytest.mark.parametrize(
    "capacity, demands, match",
    [
        ("-1", None, "CAPACITY: must be >= 0"),
        ("abc", None, "CAPACITY: 'abc' is not a number"),
        ("10", ["1 0", "2 1", "3 1"], "DEMAND_SECTION has 3 nodes"),
        ("10", ["1 0", "2 1", "3 1", "9 1"], "DEMAND_SECTION: node 9 is not a node id"),
        ("10", ["1 0", "2 1", "2 1", "4 1"], "DEMAND_SECTION: node 2 appears twice"),
        ("10", ["1 0", "2 -1", "3 1", "4 1"], "DEMAND_SECTION: node 2: demand '-1' must be >= 0"),
        ("10", ["1 0", "2 x", "3 1", "4 1"], "DEMAND_SECTION: 'x' is not a number"),
        ("10", ["1 0", "2 1 3", "3 1", "4 1"], "DEMAND_SECTION: expected 'id demand'"),
    ],
)
def test_malformed_capacity_data_is_one_line(tmp_path, capacity, demands, match) -> None:
    # checked even with ignore_capacity: a malformed file is malformed either way
    for ignore in (False, True):
        with pytest.raises(InstanceError, match=match) as info:
            load_instance(vrp(tmp_path, capacity, demands), ignore_capacity=ignore)
        assert str(info.value).startswith(str(tmp_path / "cap.vrp"))


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "mrta_opt.cli", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_refuses_a_capacitated_file_in_one_line() -> None:
    path = CVRPLIB / "CMT1.vrp"
    proc = run_cli("solve", str(path))
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert str(path) in proc.stderr and "CAPACITY" in proc.stderr
    assert "--ignore-capacity" in proc.stderr


def test_cli_ignore_capacity_says_so_once_and_solves() -> None:
    path = CVRPLIB / "CMT1.vrp"
    proc = run_cli(
        "solve",
        str(path),
        "--ignore-capacity",
        "--robots",
        "3",
        "--solver",
        "greedy",
        "--bound-time",
        "0",
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "ignored" in line]
    assert len(lines) == 1, proc.stderr
    assert "CMT1.vrp" in lines[0] and "CAPACITY 160" in lines[0]
    assert "ignored" not in proc.stdout
    assert "CMT1" in proc.stdout and "total cost" in proc.stdout
