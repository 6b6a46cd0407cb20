"""An instance too large for memory is one clear line before anything is allocated (issue 8)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mrta_opt.instance
from mrta_opt import load_instance
from mrta_opt.errors import InputError, ResourceError
from mrta_opt.instance import Instance, available_memory, check_matrix_memory
from mrta_opt.io import distances, tsplib

REPO = Path(__file__).resolve().parents[2]
ROOM = REPO / "instances" / "room-32-32-4.map"


def big_file(tmp_path: Path, n: int, extra: str = "") -> Path:
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 1000, (n, 2)).round(1)
    body = "\n".join(f"{i} {x} {y}" for i, (x, y) in enumerate(xy, start=1))
    path = tmp_path / f"big{n}.tsp"
    path.write_text(
        f"NAME : big\nTYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EUC_2D\n{extra}"
        f"NODE_COORD_SECTION\n{body}\nEOF\n"
    )
    return path


@pytest.fixture
def memory(monkeypatch):
    """Set the memory the system reports as available (bytes)."""

    def set_to(nbytes: int | None) -> None:
        monkeypatch.setattr(mrta_opt.instance, "available_memory", lambda: nbytes)

    return set_to


def test_available_memory_reads_meminfo() -> None:
    free = available_memory()
    if not Path("/proc/meminfo").exists():
        assert free is None
    else:
        assert isinstance(free, int) and free > 0


def test_too_large_a_file_is_refused_before_building(tmp_path, memory, monkeypatch) -> None:
    path = big_file(tmp_path, 50_000)
    memory(8 * 10**9)

    def no_matrix(*args, **kwargs):
        raise AssertionError("the matrix must not be built")

    monkeypatch.setattr(tsplib, "distance_matrix", no_matrix)
    with pytest.raises(ResourceError) as info:
        load_instance(path)
    message = str(info.value)
    assert isinstance(info.value, InputError)  # the CLI's one line, never a traceback
    assert "\n" not in message
    assert message.startswith(f"{path}: DIMENSION: 50000 nodes need 20.0 GB")
    assert "a cost matrix of 50000 x 50000, n*n*8 bytes" in message
    assert "only 8.0 GB is available (MemAvailable)" in message
    assert "about 31622 nodes fit" in message  # sqrt(8e9 / 8)


def test_a_file_that_fits_is_read(tmp_path, memory) -> None:
    path = big_file(tmp_path, 300)
    memory(300 * 300 * 8)  # exactly enough
    assert load_instance(path).n_nodes == 300
    memory(300 * 300 * 8 - 1)
    with pytest.raises(ResourceError, match="about 299 nodes fit"):
        load_instance(path)
    memory(None)  # the system does not say: nothing to check against
    assert load_instance(path).n_nodes == 300


def test_explicit_and_grid_files_are_checked_too(tmp_path, memory) -> None:
    n = 3
    explicit = tmp_path / "e.tsp"
    explicit.write_text(
        f"NAME : e\nTYPE : TSP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : EXPLICIT\n"
        "EDGE_WEIGHT_FORMAT : UPPER_ROW\nEDGE_WEIGHT_SECTION\n1 2 3\nEOF\n"
    )
    grid = tmp_path / "g.vrp"
    grid.write_text(
        f"NAME : g\nTYPE : CVRP\nDIMENSION : {n}\nEDGE_WEIGHT_TYPE : GRID\n"
        f"GRID_MAP : {ROOM}\nNODE_COORD_SECTION\n1 1 1\n2 2 1\n3 1 2\nDEPOT_SECTION\n1\n-1\nEOF\n"
    )
    memory(n * n * 8 + 10)
    with pytest.raises(ResourceError, match=r"e\.tsp: DIMENSION: 3 nodes need"):
        load_instance(explicit)  # the section's numbers and the matrix
    with pytest.raises(ResourceError, match=r"g\.vrp: DIMENSION: 3 nodes need .* working memory"):
        load_instance(grid)  # a Dijkstra over the 32 x 32 map per node
    memory(None)
    assert load_instance(explicit).n_nodes == load_instance(grid).n_nodes == n


def test_distance_matrix_and_allocation_failures_are_resource_errors(memory, monkeypatch) -> None:
    memory(1000)
    with pytest.raises(ResourceError, match="coords: 20 nodes need"):
        tsplib.distance_matrix(np.zeros((20, 2)), "EUC_2D")
    memory(None)

    def fail(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(tsplib.np, "empty", fail)
    with pytest.raises(ResourceError, match="no memory for the 20 x 20 distance matrix"):
        tsplib.distance_matrix(np.zeros((20, 2)), "EUC_2D")


def test_check_matrix_memory_message_names_where() -> None:
    free = available_memory()
    if free is None:
        pytest.skip("no MemAvailable on this system")
    n = int((free / 8) ** 0.5) + 1000
    with pytest.raises(ResourceError, match=f"^somewhere: {n} nodes need"):
        check_matrix_memory(n, "somewhere")


def test_reader_hands_its_matrix_over_without_a_copy(tmp_path) -> None:
    inst = load_instance(big_file(tmp_path, 50))
    assert not inst.cost.flags.writeable
    # a new fleet shares the read-only matrix rather than copying n x n values
    assert inst.with_fleet(robots=3).cost is inst.cost
    # a writeable array is still copied, so the caller cannot change the instance
    cost = np.array(inst.cost)
    copy = Instance(cost=cost)
    cost[0, 1] = 99.0
    assert copy.cost[0, 1] == inst.cost[0, 1]
    # a read-only matrix with a non-zero diagonal gets a zeroed copy
    diag = np.ones((3, 3))
    diag.setflags(write=False)
    zeroed = Instance(cost=diag)
    assert zeroed.cost is not diag and not np.diagonal(zeroed.cost).any()


@pytest.mark.parametrize("threads", [1, 3])
def test_blocked_distance_matrix_matches_the_full_formula(monkeypatch, threads) -> None:
    monkeypatch.setattr(distances, "_THREADS", threads)
    rng = np.random.default_rng(3)
    coords = rng.uniform(-50, 50, (97, 2))
    geo = rng.uniform(-80, 80, (97, 2))
    for kind in tsplib.COORD_TYPES:
        pts = geo if kind == "GEO" else coords
        whole = tsplib.COORD_TYPES[kind](pts)
        np.fill_diagonal(whole, 0.0)
        monkeypatch.setattr(distances, "_BLOCK", 97 * 5)  # blocks of 5 rows, the last of 2
        assert np.array_equal(tsplib.distance_matrix(pts, kind), whole), kind


def test_a_large_matrix_leaves_numpys_huge_page_setting_as_it_was(monkeypatch) -> None:
    switch = distances._huge_page_switch()
    if switch is None:
        pytest.skip("this numpy has no huge-page switch")
    seen = []

    def spy(on: bool) -> bool:
        seen.append(on)
        return switch(on)

    monkeypatch.setattr(distances, "_huge_page_switch", lambda: spy)
    pts = np.random.default_rng(0).uniform(0, 100, (3000, 2))  # 72 MB: plain pages
    for setting in (True, False):
        before = switch(setting)
        try:
            seen.clear()
            cost = tsplib.distance_matrix(pts, "EXACT_2D")
            assert seen == [False, setting] and switch(setting) is setting
        finally:
            switch(before)
    dx, dy = pts[0] - pts[1]
    assert cost[0, 1] == math.sqrt(dx * dx + dy * dy)
    seen.clear()
    tsplib.distance_matrix(pts[:100], "EXACT_2D")  # small: numpy's own allocation
    assert seen == []


def test_coordinate_distances_are_tsplib_formulas() -> None:
    # The in-place block computation against TSPLIB95's formulas written out element by element,
    # on points where Euclidean distances fall exactly on .5 (nint's rounding rule).
    rng = np.random.default_rng(5)
    pts = np.vstack([rng.uniform(-30, 30, (40, 2)), [[0, 0], [0.5, 0], [0, 2.5], [1.5, 2]]])
    pairs = [(i, j) for i in range(len(pts)) for j in range(len(pts)) if i != j]
    formulas = {
        "EXACT_2D": lambda d: d,
        "EUC_2D": lambda d: math.floor(d + 0.5),
        "CEIL_2D": math.ceil,
        "FLOOR_2D": math.floor,
    }
    for kind, rounding in formulas.items():
        got = tsplib.distance_matrix(pts, kind)
        for i, j in pairs:
            dx, dy = pts[i, 0] - pts[j, 0], pts[i, 1] - pts[j, 1]
            assert got[i, j] == rounding(math.sqrt(dx * dx + dy * dy)), (kind, i, j)
    assert tsplib.distance_matrix(pts, "EUC_2D")[40, 41] == 1.0  # 0.5 rounds up
    assert tsplib.distance_matrix(pts, "EUC_2D")[40, 42] == 3.0  # 2.5 rounds up


def test_cli_out_of_memory_is_one_line(tmp_path) -> None:
    free = available_memory()
    n = 100_000  # an 80 GB matrix
    if free is None or free >= 8 * n * n:
        pytest.skip("needs a system that reports less than 80 GB available")
    path = big_file(tmp_path, n)
    proc = subprocess.run(
        [sys.executable, "-m", "mrta_opt.cli", "solve", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode not in (0, 1), proc.stderr  # bad input / resources, not "no solution"
    assert proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert str(path) in proc.stderr and "80.0 GB" in proc.stderr and "MemAvailable" in proc.stderr
