"""TSPLIB distances: the coordinate distance functions and the matrices they build.

Distances follow TSPLIB95 exactly (see ``shared/reference/TSPLIB-NOTES.md``):

* ``EUC_2D`` is ``nint(sqrt(dx² + dy²))`` with ``nint(x) = floor(x + 0.5)`` (round half *up*;
  numpy's round-half-to-even gives 2 where TSPLIB gives 3 for 2.5);
* ``CEIL_2D``, ``FLOOR_2D``, ``ATT``, ``MAN_2D``, ``MAX_2D`` as in TSPLIB95;
* ``GEO`` truncates the degrees (the document's ``nint`` there is a known erratum) and uses
  ``PI = 3.141592`` and ``RRR = 6378.388``;
* ``EXACT_2D`` (an LKH-3 extension) is the unrounded float ``sqrt(dx² + dy²)``.

:func:`explicit_matrix` unfolds an ``EDGE_WEIGHT_SECTION`` in any ``EDGE_WEIGHT_FORMAT``. The
``GRID`` type (shortest paths on a map) is :mod:`mrta_opt.grid`'s.
"""

from __future__ import annotations

import importlib
import os
import threading
from collections.abc import Callable

import numpy as np

from ..errors import InstanceError, ResourceError
from ..instance import check_matrix_memory

__all__ = [
    "COORD_TYPES",
    "EXPLICIT_FORMATS",
    "PAIR_TYPES",
    "distance_matrix",
    "explicit_matrix",
]

_PI = 3.141592  # TSPLIB95's value, not math.pi: the published GEO optima depend on it
_RRR = 6378.388


def _nint(x: np.ndarray) -> np.ndarray:
    # TSPLIB's (int)(x + 0.5) for x >= 0; np.round would round half to even.
    return np.floor(x + 0.5)


def _deltas(a: np.ndarray, b: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    b = a if b is None else b
    return a[..., 0] - b[..., 0], a[..., 1] - b[..., 1]


# Each distance function takes point arrays ``a`` and ``b`` of shape ``(..., 2)`` that broadcast:
# ``f(a[:, None], b[None])`` is the matrix, ``f(a, b)`` the distances of paired rows, by the same
# operations in the same order (so the two agree bit for bit). ``b=None`` means ``b = a``.
def _euclid(
    a: np.ndarray, b: np.ndarray | None = None, out: np.ndarray | None = None
) -> np.ndarray:
    # sqrt(dx * dx + dy * dy) in that order, into ``out`` where given (one temporary, not three).
    b = a if b is None else b
    dx = np.subtract(a[..., 0], b[..., 0], out=out)
    dx *= dx
    dy = a[..., 1] - b[..., 1]
    dy *= dy
    dx += dy
    del dy
    return np.sqrt(dx, out=dx)


def _rounded(rounding: Callable[..., np.ndarray], half: float = 0.0) -> Callable[..., np.ndarray]:
    # rounding(euclid + half), in place: floor(x + 0.5) is TSPLIB's nint, as in _nint.
    def func(a: np.ndarray, b: np.ndarray | None = None, out: np.ndarray | None = None):
        d = _euclid(a, b, out)
        if half:
            d += half
        return rounding(d, out=d)

    return func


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
    lat_a, lon_a = _geo_radians(a[..., 0]), _geo_radians(a[..., 1])
    lat_b, lon_b = _geo_radians(b[..., 0]), _geo_radians(b[..., 1])
    q1 = np.cos(lon_a - lon_b)
    q2 = np.cos(lat_a - lat_b)
    q3 = np.cos(lat_a + lat_b)
    # Clipping only guards acos against rounding just outside [-1, 1] (C would give NaN).
    arc = np.arccos(np.clip(0.5 * ((1.0 + q1) * q2 - (1.0 - q1) * q3), -1.0, 1.0))
    return np.trunc(_RRR * arc + 1.0)


def _manhattan(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    dx, dy = _deltas(a, b)
    return _nint(np.abs(dx) + np.abs(dy))


def _maximum(a: np.ndarray, b: np.ndarray | None = None) -> np.ndarray:
    dx, dy = _deltas(a, b)
    return np.maximum(_nint(np.abs(dx)), _nint(np.abs(dy)))


PAIR_TYPES: dict[str, Callable[..., np.ndarray]] = {
    "EUC_2D": _rounded(np.floor, 0.5),
    "CEIL_2D": _rounded(np.ceil),
    "FLOOR_2D": _rounded(np.floor),
    "EXACT_2D": _euclid,
    "ATT": _att,
    "GEO": _geo,
    "MAN_2D": _manhattan,
    "MAX_2D": _maximum,
}
"""The distance functions on broadcasting point arrays: ``f(a, b)`` for ``(r, 2)`` arrays is
the ``(r,)`` distances from ``a[i]`` to ``b[i]`` (legs computed on the fly, with no matrix)."""

_IN_PLACE = {"EUC_2D", "CEIL_2D", "FLOOR_2D", "EXACT_2D"}  # these take out=


def _outer(kind: str) -> Callable[..., np.ndarray]:
    pair = PAIR_TYPES[kind]

    def func(a: np.ndarray, b: np.ndarray | None = None, out: np.ndarray | None = None):
        a = np.asarray(a, dtype=np.float64)
        b = a if b is None else np.asarray(b, dtype=np.float64)
        if kind in _IN_PLACE:
            return pair(a[:, None, :], b[None, :, :], out=out)
        d = pair(a[:, None, :], b[None, :, :])
        if out is None:
            return d
        out[...] = d
        return out

    return func


COORD_TYPES: dict[str, Callable[..., np.ndarray]] = {kind: _outer(kind) for kind in PAIR_TYPES}
"""Coordinate-based ``EDGE_WEIGHT_TYPE`` values and their distance functions: ``f(a)`` gives
the ``(len(a), len(a))`` matrix of the points ``a``, ``f(a, b)`` the ``(len(a), len(b))`` one
(the same numbers as :data:`PAIR_TYPES` gives pair by pair)."""

#: threads that fill a large matrix's blocks of rows (numpy's operations on them release the
#: GIL): at 10,000 nodes on 2 cores, 0.48-0.55 s against 0.70-0.97 s in one thread
_THREADS = min(4, os.cpu_count() or 1)
_BLOCK = 1 << 21  # entries per block of rows: a few n x n temporaries would not fit at 50,000


def distance_matrix(coords: np.ndarray, edge_weight_type: str) -> np.ndarray:
    """The ``(n, n)`` TSPLIB distance matrix of 2-D coordinates.

    Built a block of rows at a time into the one result array (:data:`_THREADS` threads, the
    same numbers as one), so it needs ``n*n*8`` bytes and little more, in plain pages
    (:func:`_fresh_matrix`); a matrix larger than the memory available raises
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
        dist = _fresh_matrix(n)
    except MemoryError:
        raise ResourceError(
            f"coords: no memory for the {n} x {n} distance matrix ({8 * n * n / 1e9:.1f} GB)"
        ) from None
    rows = max(1, _BLOCK // max(n, 1))

    def block(start: int) -> None:
        func(coords[start : start + rows], coords, out=dist[start : start + rows])

    starts = range(0, n, rows)
    workers = min(len(starts), _THREADS)
    if workers > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(workers) as pool:
            list(pool.map(block, starts))
    else:
        for start in starts:
            block(start)
    np.fill_diagonal(dist, 0.0)
    return dist


#: a matrix of this many bytes or more is allocated without numpy's huge-page request
_PLAIN_PAGES_BYTES = 1 << 26
_SWITCH_LOCK = threading.Lock()


def _huge_page_switch() -> Callable[[bool], bool] | None:
    # numpy's switch for its madvise(MADV_HUGEPAGE) on large arrays (private, since 1.20)
    for name in ("numpy._core.multiarray", "numpy.core.multiarray"):
        try:
            module = importlib.import_module(name)
        except ImportError:
            continue
        switch = getattr(module, "_set_madvise_hugepage", None)
        if callable(switch):
            return switch
    return None


def _fresh_matrix(n: int) -> np.ndarray:
    """An uninitialised ``(n, n)`` float64 array; from 64 MB on, allocated without the huge
    pages numpy asks the kernel for on large arrays (``madvise``). Where Linux gives huge pages
    on request only (transparent huge pages in ``madvise`` mode, as on the machines measured
    here), the request made the first 10,000-node matrix of a process take 0.40-1.56 s (2.0 s
    in ``benchmarks/bench_build.py``) while the kernel compacted memory to find them, against
    0.69-0.97 s with plain pages (one thread). Chained LK on a 10,000-site route ran as fast
    either way (30,000 kicks: 10.5-11.9 s with huge pages, 11.0-11.8 s without). Where numpy
    has no such switch, numpy's own allocation."""
    switch = _huge_page_switch() if 8 * n * n >= _PLAIN_PAGES_BYTES else None
    if switch is None:
        return np.empty((n, n))
    with _SWITCH_LOCK:  # two builds in two threads must not leave the switch off
        was = switch(False)
        try:
            return np.empty((n, n))  # no page touched yet: the lock is held for microseconds
        finally:
            switch(was)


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
