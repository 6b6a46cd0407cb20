"""Instance generators: the paper's scenario, uniform points, and sites on a grid map.

The paper ("Multi-Robot Task Allocation for Homogeneous Tasks with Collision Avoidance via Spatial
Clustering"): 49 sites uniform in a 100 m x 100 m square, the depot at (0, 0), 4 robots with a
travel budget of 500 m each, speed 1 m/s, unrounded Euclidean distances (EXACT_2D).

The ``write_*`` functions write a file straight from the drawn points, building no distance
matrix (an instance of 50,000 sites is written in a second; its matrix would be 20 GB); the
``*_instance`` functions build the :class:`~mrta_opt.instance.Instance` in memory.
"""

from __future__ import annotations

import os

import numpy as np

from .errors import InstanceError
from .grid import random_cells, read_map, shortest_paths
from .instance import Instance
from .io.tsplib import distance_matrix, write_points

PAPER_SCENARIO = (49, 4, 100.0)
"""The paper's sites, robots and square side, for which :data:`PAPER_BUDGET` applies."""
PAPER_BUDGET = 500.0


def default_budget(sites: int, robots: int, size: float = 100.0) -> float | None:
    """The budget a generated instance gets unless one is asked for: the paper's 500 m in the
    paper's scenario (:data:`PAPER_SCENARIO`), else ``None`` (unlimited).

    Unlimited keeps every generated instance solvable whatever its size (as long as there are
    at least as many sites as robots, since every robot serves a site unless ``allow_idle``);
    a fixed number would be loose for a few sites in a small square and impossible for many
    sites in a large one.
    """
    return PAPER_BUDGET if (sites, robots, size) == PAPER_SCENARIO else None


def uniform_points(sites: int, seed: int = 0, size: float = 100.0) -> np.ndarray:
    """The depot at the origin (row 0), then ``sites`` points drawn by
    ``numpy.random.default_rng(seed)`` uniformly in ``[0, size]^2``."""
    if sites < 1:
        raise InstanceError(f"sites: must be >= 1, got {sites}")
    if not size > 0:
        raise InstanceError(f"size: must be > 0, got {size}")
    rng = np.random.default_rng(seed)
    return np.vstack([[0.0, 0.0], rng.uniform(0.0, size, size=(sites, 2))])


def uniform_name(sites: int, robots: int, budget: float | None, seed: int, size: float) -> str:
    """``paper-s{seed}`` for the paper's scenario with its budget, else
    ``uniform-n{sites}-m{robots}-s{seed}``."""
    if (sites, robots, size) == PAPER_SCENARIO and budget == PAPER_BUDGET:
        return f"paper-s{seed}"
    return f"uniform-n{sites}-m{robots}-s{seed}"


def paper_instance(
    sites: int = 49,
    robots: int = 4,
    budget: float | None = PAPER_BUDGET,
    seed: int = 0,
    size: float = 100.0,
) -> Instance:
    """The paper's scenario: :func:`uniform_points` as an EXACT_2D instance with speed 1."""
    coords = uniform_points(sites, seed, size)
    return Instance(
        cost=distance_matrix(coords, "EXACT_2D"),
        coords=coords,
        depot=0,
        n_robots=robots,
        budgets=budget,
        speed=1.0,
        name=uniform_name(sites, robots, budget, seed, size),
        edge_weight_type="EXACT_2D",
    )


def write_uniform(
    path: str | os.PathLike[str],
    sites: int = 49,
    robots: int = 4,
    budget: float | None = PAPER_BUDGET,
    seed: int = 0,
    size: float = 100.0,
    comment: str | None = None,
) -> None:
    """Write the file of :func:`paper_instance` with these arguments, without building it."""
    coords = uniform_points(sites, seed, size)
    write_points(
        path,
        coords,
        "EXACT_2D",
        robots=robots,
        budget=budget,
        name=uniform_name(sites, robots, budget, seed, size),
        comment=comment,
    )


def map_stem(map_path: str | os.PathLike[str]) -> str:
    return os.path.basename(os.fspath(map_path)).removesuffix(".map")


def grid_cells(map_path: str | os.PathLike[str], sites: int, seed: int = 0) -> np.ndarray:
    """The depot (row 0) and ``sites`` sites on distinct random free cells of a MovingAI map's
    largest connected region, as ``(column, row)`` rows, drawn by
    ``numpy.random.default_rng(seed)``."""
    if sites < 1:
        raise InstanceError(f"sites: must be >= 1, got {sites}")
    return random_cells(read_map(map_path), sites + 1, np.random.default_rng(seed))


def grid_instance(
    map_path: str,
    sites: int = 49,
    robots: int = 4,
    budget: float | None = None,
    seed: int = 0,
) -> Instance:
    """:func:`grid_cells` as an instance: costs are shortest paths around the obstacles, and
    the paths are kept."""
    free = read_map(map_path)
    cells = grid_cells(map_path, sites, seed)
    cost, paths = shortest_paths(free, cells)
    return Instance(
        cost=cost,
        coords=cells.astype(float),
        paths=paths,
        n_robots=robots,
        budgets=budget,
        name=f"{map_stem(map_path)}-n{sites}-m{robots}-s{seed}",
        edge_weight_type="GRID",
    )


def write_grid(
    path: str | os.PathLike[str],
    map_path: str | os.PathLike[str],
    sites: int = 49,
    robots: int = 4,
    budget: float | None = None,
    seed: int = 0,
    comment: str | None = None,
) -> None:
    """Write the file of :func:`grid_instance` with these arguments without finding any path
    (the reader does that when the file is solved); the map is named relative to ``path``.

    Every cell is in the map's largest connected region, so every site can be reached."""
    cells = grid_cells(map_path, sites, seed)
    grid_map = os.path.relpath(map_path, start=os.path.dirname(os.path.abspath(path)))
    write_points(
        path,
        cells.astype(float),
        "GRID",
        robots=robots,
        budget=budget,
        name=f"{map_stem(map_path)}-n{sites}-m{robots}-s{seed}",
        comment=comment,
        grid_map=grid_map,
    )
