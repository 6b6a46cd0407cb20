"""2-opt on one closed route through the depot (the paper's Alg. 2), and a nearest-neighbour
construction to start it from.

Moves are evaluated all at once with numpy (best improvement per step). The delta includes the
reversed segment's cost change, so asymmetric cost matrices are handled exactly.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def nearest_neighbour_tour(depot: int, nodes: np.ndarray, cost: np.ndarray) -> np.ndarray:
    """Closed tour ``[depot, ..., depot]`` through ``nodes``, nearest neighbour first."""
    left = list(int(v) for v in nodes)
    tour = [depot]
    while left:
        row = cost[tour[-1], left]
        tour.append(left.pop(int(np.argmin(row))))
    tour.append(depot)
    return np.array(tour, dtype=int)


def two_opt(
    tour: np.ndarray,
    cost: np.ndarray,
    *,
    on_improve: Callable[[float], None] | None = None,
    max_moves: int | None = None,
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

    Returns
    -------
    The improved tour, a new array.
    """
    t = np.array(tour, dtype=int)
    n_edges = len(t) - 1
    if n_edges < 3:
        return t
    symmetric = np.array_equal(cost, cost.T)
    i_idx, j_idx = np.triu_indices(n_edges, k=2)  # remove edges i and j >= i + 2
    total = float(cost[t[:-1], t[1:]].sum())
    moves = 0
    while max_moves is None or moves < max_moves:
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
