"""TSPLIB / CVRPLIB files: read instances and tours, write instances.

Distances follow TSPLIB95 exactly (see ``shared/reference/TSPLIB-NOTES.md``):

* ``EUC_2D`` is ``nint(sqrt(dx² + dy²))`` with ``nint(x) = floor(x + 0.5)`` (round half *up*;
  numpy's round-half-to-even gives 2 where TSPLIB gives 3 for 2.5);
* ``CEIL_2D``, ``FLOOR_2D``, ``ATT``, ``MAN_2D``, ``MAX_2D`` as in TSPLIB95;
* ``GEO`` truncates the degrees (the document's ``nint`` there is a known erratum) and uses
  ``PI = 3.141592`` and ``RRR = 6378.388``;
* ``EXACT_2D`` (an LKH-3 extension) is the unrounded float ``sqrt(dx² + dy²)``;
* ``GRID`` (ours) is the shortest 8-connected path on the MovingAI map named by ``GRID_MAP``
  (a path relative to the instance file), between the cells given as ``column row`` in
  ``NODE_COORD_SECTION``; the paths are kept (see :mod:`mrta_opt.grid`).

CVRPLIB's ``VEHICLES``, ``DISTANCE`` and ``SERVICE_TIME`` become the fleet size, the budget of
every robot and the service time of every site. ``CAPACITY`` and ``DEMAND_SECTION`` are read and
ignored: tasks are homogeneous here, so a ``.vrp`` file is read as a budgeted min-sum mTSP.

vrplib splits a file into specification lines and sections; the rows of each section are parsed
here, keeping the node ids as they appear in the file.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from vrplib.parse.parse_utils import text2lines
from vrplib.parse.parse_vrplib import group_specifications_and_sections, parse_specification

from ..errors import InputError, InstanceError, ResourceError
from ..instance import Budget, Instance, check_matrix_memory

__all__ = [
    "COORD_TYPES",
    "EXPLICIT_FORMATS",
    "distance_matrix",
    "explicit_matrix",
    "read",
    "read_tour",
    "write",
    "write_points",
]

PathLike = str | os.PathLike[str]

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
    }
)
SECTIONS = frozenset(
    {
        "NODE_COORD_SECTION",
        "DEPOT_SECTION",
        "DEMAND_SECTION",
        "EDGE_WEIGHT_SECTION",
        "DISPLAY_DATA_SECTION",
    }
)
log = logging.getLogger(__name__)

TOUR_KEYWORDS = frozenset({"NAME", "TYPE", "COMMENT", "DIMENSION"})

_PI = 3.141592  # TSPLIB95's value, not math.pi: the published GEO optima depend on it
_RRR = 6378.388


# -- distances ----------------------------------------------------------------------------------
def _nint(x: np.ndarray) -> np.ndarray:
    # TSPLIB's (int)(x + 0.5) for x >= 0; np.round would round half to even.
    return np.floor(x + 0.5)


def _deltas(a: np.ndarray, b: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    b = a if b is None else b
    return a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1]


def _euclid(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    dx, dy = _deltas(a, b)
    dx *= dx
    dy *= dy
    dx += dy
    del dy
    return np.sqrt(dx, out=dx)


def _att(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    dx, dy = _deltas(a, b)
    r = np.sqrt((dx * dx + dy * dy) / 10.0)
    t = _nint(r)
    return np.where(t < r, t + 1.0, t)


def _geo_radians(x: np.ndarray) -> np.ndarray:
    deg = np.trunc(x)  # (int) x in C: truncation toward zero
    minutes = x - deg
    return _PI * (deg + 5.0 * minutes / 3.0) / 180.0


def _geo(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    b = a if b is None else b
    lat_a, lon_a = _geo_radians(a[:, 0]), _geo_radians(a[:, 1])
    lat_b, lon_b = _geo_radians(b[:, 0]), _geo_radians(b[:, 1])
    q1 = np.cos(lon_a[:, None] - lon_b[None, :])
    q2 = np.cos(lat_a[:, None] - lat_b[None, :])
    q3 = np.cos(lat_a[:, None] + lat_b[None, :])
    # Clipping only guards acos against rounding just outside [-1, 1] (C would give NaN).
    arc = np.arccos(np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0))
    return np.trunc(_RRR * arc + 1.0)


def _manhattan(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    dx, dy = _deltas(a, b)
    return _nint(np.abs(dx) + np.abs(dy))


def _maximum(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    dx, dy = _deltas(a, b)
    return np.maximum(_nint(np.abs(dx)), _nint(np.abs(dy)))


COORD_TYPES: dict[str, Callable[..., np.ndarray]] = {
    "EUC_2D": lambda a, b=None: _nint(_euclid(a, b)),
    "CEIL_2D": lambda a, b=None: np.ceil(_euclid(a, b)),
    "FLOOR_2D": lambda a, b=None: np.floor(_euclid(a, b)),
    "EXACT_2D": _euclid,
    "ATT": _att,
    "GEO": _geo,
    "MAN_2D": _manhattan,
    "MAX_2D": _maximum,
}
"""Coordinate-based ``EDGE_WEIGHT_TYPE`` values and their distance functions: ``f(a)`` gives
the ``(len(a), len(a))`` matrix of the points ``a``, ``f(a, b)`` the ``(len(a), len(b))`` one."""

_BLOCK = 1 << 21  # entries per block of rows: a few n x n temporaries would not fit at 50,000


def distance_matrix(coords: np.ndarray, edge_weight_type: str) -> np.ndarray:
    """The ``(n, n)`` TSPLIB distance matrix of 2-D coordinates.

    Built a block of rows at a time into the one result array, so it needs ``n*n*8`` bytes and
    little more; a matrix larger than the memory available raises
    :class:`~mrta_opt.errors.ResourceError` before anything is allocated.

    Parameters
    ----------
    coords
        ``(n, 2)`` coordinates, in file order (for ``GEO``: latitude, longitude as DDD.MM).
    edge_weight_type
        One of :data:`COORD_TYPES`.

    Returns
    -------
    numpy.ndarray
        float64 matrix with a zero diagonal.
    """
    try:
        func = COORD_TYPES[edge_weight_type]
    except KeyError:
        known = ", ".join(COORD_TYPES)
        raise InstanceError(
            f"EDGE_WEIGHT_TYPE: unknown coordinate type {edge_weight_type!r} (known: {known})"
        ) from None
    coords = np.asarray(coords, dtype=np.float64)
    if coords.ndim != 2 or coords.shape[1] != 2:
        raise InstanceError(f"coords: need (n, 2) coordinates, got shape {coords.shape}")
    n = coords.shape[0]
    check_matrix_memory(n, "coords")
    try:
        dist = np.empty((n, n))
    except MemoryError:
        raise ResourceError(
            f"coords: no memory for the {n} x {n} distance matrix ({8 * n * n / 1e9:.1f} GB)"
        ) from None
    rows = max(1, _BLOCK // max(n, 1))
    for start in range(0, n, rows):
        stop = min(n, start + rows)
        dist[start:stop] = func(coords[start:stop], coords)
    np.fill_diagonal(dist, 0.0)
    return dist


def _triangle(n: int, upper: bool, diag: bool, by_col: bool) -> tuple[np.ndarray, np.ndarray]:
    # Reading a triangle column by column is reading the opposite triangle row by row, transposed.
    offset = 0 if diag else 1
    if upper != by_col:
        rows, cols = np.triu_indices(n, offset)
    else:
        rows, cols = np.tril_indices(n, -offset)
    return (cols, rows) if by_col else (rows, cols)


EXPLICIT_FORMATS: dict[str, tuple[bool, bool, bool] | None] = {
    "FULL_MATRIX": None,
    # name: (upper triangle, with diagonal, column by column)
    "UPPER_ROW": (True, False, False),
    "LOWER_ROW": (False, False, False),
    "UPPER_DIAG_ROW": (True, True, False),
    "LOWER_DIAG_ROW": (False, True, False),
    "UPPER_COL": (True, False, True),
    "LOWER_COL": (False, False, True),
    "UPPER_DIAG_COL": (True, True, True),
    "LOWER_DIAG_COL": (False, True, True),
}
"""``EDGE_WEIGHT_FORMAT`` values of explicit matrices."""


def explicit_matrix(values: np.ndarray, n: int, edge_weight_format: str) -> np.ndarray:
    """The ``(n, n)`` matrix of an ``EDGE_WEIGHT_SECTION``.

    Parameters
    ----------
    values
        The section's numbers as one stream, in file order (line breaks carry no meaning).
    n
        The ``DIMENSION``.
    edge_weight_format
        One of :data:`EXPLICIT_FORMATS`. Triangular formats give a symmetric matrix.

    Returns
    -------
    numpy.ndarray
        float64 matrix. Diagonal entries are kept as given (``FULL_MATRIX`` and ``*_DIAG_*``);
        :class:`~mrta_opt.instance.Instance` zeroes them.
    """
    if edge_weight_format not in EXPLICIT_FORMATS:
        known = ", ".join(EXPLICIT_FORMATS)
        raise InstanceError(
            f"EDGE_WEIGHT_FORMAT: unknown format {edge_weight_format!r} (known: {known})"
        )
    values = np.asarray(values, dtype=np.float64).reshape(-1)
    shape = EXPLICIT_FORMATS[edge_weight_format]
    if shape is None:
        expected = n * n
    else:
        expected = n * (n + 1) // 2 if shape[1] else n * (n - 1) // 2
    if values.size != expected:
        raise InstanceError(
            f"EDGE_WEIGHT_SECTION: {edge_weight_format} with DIMENSION {n} needs {expected} "
            f"values, got {values.size}"
        )
    if shape is None:
        return values.reshape(n, n).copy()
    rows, cols = _triangle(n, *shape)
    matrix = np.zeros((n, n))
    matrix[rows, cols] = values
    matrix[cols, rows] = values
    return matrix


# -- reading ------------------------------------------------------------------------------------
def read_text(
    path: PathLike,
    kind: str = "an instance file",
    text: str = "TSPLIB text",
    error: type[InputError] = InstanceError,
) -> str:
    """The file as text, or one ``error`` line naming it: missing, a directory (``not kind``),
    unreadable, binary (``not text``) or not UTF-8. Instance and solution files alike."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: file not found") from None
    except IsADirectoryError:
        raise error(f"{path}: is a directory, not {kind}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    if b"\x00" in data:
        raise error(f"{path}: binary file, not {text}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start})") from None


def _read_lines(path: PathLike) -> list[str]:
    return text2lines(read_text(path))


def _structure(
    path: PathLike, lines: list[str]
) -> tuple[dict[str, str], dict[str, list[list[str]]]]:
    """Specifications ``{KEYWORD: raw value}`` and sections ``{NAME_SECTION: token rows}``."""
    # vrplib stops at any line *containing* EOF and opens a section at any line containing
    # _SECTION; refuse such lines rather than silently lose the rest of the file.
    for line in lines:
        if line == "EOF":
            break
        key, colon, value = line.partition(":")
        if colon and "_SECTION" not in key:
            for marker in ("EOF", "_SECTION"):
                if marker in line:
                    raise InstanceError(
                        f"{path}: {key.strip().upper()}: {value.strip()!r} contains "
                        f"{marker!r}, which marks the file structure"
                    )
        elif "EOF" in line:
            raise InstanceError(f"{path}: {line!r}: 'EOF' must stand on a line of its own")
    try:
        spec_lines, section_lines = group_specifications_and_sections(lines)
    except ValueError:
        raise InstanceError(
            f"{path}: {_late_specification(lines)}: specification after a section "
            "(all 'KEYWORD : value' lines must come first)"
        ) from None
    except RuntimeError:
        raise InstanceError(
            f"{path}: {_stray_line(lines)!r}: neither a 'KEYWORD : value' line nor in a section"
        ) from None
    except Exception as exc:  # vrplib gives no guarantee about what else it raises
        raise InstanceError(f"{path}: file structure: {exc}") from None

    specs: dict[str, str] = {}
    for line in spec_lines:
        try:
            key, _ = parse_specification(line)
        except Exception as exc:
            raise InstanceError(f"{path}: {line!r}: cannot parse specification: {exc}") from None
        key, value = key.upper(), line.partition(":")[2].strip()
        if key == "COMMENT" and key in specs:  # LKH writes several; they are only text
            specs[key] = f"{specs[key]} {value}"
            continue
        if key in specs:
            raise InstanceError(f"{path}: {key}: given twice")
        specs[key] = value

    sections: dict[str, list[list[str]]] = {}
    for block in section_lines:
        name = block[0].strip(" :").upper()
        if name in sections:
            raise InstanceError(f"{path}: {name}: given twice")
        sections[name] = [row.split() for row in block[1:]]
    return specs, sections


def _late_specification(lines: list[str]) -> str:
    in_section = False
    for line in lines:
        if "_SECTION" in line:
            in_section = True
        elif in_section and ":" in line:
            return line.partition(":")[0].strip().upper()
    return "file structure"


def _stray_line(lines: list[str]) -> str:
    for line in lines:
        if "_SECTION" in line:
            break
        if ":" not in line:
            return line
    return "file structure"


def _parse_int(path: PathLike, field: str, raw: str) -> int:
    try:
        return int(raw)
    except ValueError:
        raise InstanceError(f"{path}: {field}: {raw!r} is not an integer") from None


def _parse_float(path: PathLike, field: str, raw: str) -> float:
    try:
        return float(raw)
    except ValueError:
        raise InstanceError(f"{path}: {field}: {raw!r} is not a number") from None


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
        bad = next(t for t in tokens if not _is_number(t))
        raise InstanceError(f"{path}: EDGE_WEIGHT_SECTION: {bad!r} is not a number") from None
    try:
        return explicit_matrix(values, n, fmt)
    except InstanceError as exc:
        raise InstanceError(f"{path}: {exc}") from None


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _depot_id(path: PathLike, rows: list[list[str]]) -> int:
    tokens = [t for row in rows for t in row]
    depots: list[int] = []
    for k, token in enumerate(tokens):
        value = _parse_int(path, "DEPOT_SECTION", token)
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
        node = _parse_int(path, "DEMAND_SECTION", row[0])
        if node not in where:
            raise InstanceError(f"{path}: DEMAND_SECTION: node {node} is not a node id")
        if not np.isnan(demand[where[node]]):
            raise InstanceError(f"{path}: DEMAND_SECTION: node {node} appears twice")
        value = _parse_float(path, "DEMAND_SECTION", row[1])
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
        capacity = _parse_float(path, "CAPACITY", specs["CAPACITY"])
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
            f"{path}: CAPACITY: {_number(capacity)}, with site demands totalling "
            f"{_number(total)}, limits what a route can serve (a capacitated VRP); capacities "
            "are not part of this problem: pass ignore_capacity=True (--ignore-capacity) to "
            "solve it without them"
        )
    log.warning(
        "%s: CAPACITY %s and DEMAND_SECTION (demands totalling %s) ignored: only budgets limit "
        "routes",
        path,
        _number(capacity),
        _number(total),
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
}


def read(
    path: PathLike,
    robots: int | None = None,
    budget: Budget = None,
    allow_idle: bool | None = None,
    ignore_capacity: bool = False,
) -> Instance:
    """Read a TSPLIB ``.tsp`` or CVRPLIB ``.vrp`` file.

    Parameters
    ----------
    path
        The file.
    robots, budget, allow_idle
        Override the file's ``VEHICLES`` and ``DISTANCE`` (and the default ``allow_idle=False``)
        when not ``None``. Without either source there is one robot and no budget.
    ignore_capacity
        Read a capacitated file (see below) as if it had no ``CAPACITY`` and ``DEMAND_SECTION``,
        with one warning on the ``mrta_opt.io`` logger that they were ignored.

    Returns
    -------
    Instance
        Rows in file order, ``node_ids`` as in the file. The depot is the one node of
        ``DEPOT_SECTION``, else the first node listed (node 1 in TSPLIB). ``SERVICE_TIME`` applies
        to every site. ``coords`` come from ``NODE_COORD_SECTION``, else
        ``DISPLAY_DATA_SECTION``, else ``None``.

        Tasks are homogeneous here, so a route is limited by its budget alone. A file whose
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
    specs, sections = _structure(path, _read_lines(path))
    for key in specs:
        if key not in KEYWORDS:
            raise InstanceError(f"{path}: {key}: unknown keyword")
    for name in sections:
        if name not in SECTIONS:
            raise InstanceError(f"{path}: {name}: unknown section")

    if "DIMENSION" not in specs:
        raise InstanceError(f"{path}: DIMENSION: missing")
    n = _parse_int(path, "DIMENSION", specs["DIMENSION"])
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
        file_robots = _parse_int(path, "VEHICLES", specs["VEHICLES"])
    file_budget = None
    if "DISTANCE" in specs:
        file_budget = _parse_float(path, "DISTANCE", specs["DISTANCE"])
    service = None
    if "SERVICE_TIME" in specs:
        service = np.full(n, _parse_float(path, "SERVICE_TIME", specs["SERVICE_TIME"]))

    from_file = {
        "robots": robots is None and file_robots is not None,
        "budget": budget is None and file_budget is not None,
        "service_time": service is not None,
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
        )
    except InstanceError as exc:
        field, _, what = str(exc).partition(": ")
        if from_file.get(field):
            raise InstanceError(f"{path}: {_INSTANCE_FIELDS[field]}: {what}") from None
        if field in _INSTANCE_FIELDS:
            raise  # the offending value is an argument, not file content
        raise InstanceError(f"{path}: {exc}") from None


def read_tour(path: PathLike) -> list[int]:
    """Node ids of the ``TOUR_SECTION`` of a TSPLIB ``.tour`` file, in order.

    The tour ends at ``-1`` or at the end of the section; ids must be distinct integers and,
    if the file gives ``DIMENSION``, as many as it says.
    """
    specs, sections = _structure(path, _read_lines(path))
    for key in specs:
        if key not in TOUR_KEYWORDS:
            raise InstanceError(f"{path}: {key}: unknown keyword in a tour file")
    for name in sections:
        if name != "TOUR_SECTION":
            raise InstanceError(f"{path}: {name}: unknown section in a tour file")
    if "TOUR_SECTION" not in sections:
        raise InstanceError(f"{path}: TOUR_SECTION: missing")
    tour: list[int] = []
    seen: set[int] = set()
    tokens = [t for row in sections["TOUR_SECTION"] for t in row]
    for k, token in enumerate(tokens):
        node = _parse_int(path, "TOUR_SECTION", token)
        if node == -1:
            if k != len(tokens) - 1:
                raise InstanceError(f"{path}: TOUR_SECTION: data after the closing -1")
            break
        if node < 0:
            raise InstanceError(f"{path}: TOUR_SECTION: {node} is not a node id")
        if node in seen:
            raise InstanceError(f"{path}: TOUR_SECTION: node {node} appears twice")
        seen.add(node)
        tour.append(node)
    if not tour:
        raise InstanceError(f"{path}: TOUR_SECTION: empty tour")
    if "DIMENSION" in specs:
        n = _parse_int(path, "DIMENSION", specs["DIMENSION"])
        if n != len(tour):
            raise InstanceError(
                f"{path}: DIMENSION: {n} declared but TOUR_SECTION has {len(tour)} nodes"
            )
    return tour


# -- writing ------------------------------------------------------------------------------------
def _number(value: float) -> str:
    # Integral values print as integers for readable matrices; everything else via repr(), which
    # round-trips a float exactly.
    value = float(value)
    if value.is_integer() and abs(value) < 2**53:
        return str(int(value))
    return repr(value)


def _spec_value(field: str, value: str) -> str:
    value = " ".join(value.split())  # one line
    for marker in ("EOF", "_SECTION"):
        if marker in value:
            raise InstanceError(
                f"{field}: {value!r} contains {marker!r}, which readers take as structure"
            )
    return value


def _header(
    name: str, comment: str | None, n: int, weights: list[str], robots: int, budget, service
) -> list[str]:
    lines = [f"NAME : {_spec_value('name', name) or 'instance'}"]
    if comment is not None:
        lines.append(f"COMMENT : {_spec_value('comment', comment)}")
    lines += ["TYPE : CVRP", f"DIMENSION : {n}", *weights, f"VEHICLES : {robots}"]
    if budget is not None and math.isfinite(budget):
        lines.append(f"DISTANCE : {_number(budget)}")
    if service:
        lines.append(f"SERVICE_TIME : {_number(service)}")
    return lines


def _coord_lines(node_ids, coords: np.ndarray) -> list[str]:
    return [
        f"{nid} {float(x)!r} {float(y)!r}" for nid, (x, y) in zip(node_ids, coords, strict=True)
    ]


def _write_text(path: PathLike, lines: list[str]) -> None:
    try:
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise InstanceError(f"{path}: cannot write: {exc.strerror or exc}") from None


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
) -> None:
    """Write a coordinate instance straight from its points, without building any distances.

    The file is what :func:`write` writes for an :class:`Instance` with these fields, so a
    generator can write 50,000 points in a second where the instance would need an
    ``n x n`` matrix. ``edge_weight_type`` is one of :data:`COORD_TYPES`, or ``GRID`` with
    ``grid_map`` (the map's path relative to ``path``; ``coords`` are then ``(column, row)``
    cells). ``budget`` ``None`` or ``inf`` writes no ``DISTANCE`` (unlimited); ``depot`` is a
    row index of ``coords``; ``node_ids`` default to ``1..n``.

    Raises
    ------
    InstanceError
        For a field out of range, naming it, before anything is written.
    """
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
        weights = ["EDGE_WEIGHT_TYPE : GRID", f"GRID_MAP : {_spec_value('grid_map', grid_map)}"]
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
    lines = _header(
        name,
        comment,
        n,
        weights,
        int(robots),
        None if budget is None else float(budget),
        service_time,
    )
    lines.append("NODE_COORD_SECTION")
    lines += _coord_lines(ids, coords)
    lines += ["DEPOT_SECTION", str(ids[depot]), "-1", "EOF"]
    _write_text(path, lines)


def write(
    instance: Instance, path: PathLike, comment: str | None = None, grid_map: str | None = None
) -> None:
    """Write ``instance`` as a CVRPLIB-style file that :func:`read` reads back unchanged.

    Coordinates are written with ``repr()`` so floats round-trip exactly. The weights are the
    instance's coordinate ``edge_weight_type`` when that reproduces :attr:`Instance.cost`
    exactly (as :func:`write_points` writes them), else ``EXPLICIT`` / ``FULL_MATRIX``
    (coordinates then go to ``DISPLAY_DATA_SECTION``). ``allow_idle``, ``speed`` and ``paths``
    are not file data and are not written. A ``GRID`` instance needs ``grid_map``, the map's
    path relative to ``path``.

    Raises
    ------
    InstanceError
        If the instance has per-robot budgets that differ or per-site service times that differ
        (the format has one ``DISTANCE`` and one ``SERVICE_TIME``), or, without coordinates,
        node ids other than ``1..n`` (which an EXPLICIT file cannot carry).
    """
    inst = instance
    n = inst.n_nodes
    budgets = np.asarray(inst.budgets)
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

    coordinate_type = inst.coords is not None and (
        inst.edge_weight_type == "GRID"
        or (
            inst.edge_weight_type in COORD_TYPES
            and np.array_equal(distance_matrix(inst.coords, inst.edge_weight_type), inst.cost)
        )
    )
    if coordinate_type:
        write_points(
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
        )
        return
    weights = ["EDGE_WEIGHT_TYPE : EXPLICIT", "EDGE_WEIGHT_FORMAT : FULL_MATRIX"]
    if inst.coords is not None:
        weights.append("DISPLAY_DATA_TYPE : TWOD_DISPLAY")
    lines = _header(inst.name, comment, n, weights, inst.n_robots, budget, service)
    lines.append("EDGE_WEIGHT_SECTION")
    lines += [" ".join(_number(v) for v in row) for row in inst.cost]
    if inst.coords is not None:
        lines.append("DISPLAY_DATA_SECTION")
        lines += _coord_lines(inst.node_ids, inst.coords)
    lines += ["DEPOT_SECTION", str(inst.node_ids[inst.depot]), "-1", "EOF"]
    _write_text(path, lines)
