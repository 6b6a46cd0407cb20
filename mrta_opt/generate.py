"""Instance generators: the paper's scenario, uniform points, and sites on a grid map.

The paper ("Multi-Robot Task Allocation for Homogeneous Tasks with Collision Avoidance via Spatial
Clustering"): 49 sites uniform in a 100 m x 100 m square, the depot at (0, 0), 4 robots with a
travel budget of 500 m each, speed 1 m/s, unrounded Euclidean distances (EXACT_2D).

The ``write_*`` functions write a file straight from the drawn points, building no distance
matrix (an instance of 50,000 sites is written in a second; its matrix would be 20 GB); the
``*_instance`` functions build the :class:`~mrta_opt.instance.Instance` in memory.

Every generator also takes, keyword-only, what issue 10 adds to an instance (see
:func:`fleet_fields`): measurement ``types`` drawn per site, the robots' ``sensors``, their
``speeds`` and the ``objective``. They are drawn after the points from the same
``numpy.random.default_rng(seed)``, so the points of a seed stay the same with or without them.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence

import numpy as np

from .errors import InstanceError
from .grid import random_cells, read_map, shortest_paths
from .instance import Instance, uncovered_task
from .io.extension import type_name_problem
from .io.tsplib import distance_matrix, write_points
from .objective import Objective

Types = str | Sequence[str] | None
"""Measurement types: ``"A,B,C"`` or ``["A", "B", "C"]``; ``None``: homogeneous tasks."""
Sensors = str | Sequence[Iterable[str]] | None
"""Per-robot sensors: ``"all"`` or ``None`` (every robot carries every type), or one group per
robot separated by ``;``, types in a group by ``,`` (``"A,B;C;A,C;all"``; an empty group carries
nothing; one group alone is every robot's), or a list of per-robot sets."""
Speeds = str | Sequence[float] | None
"""Per-robot speeds: ``"1,1,1.5,2"`` or ``[1, 1, 1.5, 2]`` (one value: every robot's)."""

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
    return _uniform_points(sites, _rng(seed), size)


def _rng(seed: int) -> np.random.Generator:
    """``numpy.random.default_rng(seed)``, for a seed that is a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InstanceError(f"seed: must be a non-negative integer, got {seed!r}")
    return np.random.default_rng(seed)


def _uniform_points(sites: int, rng: np.random.Generator, size: float) -> np.ndarray:
    if sites < 1:
        raise InstanceError(f"sites: must be >= 1, got {sites}")
    if not (size > 0 and math.isfinite(size)):
        raise InstanceError(f"size: must be a finite number > 0, got {size}")
    return np.vstack([[0.0, 0.0], rng.uniform(0.0, size, size=(sites, 2))])


# -- types, sensors, speeds ---------------------------------------------------------------------
def parse_types(types: Types) -> tuple[str, ...] | None:
    """The measurement types of ``types`` (``"A,B,C"`` or a list), in order, or ``None``."""
    if types is None:
        return None
    names = [t.strip() for t in types.split(",")] if isinstance(types, str) else list(types)
    if not names or names == [""]:
        raise InstanceError("types: give at least one type name, e.g. A,B,C")
    for name in names:
        problem = type_name_problem(name)
        if problem:
            raise InstanceError(f"types: {name!r}: {problem}")
        if name == "all":
            raise InstanceError("types: 'all' names every type in --sensors; call a type otherwise")
    if len(set(names)) != len(names):
        twice = next(t for t in names if names.count(t) > 1)
        raise InstanceError(f"types: {twice} given twice")
    return tuple(names)


def parse_sensors(
    sensors: Sensors, robots: int, types: Sequence[str]
) -> tuple[frozenset[str], ...] | None:
    """Each robot's sensors (see :data:`Sensors`), or ``None`` for "every robot carries every
    type". Every type must be carried by some robot, and a robot carries only listed types."""
    if sensors is None or (isinstance(sensors, str) and sensors.strip() == "all"):
        return None
    if isinstance(sensors, str):
        groups = [[t.strip() for t in g.split(",") if t.strip()] for g in sensors.split(";")]
    else:
        groups = [[str(t) for t in g] for g in sensors]
    if len(groups) == 1:
        groups = groups * robots
    if len(groups) != robots:
        raise InstanceError(
            f"sensors: {len(groups)} groups for {robots} robots; give one group per robot "
            "(separated by ';') or one for all"
        )
    known = set(types)
    out = []
    for k, group in enumerate(groups, start=1):
        if group == ["all"]:
            group = list(types)
        for name in group:
            if name not in known:
                raise InstanceError(
                    f"sensors: robot {k}: {name!r} is not one of the types ({', '.join(types)})"
                )
        out.append(frozenset(group))
    lone = [t for t in types if not any(t in s for s in out)]
    if lone:
        raise InstanceError(f"sensors: no robot carries type {lone[0]}, which sites are given")
    return tuple(out)


def parse_speeds(speeds: Speeds, robots: int) -> tuple[float, ...] | None:
    """Each robot's speed (see :data:`Speeds`), or ``None`` (every robot at speed 1)."""
    if speeds is None:
        return None
    raw = [t.strip() for t in speeds.split(",")] if isinstance(speeds, str) else list(speeds)
    values = []
    for token in raw:
        try:
            value = float(token)
        except (TypeError, ValueError):
            raise InstanceError(f"speeds: {token!r} is not a number") from None
        if not (math.isfinite(value) and value > 0):
            raise InstanceError(f"speeds: {token!r} must be a number > 0")
        values.append(value)
    if len(values) == 1:
        values = values * robots
    if len(values) != robots:
        raise InstanceError(
            f"speeds: {len(values)} speeds for {robots} robots; give one per robot or one for all"
        )
    return tuple(values)


def fleet_fields(
    rng: np.random.Generator,
    sites: int,
    robots: int,
    *,
    types: Types = None,
    types_per_site: int = 1,
    sensors: Sensors = None,
    speeds: Speeds = None,
    objective: Objective | str | None = None,
) -> dict[str, object]:
    """The :class:`~mrta_opt.instance.Instance` arguments of the generator's options, for
    ``sites`` sites after a depot in row 0; the site types are drawn by ``rng``.

    Parameters
    ----------
    types
        The measurement types (:data:`Types`). Each site gets ``types_per_site`` distinct types,
        the same number at every site, drawn uniformly without replacement (one task per type at
        the site, done in one visit); ``None``: homogeneous tasks, nothing drawn.
    sensors
        Which robot carries which types (:data:`Sensors`); needs ``types``. A site whose types
        no single robot carries is refused, naming it.
    speeds
        Per-robot speeds (:data:`Speeds`): robot ``k``'s travel time is ``length / speed``.
    objective
        ``"sum"`` (default) or ``"makespan"``.

    Returns
    -------
    dict
        Some of ``site_types``, ``robot_sensors``, ``robot_speeds`` and ``objective``.
    """
    if isinstance(robots, bool) or int(robots) != robots or robots < 1:
        raise InstanceError(f"robots: must be an integer >= 1, got {robots!r}")
    out: dict[str, object] = {}
    if objective is not None:
        out["objective"] = Objective.parse(objective)
    names = parse_types(types)
    if names is None:
        if sensors is not None and not (isinstance(sensors, str) and sensors.strip() == "all"):
            raise InstanceError("sensors: robots carry sensors of task types; give types too")
        if types_per_site != 1:
            raise InstanceError("types_per_site: a number of task types per site needs types")
    else:
        if isinstance(types_per_site, bool) or int(types_per_site) != types_per_site:
            raise InstanceError(f"types_per_site: must be an integer, got {types_per_site!r}")
        if not 1 <= types_per_site <= len(names):
            raise InstanceError(
                f"types_per_site: must be 1..{len(names)} (the number of types), "
                f"got {types_per_site}"
            )
        carried = parse_sensors(sensors, robots, names)
        # a random order of the types per site, its first types_per_site taken
        drawn = np.argsort(rng.random((sites, len(names))), axis=1)[:, : int(types_per_site)]
        site_types = [frozenset()] + [frozenset(names[t] for t in row) for row in drawn]
        if carried is not None:
            problem = uncovered_task(site_types, carried, range(1, sites + 2))
            if problem:
                raise InstanceError(f"sensors: {problem} (types_per_site {types_per_site})")
            out["robot_sensors"] = carried
        out["site_types"] = site_types
    robot_speeds = parse_speeds(speeds, robots)
    if robot_speeds is not None:
        out["robot_speeds"] = robot_speeds
    return out


def _tagged(name: str, seed: int, fields: dict[str, object]) -> str:
    """``name`` with a tag per feature before its ``-s{seed}``: ``paper-typed-speeds-s0``."""
    tags = []
    if "site_types" in fields:
        tags.append("typed")
    if "robot_speeds" in fields:
        tags.append("speeds")
    if fields.get("objective", Objective.SUM) is not Objective.SUM:
        tags.append(str(fields["objective"]))
    tail = f"-s{seed}"
    stem = name.removesuffix(tail)
    return "-".join([stem, *tags]) + tail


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
    *,
    types: Types = None,
    types_per_site: int = 1,
    sensors: Sensors = None,
    speeds: Speeds = None,
    objective: Objective | str | None = None,
) -> Instance:
    """The paper's scenario: :func:`uniform_points` as an EXACT_2D instance with speed 1; the
    keyword-only options are :func:`fleet_fields`'."""
    rng = _rng(seed)
    coords = _uniform_points(sites, rng, size)
    fields = fleet_fields(
        rng,
        sites,
        robots,
        types=types,
        types_per_site=types_per_site,
        sensors=sensors,
        speeds=speeds,
        objective=objective,
    )
    cost = distance_matrix(coords, "EXACT_2D")
    cost.setflags(write=False)  # handed over: the Instance then needs no n x n copy
    return Instance(
        cost=cost,
        coords=coords,
        depot=0,
        n_robots=robots,
        budgets=budget,
        speed=1.0,
        name=_tagged(uniform_name(sites, robots, budget, seed, size), seed, fields),
        edge_weight_type="EXACT_2D",
        **fields,
    )


def write_uniform(
    path: str | os.PathLike[str],
    sites: int = 49,
    robots: int = 4,
    budget: float | None = PAPER_BUDGET,
    seed: int = 0,
    size: float = 100.0,
    comment: str | None = None,
    *,
    types: Types = None,
    types_per_site: int = 1,
    sensors: Sensors = None,
    speeds: Speeds = None,
    objective: Objective | str | None = None,
) -> None:
    """Write the file of :func:`paper_instance` with these arguments, without building it."""
    rng = _rng(seed)
    coords = _uniform_points(sites, rng, size)
    fields = fleet_fields(
        rng,
        sites,
        robots,
        types=types,
        types_per_site=types_per_site,
        sensors=sensors,
        speeds=speeds,
        objective=objective,
    )
    write_points(
        path,
        coords,
        "EXACT_2D",
        robots=robots,
        budget=budget,
        name=_tagged(uniform_name(sites, robots, budget, seed, size), seed, fields),
        comment=comment,
        **fields,
    )


def map_stem(map_path: str | os.PathLike[str]) -> str:
    return os.path.basename(os.fspath(map_path)).removesuffix(".map")


def grid_cells(map_path: str | os.PathLike[str], sites: int, seed: int = 0) -> np.ndarray:
    """The depot (row 0) and ``sites`` sites on distinct random free cells of a MovingAI map's
    largest connected region, as ``(column, row)`` rows, drawn by
    ``numpy.random.default_rng(seed)``."""
    return _grid_cells(map_path, sites, _rng(seed))


def _grid_cells(
    map_path: str | os.PathLike[str], sites: int, rng: np.random.Generator
) -> np.ndarray:
    if sites < 1:
        raise InstanceError(f"sites: must be >= 1, got {sites}")
    return random_cells(read_map(map_path), sites + 1, rng)


def grid_instance(
    map_path: str,
    sites: int = 49,
    robots: int = 4,
    budget: float | None = None,
    seed: int = 0,
    *,
    types: Types = None,
    types_per_site: int = 1,
    sensors: Sensors = None,
    speeds: Speeds = None,
    objective: Objective | str | None = None,
) -> Instance:
    """:func:`grid_cells` as an instance: costs are shortest paths around the obstacles, and
    the paths are kept; the keyword-only options are :func:`fleet_fields`'."""
    free = read_map(map_path)
    rng = _rng(seed)
    cells = _grid_cells(map_path, sites, rng)
    fields = fleet_fields(
        rng,
        sites,
        robots,
        types=types,
        types_per_site=types_per_site,
        sensors=sensors,
        speeds=speeds,
        objective=objective,
    )
    cost, paths = shortest_paths(free, cells)
    cost.setflags(write=False)  # handed over, as above
    return Instance(
        cost=cost,
        coords=cells.astype(float),
        paths=paths,
        n_robots=robots,
        budgets=budget,
        name=_tagged(f"{map_stem(map_path)}-n{sites}-m{robots}-s{seed}", seed, fields),
        edge_weight_type="GRID",
        **fields,
    )


def write_grid(
    path: str | os.PathLike[str],
    map_path: str | os.PathLike[str],
    sites: int = 49,
    robots: int = 4,
    budget: float | None = None,
    seed: int = 0,
    comment: str | None = None,
    *,
    types: Types = None,
    types_per_site: int = 1,
    sensors: Sensors = None,
    speeds: Speeds = None,
    objective: Objective | str | None = None,
) -> None:
    """Write the file of :func:`grid_instance` with these arguments without finding any path
    (the reader does that when the file is solved); the map is named relative to ``path``.

    Every cell is in the map's largest connected region, so every site can be reached."""
    rng = _rng(seed)
    cells = _grid_cells(map_path, sites, rng)
    fields = fleet_fields(
        rng,
        sites,
        robots,
        types=types,
        types_per_site=types_per_site,
        sensors=sensors,
        speeds=speeds,
        objective=objective,
    )
    grid_map = os.path.relpath(map_path, start=os.path.dirname(os.path.abspath(path)))
    write_points(
        path,
        cells.astype(float),
        "GRID",
        robots=robots,
        budget=budget,
        name=_tagged(f"{map_stem(map_path)}-n{sites}-m{robots}-s{seed}", seed, fields),
        comment=comment,
        grid_map=grid_map,
        **fields,
    )
