"""TSPLIB ``.tsp`` and CVRPLIB ``.vrp`` instance files: read and write.

The distances are :mod:`.distances`' (TSPLIB95's, exactly), plus ``GRID`` (ours): the shortest
8-connected path on the MovingAI map named by ``GRID_MAP`` (a path relative to the instance
file), between the cells given as ``column row`` in ``NODE_COORD_SECTION``; the paths are kept
(see :mod:`mrta_opt.grid`).

CVRPLIB's ``VEHICLES``, ``DISTANCE`` and ``SERVICE_TIME`` become the fleet size, the budget of
every robot and the service time of every site. ``CAPACITY`` and ``DEMAND_SECTION`` are read and
ignored where they cannot limit a route (see :func:`read`), so a ``.vrp`` file is read as a
budgeted mTSP.

mrta-opt's extension of the format (``OBJECTIVE``, robot speeds or cost matrices, task types and
robot sensors) is read and written by :mod:`.extension`; a file without it reads as before.

vrplib splits a file into specification lines and sections (:func:`.text.structure`); the rows
of each section are parsed here, keeping the node ids as they appear in the file.

``distance_matrix``, ``explicit_matrix``, ``read_tour`` and ``read_text`` are importable from
here as before the split into :mod:`.distances`, :mod:`.tours` and :mod:`.text`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import InstanceError, ResourceError
from ..instance import Budget, Instance, check_matrix_memory
from ..objective import Objective
from ..points import PointInstance
from . import extension
from .distances import COORD_TYPES, EXPLICIT_FORMATS, distance_matrix, explicit_matrix
from .text import (
    PathLike,
    is_number,
    number,
    parse_float,
    parse_int,
    read_lines,
    read_text,
    spec_value,
    structure,
    write_lines,
)
from .tours import read_tour

__all__ = [
    "COORD_TYPES",
    "EXPLICIT_FORMATS",
    "distance_matrix",
    "explicit_matrix",
    "read",
    "read_text",
    "read_tour",
    "write",
    "write_points",
]

KEYWORDS = frozenset(
    {
        "NAME",
        "TYPE",
        "COMMENT",
        "DIMENSION",
        "CAPACITY",
        "EDGE_WEIGHT_TYPE",
        "EDGE_WEIGHT_FORMAT",
        "EDGE_DATA_FORMAT",
        "NODE_COORD_TYPE",
        "DISPLAY_DATA_TYPE",
        "DISTANCE",
        "SERVICE_TIME",
        "VEHICLES",
        "GRID_MAP",
        *extension.KEYWORDS,
    }
)
SECTIONS = frozenset(
    {
        "NODE_COORD_SECTION",
        "DEPOT_SECTION",
        "DEMAND_SECTION",
        "EDGE_WEIGHT_SECTION",
        "DISPLAY_DATA_SECTION",
        *extension.SECTIONS,
    }
)
log = logging.getLogger(__name__)


# -- reading ------------------------------------------------------------------------------------
def _node_rows(
    path: PathLike, section: str, rows: list[list[str]], n: int
) -> tuple[tuple[int, ...], np.ndarray]:
    """Node ids and ``(n, 2)`` coordinates of a NODE_COORD or DISPLAY_DATA section."""
    if len(rows) != n:
        raise InstanceError(f"{path}: DIMENSION: {n} declared but {section} has {len(rows)} nodes")
    ids: list[int] = []
    coords = np.empty((n, 2))
    seen: set[int] = set()
    for k, row in enumerate(rows):
        try:
            node = int(row[0])
        except ValueError:
            raise InstanceError(
                f"{path}: {section}: node id {row[0]!r} is not an integer"
            ) from None
        if node in seen:
            raise InstanceError(f"{path}: {section}: node id {node} appears twice")
        seen.add(node)
        if len(row) != 3:
            raise InstanceError(
                f"{path}: {section}: node {node}: expected 'id x y', got {len(row) - 1} "
                "coordinates (only 2-D coordinates are supported)"
            )
        for axis, token in enumerate(row[1:]):
            try:
                value = float(token)
            except ValueError:
                value = math.nan
            if not math.isfinite(value):
                raise InstanceError(
                    f"{path}: {section}: node {node}: coordinate {token!r} is not a finite number"
                )
            coords[k, axis] = value
        ids.append(node)
    return tuple(ids), coords


def _edge_weights(
    path: PathLike, specs: dict[str, str], rows: list[list[str]] | None, n: int
) -> np.ndarray:
    fmt = specs.get("EDGE_WEIGHT_FORMAT")
    if fmt is None:
        raise InstanceError(
            f"{path}: EDGE_WEIGHT_FORMAT: required when EDGE_WEIGHT_TYPE is EXPLICIT"
        )
    if fmt not in EXPLICIT_FORMATS:
        known = ", ".join(EXPLICIT_FORMATS)
        raise InstanceError(f"{path}: EDGE_WEIGHT_FORMAT: unknown format {fmt!r} (known: {known})")
    if rows is None:
        raise InstanceError(
            f"{path}: EDGE_WEIGHT_SECTION: required when EDGE_WEIGHT_TYPE is EXPLICIT"
        )
    tokens = [t for row in rows for t in row]
    try:
        values = np.array(tokens, dtype=np.float64)
    except ValueError:
        bad = next(t for t in tokens if not is_number(t))
        raise InstanceError(f"{path}: EDGE_WEIGHT_SECTION: {bad!r} is not a number") from None
    try:
        return explicit_matrix(values, n, fmt)
    except InstanceError as exc:
        raise InstanceError(f"{path}: {exc}") from None


def _depot_id(path: PathLike, rows: list[list[str]]) -> int:
    tokens = [t for row in rows for t in row]
    depots: list[int] = []
    for k, token in enumerate(tokens):
        value = parse_int(path, "DEPOT_SECTION", token)
        if value == -1:
            if k != len(tokens) - 1:
                raise InstanceError(f"{path}: DEPOT_SECTION: data after the closing -1")
            break
        depots.append(value)
    if not depots:
        raise InstanceError(f"{path}: DEPOT_SECTION: no depot listed")
    if len(depots) > 1:
        raise InstanceError(
            f"{path}: DEPOT_SECTION: only one depot supported, got {len(depots)} "
            f"({', '.join(map(str, depots))})"
        )
    return depots[0]


def _demands(path: PathLike, rows: list[list[str]], ids: tuple[int, ...]) -> np.ndarray:
    """The ``DEMAND_SECTION``'s demand of every node, in the order of ``ids``."""
    if len(rows) != len(ids):
        raise InstanceError(
            f"{path}: DIMENSION: {len(ids)} declared but DEMAND_SECTION has {len(rows)} nodes"
        )
    where = {nid: k for k, nid in enumerate(ids)}
    demand = np.full(len(ids), np.nan)
    for row in rows:
        if len(row) != 2:
            raise InstanceError(f"{path}: DEMAND_SECTION: expected 'id demand', got {row}")
        node = parse_int(path, "DEMAND_SECTION", row[0])
        if node not in where:
            raise InstanceError(f"{path}: DEMAND_SECTION: node {node} is not a node id")
        if not np.isnan(demand[where[node]]):
            raise InstanceError(f"{path}: DEMAND_SECTION: node {node} appears twice")
        value = parse_float(path, "DEMAND_SECTION", row[1])
        if not (math.isfinite(value) and value >= 0):
            raise InstanceError(
                f"{path}: DEMAND_SECTION: node {node}: demand {row[1]!r} must be >= 0"
            )
        demand[where[node]] = value
    return demand


def _check_capacity(
    path: PathLike,
    specs: dict[str, str],
    sections: dict[str, list[list[str]]],
    ids: tuple[int, ...],
    depot: int,
    ignore_capacity: bool,
) -> None:
    """Refuse a file whose ``CAPACITY`` and ``DEMAND_SECTION`` limit what a route can serve,
    unless told to ignore them (then say so once, as a warning on this module's logger)."""
    capacity = None
    if "CAPACITY" in specs:
        capacity = parse_float(path, "CAPACITY", specs["CAPACITY"])
        if not (capacity >= 0):  # NaN too
            raise InstanceError(f"{path}: CAPACITY: must be >= 0, got {specs['CAPACITY']!r}")
    demand = None
    if "DEMAND_SECTION" in sections:
        demand = _demands(path, sections["DEMAND_SECTION"], ids)
    if capacity is None or demand is None:
        return  # no limit stated, or nothing to carry: nothing to ignore
    total = float(np.delete(demand, depot).sum())  # CVRPLIB's depot demand is 0 (and unused)
    if total <= capacity:
        return  # one robot could carry every site's demand: the capacity never binds
    if not ignore_capacity:
        raise InstanceError(
            f"{path}: CAPACITY: {number(capacity)}, with site demands totalling "
            f"{number(total)}, limits what a route can serve (a capacitated VRP); capacities "
            "are not part of this problem: pass ignore_capacity=True (--ignore-capacity) to "
            "solve it without them"
        )
    log.warning(
        "%s: CAPACITY %s and DEMAND_SECTION (demands totalling %s) ignored: only budgets limit "
        "routes",
        path,
        number(capacity),
        number(total),
    )


def _costs(
    path: PathLike,
    specs: dict[str, str],
    sections: dict[str, list[list[str]]],
    n: int,
    weight_type: str,
    coords: np.ndarray | None,
) -> tuple[np.ndarray, Mapping[tuple[int, int], np.ndarray] | None]:
    """The cost matrix (and a grid map's paths), after checking that it fits in memory."""
    paths = None
    where = f"{path}: DIMENSION"
    if weight_type == "EXPLICIT":
        # the section's numbers are held once more while the matrix is filled
        check_matrix_memory(n, where, per_node=8.0 * n)
        cost = _edge_weights(path, specs, sections.get("EDGE_WEIGHT_SECTION"), n)
    elif weight_type == "GRID":
        if coords is None or "NODE_COORD_SECTION" not in sections:
            raise InstanceError(f"{path}: NODE_COORD_SECTION: missing (GRID needs the node cells)")
        from ..grid import read_map, shortest_paths

        free = read_map(Path(path).parent / str(specs["GRID_MAP"]))
        # one Dijkstra per node over the map: distances (8 bytes) and predecessors (4) per cell
        check_matrix_memory(n, where, per_node=12.0 * free.size)
        try:
            cost, paths = shortest_paths(free, coords)
        except InstanceError as exc:
            raise InstanceError(f"{path}: NODE_COORD_SECTION: {exc}") from None
    else:
        if "EDGE_WEIGHT_SECTION" in sections:
            raise InstanceError(
                f"{path}: EDGE_WEIGHT_SECTION: given, but EDGE_WEIGHT_TYPE is {weight_type}"
            )
        if "NODE_COORD_SECTION" not in sections:
            raise InstanceError(
                f"{path}: NODE_COORD_SECTION: missing (EDGE_WEIGHT_TYPE {weight_type} "
                "needs coordinates)"
            )
        check_matrix_memory(n, where)
        cost = distance_matrix(coords, weight_type)
    return cost, paths


_INSTANCE_FIELDS = {
    "robots": "VEHICLES",
    "budget": "DISTANCE",
    "service_time": "SERVICE_TIME",
    **extension.FIELD_SECTIONS,
}


def read(
    path: PathLike,
    robots: int | None = None,
    budget: Budget = None,
    allow_idle: bool | None = None,
    ignore_capacity: bool = False,
    objective: Objective | str | None = None,
    matrix: bool = True,
) -> Instance | PointInstance:
    """Read a TSPLIB ``.tsp`` or CVRPLIB ``.vrp`` file, with mrta-opt's extension.

    Parameters
    ----------
    path
        The file.
    robots, budget, allow_idle
        Override the file's ``VEHICLES`` and ``DISTANCE`` (and the default ``allow_idle=False``)
        when not ``None``. Without either source there is one robot and no budget. A file that
        describes its robots one by one (speeds, cost matrices, sensors) fixes the fleet: a
        ``robots`` other than its ``VEHICLES`` is refused.
    ignore_capacity
        Read a capacitated file (see below) as if it had no ``CAPACITY`` and ``DEMAND_SECTION``,
        with one warning on the ``mrta_opt.io`` logger that they were ignored.
    objective
        Overrides the file's ``OBJECTIVE`` (default ``sum``) when not ``None``.
    matrix
        ``False`` reads a coordinate file into a :class:`~mrta_opt.points.PointInstance`, which
        computes costs from the coordinates and holds no ``n x n`` matrix (for instances too
        large for one; only solvers with the ``no-matrix`` capability solve it). Such a file
        has identical robots and no ``SERVICE_TIME``: ``EXPLICIT`` and ``GRID`` costs, service
        times and the extension's sections are refused in one line.

    Returns
    -------
    Instance
        Rows in file order, ``node_ids`` as in the file. The depot is the one node of
        ``DEPOT_SECTION``, else the first node listed (node 1 in TSPLIB). ``SERVICE_TIME`` applies
        to every site. ``coords`` come from ``NODE_COORD_SECTION``, else
        ``DISPLAY_DATA_SECTION``, else ``None``. The extension (:mod:`.extension`) gives the
        ``objective``, ``robot_speeds`` or ``robot_costs``, ``site_types`` and
        ``robot_sensors``.

        Tasks carry no load here, so a route is limited by its budget alone. A file whose
        ``CAPACITY`` and ``DEMAND_SECTION`` would limit it too (the site demands add up to more
        than the capacity, e.g. CVRPLIB's CMT files) is a different problem and is refused
        unless ``ignore_capacity``. Where they cannot limit any route the file is read as it
        stands, without a word: ``CAPACITY`` without ``DEMAND_SECTION`` or the reverse (no limit
        stated, or nothing to carry), all-zero demands, or demands that fit in one vehicle
        (e.g. the unit demands of a file written for CVRP tools). The section is checked all
        the same: one non-negative demand per node.

    Raises
    ------
    InstanceError
        One line ``"{path}: {FIELD}: {what is wrong}"`` for any malformed or unsupported content.
    ResourceError
        If the cost matrix (``n*n*8`` bytes) would not fit in the memory available; the line
        names the file, the size and what would fit, and nothing is allocated.
    """
    chosen = None if objective is None else Objective.parse(objective)  # bad input, before work
    specs, sections = structure(path, read_lines(path))
    for key in specs:
        if key not in KEYWORDS:
            raise InstanceError(f"{path}: {key}: unknown keyword")
    for name in sections:
        if name not in SECTIONS:
            raise InstanceError(f"{path}: {name}: unknown section")

    if "DIMENSION" not in specs:
        raise InstanceError(f"{path}: DIMENSION: missing")
    n = parse_int(path, "DIMENSION", specs["DIMENSION"])
    if n < 2:
        raise InstanceError(f"{path}: DIMENSION: need at least 2 nodes, got {n}")

    weight_type = specs.get("EDGE_WEIGHT_TYPE")
    if weight_type is None:
        raise InstanceError(f"{path}: EDGE_WEIGHT_TYPE: missing")
    if weight_type not in ("EXPLICIT", "GRID") and weight_type not in COORD_TYPES:
        known = ", ".join(["EXPLICIT", "GRID", *COORD_TYPES])
        raise InstanceError(
            f"{path}: EDGE_WEIGHT_TYPE: unknown type {weight_type!r} (known: {known})"
        )
    fmt = specs.get("EDGE_WEIGHT_FORMAT")
    if fmt is not None and fmt != "FUNCTION" and fmt not in EXPLICIT_FORMATS:
        known = ", ".join(["FUNCTION", *EXPLICIT_FORMATS])
        raise InstanceError(f"{path}: EDGE_WEIGHT_FORMAT: unknown format {fmt!r} (known: {known})")
    if specs.get("NODE_COORD_TYPE", "TWOD_COORDS") not in ("TWOD_COORDS", "NO_COORDS"):
        coord_type = specs["NODE_COORD_TYPE"]
        raise InstanceError(
            f"{path}: NODE_COORD_TYPE: {coord_type!r} not supported (only TWOD_COORDS)"
        )

    node_ids: tuple[int, ...] = ()
    coords = None
    if "NODE_COORD_SECTION" in sections:
        node_ids, coords = _node_rows(path, "NODE_COORD_SECTION", sections["NODE_COORD_SECTION"], n)
    if "DISPLAY_DATA_SECTION" in sections:
        display_ids, display = _node_rows(
            path, "DISPLAY_DATA_SECTION", sections["DISPLAY_DATA_SECTION"], n
        )
        if coords is None:
            node_ids, coords = display_ids, display

    depot = 0
    if "DEPOT_SECTION" in sections:
        depot_id = _depot_id(path, sections["DEPOT_SECTION"])
        ids = node_ids or tuple(range(1, n + 1))
        if depot_id not in ids:
            raise InstanceError(f"{path}: DEPOT_SECTION: depot {depot_id} is not a node id")
        depot = ids.index(depot_id)
    _check_capacity(
        path, specs, sections, node_ids or tuple(range(1, n + 1)), depot, ignore_capacity
    )

    if ("GRID_MAP" in specs) != (weight_type == "GRID"):
        raise InstanceError(f"{path}: GRID_MAP: needed with EDGE_WEIGHT_TYPE GRID, and only then")
    if not matrix:
        nodes = (node_ids, coords, depot)
        return _points(
            path, specs, sections, weight_type, nodes, robots, budget, allow_idle, chosen
        )
    try:
        cost, paths = _costs(path, specs, sections, n, weight_type, coords)
    except MemoryError:  # where the system gave no figure to check against beforehand
        raise ResourceError(
            f"{path}: DIMENSION: out of memory building the {n} x {n} cost matrix "
            f"({8 * n * n / 1e9:.1f} GB, n*n*8 bytes)"
        ) from None
    cost.setflags(write=False)  # handed over to the Instance, which then needs no copy

    file_robots = None
    if "VEHICLES" in specs:
        file_robots = parse_int(path, "VEHICLES", specs["VEHICLES"])
    file_budget = None
    if "DISTANCE" in specs:
        file_budget = parse_float(path, "DISTANCE", specs["DISTANCE"])
    service = None
    if "SERVICE_TIME" in specs:
        service = np.full(n, parse_float(path, "SERVICE_TIME", specs["SERVICE_TIME"]))

    file_objective = extension.read_objective(path, specs)
    ids = node_ids or tuple(range(1, n + 1))
    extended = extension.read_sections(path, sections, ids, depot, file_robots, robots)

    from_file = {
        "robots": robots is None and file_robots is not None,
        "budget": budget is None and file_budget is not None,
        "service_time": service is not None,
        **{field: True for field in extended},
    }
    name = specs.get("NAME") or Path(path).stem
    try:
        return Instance(
            cost=cost,
            node_ids=node_ids,
            depot=depot,
            n_robots=robots if robots is not None else (1 if file_robots is None else file_robots),
            budgets=budget if budget is not None else file_budget,
            coords=coords,
            paths=paths,
            service_times=service,
            allow_idle=bool(allow_idle) if allow_idle is not None else False,
            name=name,
            edge_weight_type=weight_type,
            source=str(path),
            objective=chosen or file_objective or Objective.SUM,
            **extended,
        )
    except InstanceError as exc:
        field, _, what = str(exc).partition(": ")
        if from_file.get(field):
            raise InstanceError(f"{path}: {_INSTANCE_FIELDS[field]}: {what}") from None
        if field in _INSTANCE_FIELDS:
            raise  # the offending value is an argument, not file content
        if field.startswith(("task (", "site ")):  # a task no robot can do: the sensors' fault
            raise InstanceError(f"{path}: {extension.SENSORS}: {exc}") from None
        raise InstanceError(f"{path}: {exc}") from None


def _points(
    path, specs, sections, weight_type, nodes, robots, budget, allow_idle, objective
) -> PointInstance:
    """:func:`read` with ``matrix=False``: the file as a :class:`PointInstance`."""
    if weight_type not in COORD_TYPES:
        raise InstanceError(
            f"{path}: EDGE_WEIGHT_TYPE: {weight_type} costs cannot be computed from coordinates "
            "(without a matrix only coordinate types are read)"
        )
    if "NODE_COORD_SECTION" not in sections:
        raise InstanceError(
            f"{path}: NODE_COORD_SECTION: missing (EDGE_WEIGHT_TYPE {weight_type} needs "
            "coordinates)"
        )
    if "SERVICE_TIME" in specs:
        raise InstanceError(f"{path}: SERVICE_TIME: not supported without a cost matrix")
    for name in extension.SECTIONS:
        if name in sections:
            raise InstanceError(f"{path}: {name}: not supported without a cost matrix")
    file_robots = parse_int(path, "VEHICLES", specs["VEHICLES"]) if "VEHICLES" in specs else None
    file_budget = parse_float(path, "DISTANCE", specs["DISTANCE"]) if "DISTANCE" in specs else None
    file_objective = extension.read_objective(path, specs)
    node_ids, coords, depot = nodes
    try:
        return PointInstance(
            coords=coords,
            edge_weight_type=weight_type,
            node_ids=node_ids,
            depot=depot,
            n_robots=robots if robots is not None else (file_robots or 1),
            budgets=budget if budget is not None else file_budget,
            allow_idle=bool(allow_idle),
            objective=objective or file_objective or Objective.SUM,
            name=specs.get("NAME") or Path(path).stem,
            source=str(path),
        )
    except InstanceError as exc:
        field, _, what = str(exc).partition(": ")
        if field == "robots" and robots is None and file_robots is not None:
            raise InstanceError(f"{path}: VEHICLES: {what}") from None
        if field == "budget" and budget is None and file_budget is not None:
            raise InstanceError(f"{path}: DISTANCE: {what}") from None
        if field in ("robots", "budget"):
            raise  # the offending value is an argument, not file content
        raise InstanceError(f"{path}: {exc}") from None


# -- writing ------------------------------------------------------------------------------------
def _header(
    name: str,
    comment: str | None,
    n: int,
    weights: list[str],
    robots: int,
    budget,
    service,
    objective: Objective | str | None,
) -> list[str]:
    lines = [f"NAME : {spec_value('name', name) or 'instance'}"]
    if comment is not None:
        lines.append(f"COMMENT : {spec_value('comment', comment)}")
    lines += ["TYPE : CVRP", f"DIMENSION : {n}", *weights, f"VEHICLES : {robots}"]
    if budget is not None and math.isfinite(budget):
        lines.append(f"DISTANCE : {number(budget)}")
    if service:
        lines.append(f"SERVICE_TIME : {number(service)}")
    return lines + extension.spec_lines(objective)


def _coord_lines(node_ids, coords: np.ndarray) -> list[str]:
    return [
        f"{nid} {float(x)!r} {float(y)!r}" for nid, (x, y) in zip(node_ids, coords, strict=True)
    ]


def write_points(
    path: PathLike,
    coords: np.ndarray,
    edge_weight_type: str,
    *,
    robots: int = 1,
    budget: float | None = None,
    service_time: float = 0.0,
    depot: int = 0,
    node_ids: tuple[int, ...] | None = None,
    name: str = "instance",
    comment: str | None = None,
    grid_map: str | None = None,
    objective: Objective | str | None = None,
    robot_speeds: Sequence[float] | np.ndarray | None = None,
    site_types: Sequence[Iterable[str]] | None = None,
    robot_sensors: Sequence[Iterable[str]] | None = None,
) -> None:
    """Write a coordinate instance straight from its points, without building any distances.

    The file is what :func:`write` writes for an :class:`Instance` with these fields, so a
    generator can write 50,000 points in a second where the instance would need an
    ``n x n`` matrix. ``edge_weight_type`` is one of :data:`COORD_TYPES`, or ``GRID`` with
    ``grid_map`` (the map's path relative to ``path``; ``coords`` are then ``(column, row)``
    cells). ``budget`` ``None`` or ``inf`` writes no ``DISTANCE`` (unlimited); ``depot`` is a
    row index of ``coords``; ``node_ids`` default to ``1..n``. ``objective``, ``robot_speeds``
    (one per robot), ``site_types`` (one set of type names per row, the depot's empty) and
    ``robot_sensors`` (one set per robot) are the :class:`Instance` arguments of those names,
    written as mrta-opt's extension (:mod:`.extension`); ``None`` writes nothing of them.

    Raises
    ------
    InstanceError
        For a field out of range, naming it, before anything is written.
    """
    _write_points(
        path,
        coords,
        edge_weight_type,
        robots=robots,
        budget=budget,
        service_time=service_time,
        depot=depot,
        node_ids=node_ids,
        name=name,
        comment=comment,
        grid_map=grid_map,
        objective=objective,
        sections={
            "robot_speeds": robot_speeds,
            "site_types": site_types,
            "robot_sensors": robot_sensors,
        },
    )


def _write_points(
    path: PathLike,
    coords: np.ndarray,
    edge_weight_type: str,
    *,
    robots: int,
    budget: float | None,
    service_time: float,
    depot: int,
    node_ids: tuple[int, ...] | None,
    name: str,
    comment: str | None,
    grid_map: str | None,
    objective: Objective | str | None,
    sections: dict,
) -> None:
    coords = np.asarray(coords, dtype=float)
    if coords.ndim != 2 or coords.shape[1] != 2 or coords.shape[0] < 2:
        raise InstanceError(f"coords: need (n, 2) coordinates of n >= 2 nodes, got {coords.shape}")
    if not np.isfinite(coords).all():
        raise InstanceError("coords: need finite coordinates")
    n = coords.shape[0]
    if edge_weight_type == "GRID":
        if grid_map is None:
            raise InstanceError("GRID_MAP: a grid instance is written with the map it is on")
        if not np.array_equal(coords, np.round(coords)):
            raise InstanceError("coords: grid nodes need integer (column, row) cells")
        weights = ["EDGE_WEIGHT_TYPE : GRID", f"GRID_MAP : {spec_value('grid_map', grid_map)}"]
    elif edge_weight_type in COORD_TYPES:
        weights = [f"EDGE_WEIGHT_TYPE : {edge_weight_type}"]
    else:
        known = ", ".join([*COORD_TYPES, "GRID"])
        raise InstanceError(
            f"EDGE_WEIGHT_TYPE: {edge_weight_type!r} is not a coordinate type (known: {known})"
        )
    if isinstance(robots, bool) or int(robots) != robots or robots < 1:
        raise InstanceError(f"robots: must be an integer >= 1, got {robots!r}")
    if budget is not None and not float(budget) >= 0:
        raise InstanceError(f"budget: must be >= 0, got {budget!r}")
    if not (math.isfinite(service_time) and service_time >= 0):
        raise InstanceError(f"service_time: must be >= 0, got {service_time!r}")
    if not 0 <= depot < n:
        raise InstanceError(f"depot: index {depot} is outside 0..{n - 1}")
    ids = tuple(range(1, n + 1)) if node_ids is None else tuple(int(v) for v in node_ids)
    if len(ids) != n or len(set(ids)) != n:
        raise InstanceError(f"node_ids: need {n} distinct ids")
    extra = extension.section_lines(ids, depot, int(robots), **sections)
    lines = _header(
        name,
        comment,
        n,
        weights,
        int(robots),
        None if budget is None else float(budget),
        service_time,
        objective,
    )
    lines.append("NODE_COORD_SECTION")
    lines += _coord_lines(ids, coords)
    lines += ["DEPOT_SECTION", str(ids[depot]), "-1", *extra, "EOF"]
    write_lines(path, lines)


def write(
    instance: Instance, path: PathLike, comment: str | None = None, grid_map: str | None = None
) -> None:
    """Write ``instance`` as a CVRPLIB-style file that :func:`read` reads back unchanged.

    Coordinates are written with ``repr()`` so floats round-trip exactly. The weights are the
    instance's coordinate ``edge_weight_type`` when that reproduces :attr:`Instance.cost`
    exactly (as :func:`write_points` writes them), else ``EXPLICIT`` / ``FULL_MATRIX``
    (coordinates then go to ``DISPLAY_DATA_SECTION``). The objective (unless ``sum``), robot
    speeds or robot cost matrices, site types and robot sensors (unless every robot carries
    every type) follow as mrta-opt's extension (:mod:`.extension`). ``allow_idle``, ``speed``
    and ``paths`` are not file data and are not written. A ``GRID`` instance needs
    ``grid_map``, the map's path relative to ``path``.

    Raises
    ------
    InstanceError
        If the instance has per-robot budgets that differ or per-site service times that differ
        (the format has one ``DISTANCE`` and one ``SERVICE_TIME``); without coordinates, node
        ids other than ``1..n`` (which an EXPLICIT file cannot carry); a site without a type
        among typed sites, or a type name a file cannot hold; robots with start positions.
    """
    inst = instance
    n = inst.n_nodes
    budgets = np.asarray(inst.budgets)
    if inst.robot_starts is not None:
        raise InstanceError(
            "robot_starts: robots that start away from the depot (a replanned problem) have "
            "no place in the file format"
        )
    if np.unique(budgets).size != 1:
        raise InstanceError(
            f"budget: per-robot budgets {budgets.tolist()} differ; the file format has one DISTANCE"
        )
    site_service = inst.service_times[inst.sites]
    if np.unique(site_service).size > 1:
        raise InstanceError("service_time: sites differ; the file format has one SERVICE_TIME")
    if inst.coords is None and inst.node_ids != tuple(range(1, n + 1)):
        raise InstanceError(
            "node_ids: an EXPLICIT file without coordinates numbers its nodes 1..n; "
            "this instance has other ids"
        )
    budget = float(budgets[0])
    service = float(site_service[0]) if site_service.size else 0.0
    fields = extension.instance_fields(inst)
    objective = fields.pop("objective")

    coordinate_type = inst.coords is not None and (
        inst.edge_weight_type == "GRID"
        or (
            inst.edge_weight_type in COORD_TYPES
            and np.array_equal(distance_matrix(inst.coords, inst.edge_weight_type), inst.cost)
        )
    )
    if coordinate_type:
        _write_points(
            path,
            inst.coords,
            inst.edge_weight_type,
            robots=inst.n_robots,
            budget=budget,
            service_time=service,
            depot=inst.depot,
            node_ids=inst.node_ids,
            name=inst.name,
            comment=comment,
            grid_map=grid_map,
            objective=objective,
            sections=fields,
        )
        return
    extra = extension.section_lines(inst.node_ids, inst.depot, inst.n_robots, **fields)
    weights = ["EDGE_WEIGHT_TYPE : EXPLICIT", "EDGE_WEIGHT_FORMAT : FULL_MATRIX"]
    if inst.coords is not None:
        weights.append("DISPLAY_DATA_TYPE : TWOD_DISPLAY")
    lines = _header(inst.name, comment, n, weights, inst.n_robots, budget, service, objective)
    lines.append("EDGE_WEIGHT_SECTION")
    lines += [" ".join(number(v) for v in row) for row in inst.cost]
    if inst.coords is not None:
        lines.append("DISPLAY_DATA_SECTION")
        lines += _coord_lines(inst.node_ids, inst.coords)
    lines += ["DEPOT_SECTION", str(inst.node_ids[inst.depot]), "-1", *extra, "EOF"]
    write_lines(path, lines)
