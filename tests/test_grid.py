"""Grid maps with obstacles: MovingAI maps, Dijkstra costs, kept paths, grid instance files."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import INSTANCES

from mrta_opt import load_instance, solve
from mrta_opt.errors import InstanceError
from mrta_opt.generate import grid_instance
from mrta_opt.grid import random_cells, read_map, shortest_paths

ROOM = INSTANCES / "room-32-32-4.map"


def write_map(tmp_path, rows, name="m.map"):
    path = tmp_path / name
    path.write_text(
        f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows)
    )
    return path


def test_room_map_has_the_published_state_count():
    # 682 free cells: the "Num. of States" of room-32-32-4 on the MAPF benchmark pages
    free = read_map(ROOM)
    assert free.shape == (32, 32) and int(free.sum()) == 682


def test_wall_forces_a_detour(tmp_path):
    free = read_map(write_map(tmp_path, [".....", ".@@@.", "....."]))
    # from (x, y) = (0, 1) to (4, 1) around the wall along row 0: no diagonal step past the
    # wall's ends (that would cut its corner), so 1 + 4 + 1
    cost, paths = shortest_paths(free, np.array([[0, 1], [4, 1]]))
    assert cost[0, 1] == pytest.approx(6.0)
    path = paths[0, 1]
    # corners only; above or below the wall (a tie)
    assert path.tolist() in ([[0, 1], [0, 0], [4, 0], [4, 1]], [[0, 1], [0, 2], [4, 2], [4, 1]])
    assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(cost[0, 1])
    back = paths[1, 0]  # may be another path of the same length
    assert back[0].tolist() == [4, 1] and back[-1].tolist() == [0, 1]
    assert np.hypot(*np.diff(back, axis=0).T).sum() == pytest.approx(cost[1, 0])
    assert len(paths) == 2


def test_no_corner_cutting(tmp_path):
    free = read_map(write_map(tmp_path, [".@", "@."]))
    with pytest.raises(InstanceError, match="cannot be reached"):
        shortest_paths(free, np.array([[0, 0], [1, 1]]))
    free = read_map(write_map(tmp_path, ["..", "@."]))
    cost, _ = shortest_paths(free, np.array([[0, 0], [1, 1]]))
    assert cost[0, 1] == pytest.approx(2.0)  # around the corner, not sqrt(2) across it
    free = read_map(write_map(tmp_path, ["..", ".."]))
    cost, _ = shortest_paths(free, np.array([[0, 0], [1, 1]]))
    assert cost[0, 1] == pytest.approx(math.sqrt(2))  # open corner: the diagonal step


def test_paths_are_free_and_as_long_as_their_costs():
    inst = grid_instance(str(ROOM), sites=12, robots=3, seed=1)
    free = read_map(ROOM)
    for i in range(inst.n_nodes):
        for j in range(inst.n_nodes):
            if i == j:
                continue
            path = inst.leg(i, j)
            assert path[0].tolist() == inst.coords[i].tolist()
            assert path[-1].tolist() == inst.coords[j].tolist()
            assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(inst.cost[i, j])
            x, y = path[:, 0].astype(int), path[:, 1].astype(int)
            assert free[y, x].all()
    assert inst.cost.min() >= 0 and np.allclose(inst.cost, inst.cost.T)


def test_bundled_grid_instance_reads_with_its_paths():
    inst = load_instance(INSTANCES / "room-s0.vrp")
    ref = grid_instance(str(ROOM), sites=30, robots=4, seed=0)
    assert inst.edge_weight_type == "GRID" and inst.paths is not None
    assert np.array_equal(inst.cost, ref.cost)
    res = solve(inst, solver="cluster-2opt")
    assert res.solution is not None and res.metrics.crossings is not None


def test_random_cells_are_distinct_and_free():
    free = read_map(ROOM)
    cells = random_cells(free, 50, np.random.default_rng(3))
    assert len({tuple(c) for c in cells.tolist()}) == 50
    assert free[cells[:, 1], cells[:, 0]].all()


@pytest.mark.parametrize(
    "body, field",
    [
        ("GRID_MAP : m.map\n", "NODE_COORD_SECTION"),  # node 2 on the wall
        ("", "GRID_MAP"),  # GRID without its map
        ("GRID_MAP : missing.map\n", "missing.map: file not found"),
    ],
)
def test_bad_grid_files(tmp_path, body, field):
    write_map(tmp_path, [".....", ".@@@.", "....."])
    path = tmp_path / "g.vrp"
    path.write_text(
        "NAME : g\nDIMENSION : 2\nEDGE_WEIGHT_TYPE : GRID\n"
        + body
        + "NODE_COORD_SECTION\n1 0 1\n2 2 1\nEOF\n"
    )
    with pytest.raises(InstanceError, match=field):
        load_instance(path)


def test_bad_map_files(tmp_path):
    bad = tmp_path / "b.map"
    bad.write_text("type octile\nheight 3\nwidth 3\nmap\n...\n...\n")
    with pytest.raises(InstanceError, match="height: 3 declared but the map has 2 rows"):
        read_map(bad)
    bad.write_text("type octile\nheight 1\nwidth 3\nmap\n.x.\n")
    with pytest.raises(InstanceError, match="unknown cell symbol"):
        read_map(bad)
