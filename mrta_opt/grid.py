"""Grid maps with obstacles: shortest-path costs by Dijkstra, and the paths themselves.

A map is a boolean array ``free[row, col]`` (MovingAI's ``.map`` format is read by
:func:`read_map`). Robots move between the centres of free cells in 8 directions, a straight step
costing 1 and a diagonal one sqrt(2) (MovingAI's *octile* maps); a diagonal step needs both cells
beside it free, so paths never cut a blocked corner. Cell ``(row, col)`` sits at the point
``(x, y) = (col, row)``.

Costs between the nodes are shortest-path lengths (:func:`scipy.sparse.csgraph.dijkstra`, one
run per node). The paths are kept, as polylines through the cell centres, in a lazy
:class:`PathTable` that :attr:`mrta_opt.Instance.paths` holds, so plots and crossing checks
follow the real paths rather than straight lines through walls.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from .errors import InstanceError

FREE = "."  # MovingAI: '.' (and 'G', 'S') are passable; '@', 'O', 'T', 'W' are not
PASSABLE = frozenset(".GS")
KNOWN = frozenset(".GS@OTW")


def read_map(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a MovingAI ``.map`` file into ``free[row, col]``."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        raise InstanceError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InstanceError(f"{path}: cannot read map: {exc}") from None
    header: dict[str, str] = {}
    for k, line in enumerate(lines):
        if line.strip() == "map":
            body = lines[k + 1 :]
            break
        key, _, value = line.partition(" ")
        header[key.strip()] = value.strip()
    else:
        raise InstanceError(f"{path}: map: missing the 'map' line before the rows")
    try:
        height, width = int(header["height"]), int(header["width"])
    except (KeyError, ValueError):
        raise InstanceError(f"{path}: height/width: missing or not integers") from None
    body = [row for row in body if row.strip()]
    if len(body) != height:
        raise InstanceError(f"{path}: height: {height} declared but the map has {len(body)} rows")
    for r, row in enumerate(body):
        if len(row) != width:
            raise InstanceError(f"{path}: width: row {r} has {len(row)} cells, not {width}")
        bad = set(row) - KNOWN
        if bad:
            raise InstanceError(f"{path}: map: row {r} has unknown cell symbol(s) {sorted(bad)}")
    return np.array([[c in PASSABLE for c in row] for row in body], dtype=bool)


def grid_graph(free: np.ndarray):
    """Sparse adjacency matrix of the free cells (indexed ``row * width + col``), octile costs,
    no corner cutting."""
    h, w = free.shape
    rows, cols, costs = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        src = free[max(0, -dr) : h - max(0, dr), max(0, -dc) : w - max(0, dc)]
        r0, c0 = np.nonzero(src)
        r0, c0 = r0 + max(0, -dr), c0 + max(0, -dc)
        r1, c1 = r0 + dr, c0 + dc
        ok = free[r1, c1]
        if dr and dc:  # diagonal: both side cells must be free
            ok &= free[r0 + dr, c0] & free[r0, c0 + dc]
        a, b = r0[ok] * w + c0[ok], r1[ok] * w + c1[ok]
        step = math.sqrt(2.0) if dr and dc else 1.0
        rows += [a, b]
        cols += [b, a]
        costs += [np.full(a.size, step)] * 2
    n = h * w
    return coo_matrix(
        (np.concatenate(costs), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)
    ).tocsr()


class PathTable(Mapping):
    """Shortest paths between nodes, rebuilt on demand from Dijkstra's predecessor arrays.

    ``table[i, j]`` is the ``(k, 2)`` polyline of ``(x, y)`` cell centres from node ``i`` to
    node ``j`` (matrix indices): its end points and the cells where it turns. ``free`` is the
    map the paths run on (``free[row, col]``), kept so plots can draw the obstacles.
    """

    def __init__(
        self,
        predecessors: np.ndarray,
        cells: np.ndarray,
        width: int,
        free: np.ndarray | None = None,
    ):
        self._pred = predecessors
        self._cells = cells
        self._width = width
        self.free = free

    def __getitem__(self, key: tuple[int, int]) -> np.ndarray:
        i, j = key
        target, source = int(self._cells[j]), int(self._cells[i])
        seq = [target]
        while seq[-1] != source:
            prev = int(self._pred[i, seq[-1]])
            if prev < 0:
                raise KeyError(key)
            seq.append(prev)
        seq.reverse()
        flat = np.array(seq)
        pts = np.c_[flat % self._width, flat // self._width].astype(float)
        if len(pts) <= 2:
            return pts
        step = np.diff(pts, axis=0)
        turn = np.any(step[1:] != step[:-1], axis=1)  # keep only the corners of the path
        return pts[np.r_[True, turn, True]]

    def __iter__(self) -> Iterator[tuple[int, int]]:
        n = len(self._cells)
        return ((i, j) for i in range(n) for j in range(n) if i != j)

    def __len__(self) -> int:
        n = len(self._cells)
        return n * (n - 1)


def shortest_paths(free: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, PathTable]:
    """Shortest-path costs between the cells at ``points`` (``(x, y) = (col, row)``) and the
    paths. Raises :class:`InstanceError` for a blocked or unreachable point."""
    points = np.asarray(points)
    h, w = free.shape
    if points.ndim != 2 or points.shape[1] != 2 or not np.array_equal(points, np.round(points)):
        raise InstanceError("coords: grid nodes need integer (column, row) cells")
    x, y = points[:, 0].astype(int), points[:, 1].astype(int)
    outside = (x < 0) | (x >= w) | (y < 0) | (y >= h)
    if outside.any():
        k = int(np.argmax(outside))
        raise InstanceError(f"coords: node {k + 1} at {(x[k], y[k])} is outside the {w}x{h} map")
    blocked = ~free[y, x]
    if blocked.any():
        k = int(np.argmax(blocked))
        raise InstanceError(f"coords: node {k + 1} at {(x[k], y[k])} is on a blocked cell")
    cells = y * w + x
    dist, pred = dijkstra(grid_graph(free), indices=cells, return_predecessors=True)
    cost = dist[:, cells]
    if not np.isfinite(cost).all():
        i, j = np.argwhere(~np.isfinite(cost))[0]
        raise InstanceError(f"coords: node {j + 1} cannot be reached from node {i + 1} on the map")
    return cost, PathTable(pred, cells, w, free=free)


def random_cells(free: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` distinct free cells of the map's largest connected region, as ``(x, y)`` rows."""
    h, w = free.shape
    _, labels = connected_components(grid_graph(free), directed=False)
    flat = np.flatnonzero(free.reshape(-1))
    biggest = np.bincount(labels[flat]).argmax()
    region = flat[labels[flat] == biggest]
    if n > region.size:
        raise InstanceError(f"sites: {n} cells asked, the map's largest region has {region.size}")
    pick = rng.choice(region, size=n, replace=False)
    return np.c_[pick % w, pick // w]
