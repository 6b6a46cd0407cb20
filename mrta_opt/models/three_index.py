"""Eq. 1 as the paper writes it: three-index arc variables, per-robot budgets, MTZ orders.

Variables: ``x[k, i, j]`` in {0, 1} (robot ``k`` travels ``i -> j``, ``i != j``) and a
continuous visiting order ``u[j]`` in ``[1, n_sites]`` per site. Rows:

- every site is entered once over all robots, and left by the robot that entered it
  (flow conservation per robot);
- each robot leaves the depot exactly once (at most once with ``allow_idle``) and returns;
- budget ``sum_ij length[i, j] x[k, i, j] <= B_k`` (length = cost + service times);
- MTZ ``u_i - u_j + N sum_k x[k, i, j] <= N - 1`` over site pairs, which forbids cycles that
  miss the depot (each site has one predecessor whichever robot serves it).

Complete as it stands (no lazy cuts); handles asymmetric costs and robots with different
budgets. ``n^2 m`` binaries, so meant for small instances and for checking :class:`TwoIndex`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..instance import Instance
from . import LinearModel, Row


class ThreeIndex:
    """Three-index model of ``instance`` (see the module docstring)."""

    name = "three_index"
    has_lazy = False

    def __init__(self, instance: Instance) -> None:
        self.instance = inst = instance
        n, m, d = inst.n_nodes, inst.n_robots, inst.depot
        s = inst.sites
        self.m, self.depot = m, d
        c, length = inst.cost, inst.length
        model = LinearModel(name=f"three_index:{inst.name}")
        ii, jj = np.nonzero(~np.eye(n, dtype=bool))
        self.arc_i, self.arc_j = ii, jj
        self.idx = np.full((m, n, n), -1, dtype=int)
        bounded = np.isfinite(inst.budgets).any()
        # shortest ways to and from an arc: costs need not satisfy the triangle inequality
        sp = inst.shortest_lengths if bounded else None
        limits = inst.budget_limits
        for k in range(m):
            v = model.add_vars(len(ii), 0, 1, True, c[ii, jj], f"x{k}_")
            self.idx[k, ii, jj] = v
            budget = float(inst.budgets[k])
            if sp is not None and np.isfinite(budget):
                far = sp[d, ii] + length[ii, jj] + sp[jj, d] > limits[k]
                for q in v[far]:
                    model.ub[q] = 0.0
        ns = len(s)
        self.u = model.add_vars(ns, 1, max(ns, 1), False, 0.0, "u")
        self.model = model

        for j in s:
            into = self.idx[:, :, j][self.idx[:, :, j] >= 0]
            model.add_row(into, 1.0, 1.0, 1.0, name=f"enter_{j}")
            for k in range(m):
                a = self.idx[k, :, j][self.idx[k, :, j] >= 0]
                b = self.idx[k, j, :][self.idx[k, j, :] >= 0]
                model.add_row(
                    np.concatenate([a, b]),
                    np.r_[np.ones(len(a)), -np.ones(len(b))],
                    0.0,
                    0.0,
                    name=f"flow_{k}_{j}",
                )
        for k in range(m):
            out = self.idx[k, d, s]
            back = self.idx[k, s, d]
            model.add_row(out, 1.0, 0.0 if inst.allow_idle else 1.0, 1.0, name=f"leave_{k}")
            model.add_row(
                np.concatenate([out, back]),
                np.r_[np.ones(ns), -np.ones(ns)],
                0.0,
                0.0,
                name=f"return_{k}",
            )
            budget = float(inst.budgets[k])
            if np.isfinite(budget):
                v = self.idx[k][ii, jj]
                model.add_row(v, length[ii, jj], -np.inf, float(limits[k]), name=f"budget_{k}")
        pos = {int(j): t for t, j in enumerate(s)}
        for a in s:
            for b in s:
                if a == b:
                    continue
                arcs = self.idx[:, a, b]
                model.add_row(
                    np.r_[self.u[pos[a]], self.u[pos[b]], arcs],
                    np.r_[1.0, -1.0, np.full(m, float(ns))],
                    -np.inf,
                    ns - 1.0,
                    name=f"mtz_{a}_{b}",
                )
        self._pos = pos

    def lazy_cuts(self, x: np.ndarray) -> list[Row]:
        return []

    def fractional_cuts(self, x: np.ndarray) -> list[Row]:
        return []

    def routes(self, x: np.ndarray) -> list[list[int]]:
        on = np.rint(x).astype(int)
        d, n = self.depot, self.instance.n_nodes
        out = []
        for k in range(self.m):
            used = on[self.idx[k][self.arc_i, self.arc_j]] > 0
            nxt = dict(zip(self.arc_i[used].tolist(), self.arc_j[used].tolist(), strict=True))
            route, cur = [], nxt.get(d)
            while cur is not None and cur != d and len(route) < n:
                route.append(cur)
                cur = nxt.get(cur)
            out.append(route)
        return out

    def encode(self, routes: Sequence[Sequence[int]]) -> np.ndarray | None:
        x = np.zeros(self.model.n_vars)
        d = self.depot
        for k, r in enumerate(routes):
            if not len(r):
                continue
            tour = [d, *map(int, r), d]
            x[self.idx[k, tour[:-1], tour[1:]]] = 1
        order = 1
        for r in routes:
            for v in r:
                x[self.u[self._pos[int(v)]]] = order
                order += 1
        return x
