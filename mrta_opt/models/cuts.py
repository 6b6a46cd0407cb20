"""Separation helpers: connected components, depot min cuts, exact small TSPs, 1-tree bounds.

All work on matrix indices of an instance and numpy/scipy arrays; nothing here builds or solves
a model.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # scipy.sparse is imported where used: 0.2-0.4 s that `import mrta_opt` skips
    from scipy.sparse import csr_matrix

#: Largest site set whose single-robot tour is computed exactly (Held-Karp, ``2^k k`` states).
HELD_KARP_MAX = 15


def components(n_nodes: int, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Component label of each node of the undirected graph with edges ``(i[e], j[e])``."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    g = csr_matrix((np.ones(len(i)), (i, j)), shape=(n_nodes, n_nodes))
    return connected_components(g, directed=False)[1]


def depot_min_cuts(
    n_nodes: int,
    i: np.ndarray,
    j: np.ndarray,
    w: np.ndarray,
    depot: int,
    targets: np.ndarray,
    threshold: float,
    limit: int = 50,
) -> list[np.ndarray]:
    """Node sets ``S`` (without the depot) whose boundary weight is below ``threshold``.

    For each target node not yet inside a found set, one maximum flow from the depot; the sink
    side of the minimum cut is returned when the cut is lighter than ``threshold``.
    """
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_flow

    scale = 1e6
    cap = np.rint(np.asarray(w) * scale).astype(np.int64)
    keep = cap > 0
    i, j, cap = i[keep], j[keep], cap[keep]
    g = csr_matrix(
        (np.concatenate([cap, cap]), (np.concatenate([i, j]), np.concatenate([j, i]))),
        shape=(n_nodes, n_nodes),
        dtype=np.int64,
    )
    g.sum_duplicates()
    found: list[np.ndarray] = []
    covered = np.zeros(n_nodes, dtype=bool)
    for t in targets:
        if covered[t] or len(found) >= limit:
            continue
        res = maximum_flow(g, depot, int(t))
        if res.flow_value >= threshold * scale - 1:
            continue
        residual = g - res.flow
        residual.data[residual.data < 0] = 0
        residual.eliminate_zeros()
        reach = _reachable(residual, depot)
        side = np.flatnonzero(~reach)
        if side.size:
            found.append(side)
            covered[side] = True
    return found


def _reachable(g: csr_matrix, source: int) -> np.ndarray:
    seen = np.zeros(g.shape[0], dtype=bool)
    seen[source] = True
    stack = [source]
    indptr, indices = g.indptr, g.indices
    while stack:
        v = stack.pop()
        for u in indices[indptr[v] : indptr[v + 1]]:
            if not seen[u]:
                seen[u] = True
                stack.append(u)
    return seen


def held_karp(d: np.ndarray) -> float:
    """Exact shortest closed tour through all nodes of the small matrix ``d`` from node 0.

    Nodes ``1..k`` are visited; ``k <= HELD_KARP_MAX``. Works for asymmetric ``d`` too.
    """
    k = d.shape[0] - 1
    if k <= 0:
        return 0.0
    if k == 1:
        return float(d[0, 1] + d[1, 0])
    full = 1 << k
    dp = np.full((full, k), np.inf)
    sub = d[1:, 1:]
    for v in range(k):
        dp[1 << v, v] = d[0, v + 1]
    masks = np.arange(full)
    popcount = np.zeros(full, dtype=np.int64)
    for v in range(k):
        popcount += (masks >> v) & 1
    for size in range(2, k + 1):
        layer = masks[popcount == size]
        for v in range(k):
            m = layer[(layer >> v) & 1 == 1]
            prev = dp[m ^ (1 << v)]  # (len(m), k)
            dp[m, v] = (prev + sub[:, v]).min(axis=1)
    return float((dp[full - 1] + d[1:, 0]).min())


def one_tree_bound(d: np.ndarray, iterations: int = 60) -> float:
    """Held-Karp 1-tree lower bound (subgradient ascent) on the shortest tour through ``d``.

    ``d`` must be symmetric; node 0 is the special node of the 1-tree.
    """
    n = d.shape[0]
    if n <= 3:
        return held_karp(d) if n - 1 <= HELD_KARP_MAX else 0.0
    pi = np.zeros(n)
    best = -np.inf
    step = 0.01 * float(d[d > 0].mean()) if (d > 0).any() else 0.0
    for _ in range(iterations):
        value, degree = _one_tree(d, pi)
        best = max(best, value)
        sub = degree - 2
        if not sub.any():
            break
        pi += step * sub
        step *= 0.95
    return best


def _one_tree(d: np.ndarray, pi: np.ndarray) -> tuple[float, np.ndarray]:
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import minimum_spanning_tree

    n = d.shape[0]
    w = d + pi[:, None] + pi[None, :]
    inner = w[1:, 1:].copy()
    # a tree over nodes 1..n-1; tiny offset keeps zero-cost edges in the sparse graph
    off = inner.min() - 1.0
    t = minimum_spanning_tree(csr_matrix(np.triu(inner - off, 1))).tocoo()
    degree = np.zeros(n)
    np.add.at(degree, t.row + 1, 1)
    np.add.at(degree, t.col + 1, 1)
    tree = float((t.data + off).sum())
    two = np.argsort(w[0, 1:])[:2] + 1
    degree[two] += 1
    degree[0] = 2
    value = tree + float(w[0, two].sum()) - 2 * float(pi.sum())
    return value, degree
