"""The Instance's cost matrix: what it refuses, what it copies, and what it takes over."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from mrta_opt import Instance, InstanceError
from mrta_opt.generate import paper_instance
from mrta_opt.io import distances
from mrta_opt.io.distances import distance_matrix


def square(n: int = 4) -> np.ndarray:
    xy = np.random.default_rng(n).uniform(0, 10, (n, 2))
    return distance_matrix(xy, "EXACT_2D")


@pytest.mark.parametrize(
    ("value", "said"),
    [
        (np.nan, "cost: entry (1, 2) is not a number"),
        (np.inf, "cost: entry (1, 2) is infinite: unreachable"),
        (-np.inf, "cost: entry (1, 2) is infinite: unreachable"),
        (-1.0, "cost: entries must be non-negative"),
        (-0.5, "cost: entries must be non-negative"),
    ],
)
def test_a_bad_entry_is_refused_in_one_line(value: float, said: str) -> None:
    cost = square()
    cost[1, 2] = value
    with pytest.raises(InstanceError) as err:
        Instance(cost=cost, n_robots=1)
    assert str(err.value) == said


def test_the_first_bad_entry_is_named_when_there_are_several() -> None:
    cost = square(6)
    cost[4, 1] = np.inf
    cost[2, 3] = np.nan
    with pytest.raises(InstanceError, match=r"entry \(2, 3\) is not a number"):
        Instance(cost=cost, n_robots=1)


def test_a_bad_diagonal_is_ignored_and_negative_zero_accepted() -> None:
    cost = square()
    cost[2, 2] = np.nan  # a node's cost to itself is never used
    cost[0, 1] = -0.0
    inst = Instance(cost=cost, n_robots=1)
    assert inst.cost[2, 2] == 0.0 and inst.cost[0, 1] == 0.0


def test_a_writeable_matrix_is_copied() -> None:
    cost = square()
    inst = Instance(cost=cost, n_robots=1)
    before = inst.cost.copy()
    cost[0, 1] = 99.0  # the caller's array is the caller's
    assert np.array_equal(inst.cost, before)
    assert not inst.cost.flags.writeable


def test_a_read_only_owned_matrix_is_taken_over_without_a_copy() -> None:
    cost = square()
    cost.setflags(write=False)
    assert Instance(cost=cost, n_robots=1).cost is cost


def test_generating_an_instance_holds_one_matrix_at_its_peak(monkeypatch) -> None:
    # 2,000 nodes: 32 MB per matrix. The generator hands its matrix over (no copy) and the checks
    # make no n x n temporary, so the peak is one matrix and a block of rows' temporary for each
    # thread that fills the matrix (2**18 entries, 2.1 MB, here; up to four), not two matrices.
    monkeypatch.setattr(distances, "_BLOCK", 1 << 18)
    sites, matrix = 1999, 8 * 2000 * 2000
    paper_instance(sites=30, robots=2, budget=None, seed=0)  # imports and caches first
    tracemalloc.start()
    try:
        inst = paper_instance(sites=sites, robots=4, budget=None, seed=0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert inst.n_nodes == sites + 1
    assert peak < 1.75 * matrix, f"peak {peak / 1e6:.1f} MB for a {matrix / 1e6:.1f} MB matrix"


def test_budgeted_when_some_robot_has_a_finite_budget():
    cost = np.array([[0.0, 1.0], [1.0, 0.0]])
    assert not Instance(cost=cost, n_robots=2).budgeted
    assert not Instance(cost=cost, n_robots=2, budgets=np.inf).budgeted
    assert Instance(cost=cost, n_robots=2, budgets=5.0).budgeted
    assert Instance(cost=cost, n_robots=2, budgets=[np.inf, 5.0]).budgeted


@pytest.mark.parametrize("n", [1, 2, 7, 512, 513, 1100])
def test_symmetry_is_judged_tile_by_tile_over_the_whole_matrix(n):
    from mrta_opt.instance import _is_symmetric

    rng = np.random.default_rng(n)
    a = rng.random((n, n))
    sym = a + a.T
    assert _is_symmetric(sym)
    for i, j in {(n - 1, 0), (0, n - 1), (n // 2, n - 1), (n - 1, n // 3)}:
        if i != j:
            off = sym.copy()
            off[i, j] += 1e-12
            assert not _is_symmetric(off), (i, j)
    if n > 1:
        np.fill_diagonal(sym, 0.0)
        assert Instance(cost=sym, n_robots=1).symmetric
        sym[0, n - 1] += 1.0
        assert not Instance(cost=sym, n_robots=1).symmetric
