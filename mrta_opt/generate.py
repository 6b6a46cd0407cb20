"""Instance generators: the paper's scenario.

The paper ("Multi-Robot Task Allocation for Homogeneous Tasks with Collision Avoidance via Spatial
Clustering"): 49 sites uniform in a 100 m x 100 m square, the depot at (0, 0), 4 robots with a
travel budget of 500 m each, speed 1 m/s, unrounded Euclidean distances (EXACT_2D).
"""

from __future__ import annotations

import numpy as np

from .errors import InstanceError
from .grid import random_cells, read_map, shortest_paths
from .instance import Instance
from .io.tsplib import distance_matrix


def paper_instance(
    sites: int = 49,
    robots: int = 4,
    budget: float | None = 500.0,
    seed: int = 0,
    size: float = 100.0,
) -> Instance:
    """The paper's scenario: ``sites`` points drawn by ``numpy.random.default_rng(seed)``
    uniformly in ``[0, size]^2`` after the depot at the origin (node 1)."""
    if sites < 1:
        raise InstanceError(f"sites: must be >= 1, got {sites}")
    if not size > 0:
        raise InstanceError(f"size: must be > 0, got {size}")
    rng = np.random.default_rng(seed)
    coords = np.vstack([[0.0, 0.0], rng.uniform(0.0, size, size=(sites, 2))])
    return Instance(
        cost=distance_matrix(coords, "EXACT_2D"),
        coords=coords,
        depot=0,
        n_robots=robots,
        budgets=budget,
        speed=1.0,
        name=f"paper-s{seed}"
        if (sites, robots, budget, size) == (49, 4, 500.0, 100.0)
        else f"uniform-n{sites}-m{robots}-s{seed}",
        edge_weight_type="EXACT_2D",
    )


def grid_instance(
    map_path: str,
    sites: int = 49,
    robots: int = 4,
    budget: float | None = None,
    seed: int = 0,
) -> Instance:
    """Depot and ``sites`` sites on distinct random free cells of a MovingAI map (its largest
    connected region), drawn by ``numpy.random.default_rng(seed)``; costs are shortest paths
    around the obstacles, and the paths are kept."""
    free = read_map(map_path)
    cells = random_cells(free, sites + 1, np.random.default_rng(seed))
    cost, paths = shortest_paths(free, cells)
    stem = str(map_path).rsplit("/", 1)[-1].removesuffix(".map")
    return Instance(
        cost=cost,
        coords=cells.astype(float),
        paths=paths,
        n_robots=robots,
        budgets=budget,
        name=f"{stem}-n{sites}-m{robots}-s{seed}",
        edge_weight_type="GRID",
    )
