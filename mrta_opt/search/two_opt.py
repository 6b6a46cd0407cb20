"""2-opt on one closed route through the depot (the paper's Alg. 2), and a nearest-neighbour
construction to start it from.

Moves are evaluated all at once with numpy (best improvement per step). The delta includes the
reversed segment's cost change, so asymmetric cost matrices are handled exactly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def nearest_neighbour_tour(depot: int, nodes: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Closed tour ``[depot, ..., depot]`` through ``nodes``, nearest neighbour first (ties to
    the node listed first)."""
    nodes = np.asarray(nodes, dtype=int).reshape(-1)
    tour = np.empty(len(nodes) + 2, dtype=int)
    tour[0] = tour[-1] = depot
    taken = np.zeros(len(nodes), dtype=bool)
    at = depot
    for step in range(1, len(nodes) + 1):
        row = cost[at, nodes]  # a copy: marking taken nodes leaves cost alone
        row[taken] = np.inf
        k = int(np.argmin(row))
        taken[k] = True
        at = tour[step] = nodes[k]
    return tour


def two_opt(
    tour: np.ndarray,
    cost: np.ndarray,
    *,
    on_improve: Callable[[float], None] | None = None,
    max_moves: int | None = None,
    stop: Callable[[], bool] | None = None,
) -> np.ndarray:
    """Improve a closed tour to a 2-opt local optimum.

    Parameters
    ----------
    tour
        Node indices with ``tour[0] == tour[-1]`` (the depot); the depot stays at both ends.
    cost
        Cost matrix.
    on_improve
        Called with the tour cost after every improving move (the paper's Fig. 3 trace).
    max_moves
        Stop after this many moves (``None``: run to the local optimum).
    stop
        Called before each move is searched for; when it returns true the tour improved so
        far is returned (a clock: ``lambda: ctx.expired()``). ``None``: never.

    Returns
    -------
    The improved tour, a new array.
    """
    t = np.array(tour, dtype=int)
    n_edges = len(t) - 1
    if n_edges < 3 or (stop is not None and stop()):
        return t
    nodes = np.unique(t)  # only arcs between the tour's nodes matter (not all n^2 of cost)
    sub = cost[np.ix_(nodes, nodes)]
    symmetric = np.array_equal(sub, sub.T)
    i_idx, j_idx = np.triu_indices(n_edges, k=2)  # remove edges i and j >= i + 2
    total = float(cost[t[:-1], t[1:]].sum())
    moves = 0
    while max_moves is None or moves < max_moves:
        if stop is not None and stop():
            break
        a, b = t[:-1], t[1:]
        edge = cost[a, b]
        delta = cost[a[i_idx], a[j_idx]] + cost[b[i_idx], b[j_idx]] - edge[i_idx] - edge[j_idx]
        if not symmetric:
            fwd = np.concatenate(([0.0], np.cumsum(edge)))
            rev = np.concatenate(([0.0], np.cumsum(cost[b, a])))
            delta += (rev[j_idx] - rev[i_idx + 1]) - (fwd[j_idx] - fwd[i_idx + 1])
        k = int(np.argmin(delta))
        if delta[k] >= -1e-9 * max(1.0, total):
            break
        i, j = int(i_idx[k]), int(j_idx[k])
        t[i + 1 : j + 1] = t[i + 1 : j + 1][::-1]
        total += float(delta[k])
        moves += 1
        if on_improve is not None:
            on_improve(total)
    return t
