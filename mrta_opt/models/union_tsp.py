"""Tour merging: the shortest tour that uses only edges of some given tours.

Several runs of chained LK on one route end in different local optima that share most of their
edges. The best tour in the union of their edges (Applegate, Bixby, Chvátal and Cook's tour
merging) is often better than every one of them: each run got some stretches right. The union
graph is sparse (about 1.2 edges per node for four tours of 1,000 nodes), so its TSP is a small
integer program:

- ``x[e]`` in {0, 1} for each edge ``e`` of the union;
- degree rows ``x(δ(v)) = 2`` for every node;
- lazy subtour cuts ``x(δ(S)) >= 2`` for each component ``S`` of an integral point that is not
  one tour (edges of the union only: any tour of the union graph crosses ``S`` twice).

Nodes are ``0..n-1`` (positions in the caller's node list); a tour is an array of them.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import LinearModel, Row, cuts


class UnionTSP:
    """The TSP on the union of ``tours``' edges: node ``v`` of a tour is ``nodes[v]`` of the
    symmetric matrix ``cost`` (``nodes`` defaults to ``0..n-1``)."""

    name = "union_tsp"
    has_lazy = True

    def __init__(
        self, cost: np.ndarray, tours: Sequence[np.ndarray], nodes: np.ndarray | None = None
    ) -> None:
        nodes = np.arange(cost.shape[0]) if nodes is None else np.asarray(nodes, dtype=np.int64)
        n = int(nodes.size)
        if n < 3:
            raise ValueError("union_tsp: a tour needs three nodes or more")
        if not tours:
            raise ValueError("union_tsp: no tours to merge")
        pairs = []
        for t in tours:
            t = np.asarray(t, dtype=np.int64)
            if t.size != n or np.unique(t).size != n:
                raise ValueError(f"union_tsp: a tour must visit each of the {n} nodes once")
            u, v = t, np.roll(t, -1)
            pairs.append(np.column_stack([np.minimum(u, v), np.maximum(u, v)]))
        edges = np.unique(np.concatenate(pairs), axis=0)
        self.n = n
        self.a, self.b = edges[:, 0], edges[:, 1]
        model = LinearModel(name="union_tsp")
        self.x = model.add_vars(len(edges), 0, 1, True, cost[nodes[self.a], nodes[self.b]], "x")
        ends = np.concatenate([self.a, self.b])
        order = np.argsort(ends, kind="stable")
        starts = np.searchsorted(ends[order], np.arange(n + 1))
        var = np.concatenate([self.x, self.x])[order]
        for v in range(n):
            model.add_row(var[starts[v] : starts[v + 1]], 1.0, 2.0, 2.0, name=f"degree_{v}")
        self.model = model

    def lazy_cuts(self, x: np.ndarray) -> list[Row]:
        """A subtour cut for each component of the integral ``x``, if it is not one tour."""
        on = x[self.x] > 0.5
        label = cuts.components(self.n, self.a[on], self.b[on])
        if label.max() == 0:
            return []
        out = []
        for lab in np.unique(label):
            inside = label == lab
            cross = np.flatnonzero(inside[self.a] != inside[self.b])
            out.append(Row(self.x[cross], np.ones(cross.size), 2.0, np.inf, "subtour"))
        return out

    def encode(self, tour: np.ndarray) -> np.ndarray:
        """The vector of ``tour`` (an array of nodes; its edges must be in the union)."""
        t = np.asarray(tour, dtype=np.int64)
        key = np.minimum(t, np.roll(t, -1)) * self.n + np.maximum(t, np.roll(t, -1))
        mine = self.a * self.n + self.b
        pos = np.searchsorted(mine, key)  # edges are sorted by (a, b)
        if np.any(pos >= mine.size) or np.any(mine[np.minimum(pos, mine.size - 1)] != key):
            raise ValueError("union_tsp: the tour uses an edge outside the union")
        x = np.zeros(self.model.n_vars)
        x[self.x[pos]] = 1.0
        return x

    def tour(self, x: np.ndarray) -> np.ndarray | None:
        """The tour of the integral ``x`` from node 0, or ``None`` if ``x`` is not one tour."""
        on = np.flatnonzero(x[self.x] > 0.5)
        if on.size != self.n:
            return None
        nxt = np.full((self.n, 2), -1, dtype=np.int64)
        fill = np.zeros(self.n, dtype=np.int64)
        for u, v in zip(self.a[on].tolist(), self.b[on].tolist(), strict=True):
            for p, q in ((u, v), (v, u)):
                if fill[p] == 2:
                    return None
                nxt[p, fill[p]] = q
                fill[p] += 1
        if np.any(fill != 2):
            return None
        out = np.empty(self.n, dtype=np.int64)
        prev, cur = -1, 0
        for k in range(self.n):
            out[k] = cur
            a, b = nxt[cur]
            prev, cur = cur, (b if a == prev else a)
        if cur != 0 or np.unique(out).size != self.n:
            return None
        return out
