"""The strong formulation: two-index edge variables with lazy subtour and budget cuts.

For the min-sum objective on robots alike in costs and sensors (any other instance is refused:
:class:`ThreeIndex` models those).

Variables, on a symmetric cost matrix with robots alike in budget ``B``:

- ``x[a, b]`` in {0, 1} for each pair of sites;
- ``x[0, j]`` in {0, 1}: a route of two or more sites starts or ends with edge depot-``j``;
- ``y[j]`` in {0, 1}: robot goes depot -> ``j`` -> depot (the depot edge used twice).

Keeping single-site routes in ``y`` leaves every ``x`` binary, which is what makes the
infeasible-path cuts below valid. Rows: site degree 2, depot degree ``2m`` (``2..2m`` with
``allow_idle``). Lazy cuts, on integral points:

- subtour elimination ``x(δ(S)) >= 2`` for a cycle ``S`` not through the depot;
- budget cut ``x(δ(S)) >= 4`` when even one robot's shortest tour of ``S`` exceeds ``B``
  (proved exactly by Held-Karp for ``|S| <= 15``; for larger sets by a 1-tree bound, or, when
  that is not enough and a solver has set :attr:`TwoIndex.tsp_bound`, by the lower bound that
  callable returns, e.g. an exact TSP): ``S`` needs two robots;
- infeasible-path cut ``x(P) <= |P| - 1`` for the shortest depot-anchored prefix ``P`` of a
  too-long route that cannot be completed within ``B`` (shortest-path completion), or the whole
  route if no prefix suffices.

Here ``δ(S)`` counts each ``y[j]``, ``j`` in ``S``, twice.

**What the proofs assume.** Nothing about the costs but that they are non-negative: a file's
matrix need not satisfy the triangle inequality (TSPLIB's rounded EUC_2D and FLOOR_2D, EXPLICIT
matrices), and zero costs are arcs like any other. A route that serves ``S`` in one stretch may
pass through other sites between two of ``S``'s, so every proof about ``S`` measures it with
shortest-path lengths over the whole graph (:attr:`Instance.shortest_lengths`): the tour of
``S`` is taken in that metric, an edge is fixed to zero only if its shortest completion through
the depot is too long, and a prefix is cut only if even its shortest way back is too long.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..instance import Instance
from ..objective import Objective
from . import LinearModel, Row, cuts


class TwoIndex:
    """Two-index model of ``instance`` (see the module docstring)."""

    name = "two_index"
    has_lazy = True

    def __init__(self, instance: Instance) -> None:
        if instance.robot_specific or instance.has_task_types:
            raise ValueError("two_index models robots alike in costs and sensors; use three_index")
        if instance.objective is not Objective.SUM:
            raise ValueError(
                f"two_index models the min-sum objective, not {instance.objective.value}; "
                "use three_index"
            )
        if not instance.symmetric or not np.allclose(instance.length, instance.length.T, atol=1e-9):
            raise ValueError("two_index needs a symmetric cost matrix; use three_index")
        if np.unique(instance.budgets).size != 1:
            raise ValueError("two_index needs one budget for all robots; use three_index")
        self.instance = inst = instance
        self.depot = d = inst.depot
        self.sites = s = inst.sites
        self.m = m = inst.n_robots
        self.budget = float(inst.budgets[0])
        self.bounded = bool(np.isfinite(self.budget))
        #: The largest route length within the budget (the one budget tolerance included).
        self.limit = float(inst.budget_limits[0])
        n = inst.n_nodes
        c, length = inst.cost, inst.length
        model = LinearModel(name=f"two_index:{inst.name}")

        ia, ib = np.triu_indices(len(s), 1)
        self.ea, self.eb = s[ia], s[ib]
        self.x = model.add_vars(len(ia), 0, 1, True, c[self.ea, self.eb], "x")
        self.xd = model.add_vars(len(s), 0, 1, True, c[d, s], "xd")
        self.y = model.add_vars(len(s), 0, 1, True, c[d, s] + c[s, d], "y")
        self.eidx = np.full((n, n), -1, dtype=int)
        self.eidx[self.ea, self.eb] = self.x
        self.eidx[self.eb, self.ea] = self.x
        self.eidx[d, s] = self.xd
        self.eidx[s, d] = self.xd
        self.yidx = np.full(n, -1, dtype=int)
        self.yidx[s] = self.y

        if self.bounded:
            self.sp = inst.shortest_lengths
            # an edge no route within budget can use, even with shortest ways to and from it
            far = self.sp[d, self.ea] + length[self.ea, self.eb] + self.sp[self.eb, d]
            for v in self.x[far > self.limit]:
                model.ub[v] = 0.0
            # y[j] is exactly the route depot -> j -> depot on direct arcs
            for v in self.y[2 * length[d, s] > self.limit]:
                model.ub[v] = 0.0
        self.model = model

        for j in s:
            idx, coef = self._incident(j)
            model.add_row(idx, coef, 2.0, 2.0, name=f"degree_{j}")
        lo = 2.0 if inst.allow_idle else 2.0 * m
        model.add_row(
            np.concatenate([self.xd, self.y]),
            np.concatenate([np.ones(len(s)), 2 * np.ones(len(s))]),
            lo,
            2.0 * m,
            name="depot_degree",
        )
        self._proved: dict[frozenset, bool] = {}
        #: Optional ``f(nodes, budget) -> float``: a lower bound on the shortest closed tour
        #: (shortest-path ``length`` metric, :attr:`sp`) through the matrix indices ``nodes``
        #: (depot first), exact where
        #: it can be, used for sets too large for
        #: Held-Karp whose 1-tree bound does not exceed the budget. Set by the solver, which
        #: may stop early once the bound exceeds ``budget``; models never solve anything.
        self.tsp_bound = None

    def core(self, k: int = 10) -> np.ndarray:
        """Variables for an LP to start from (:class:`~mrta_opt.solvers.milp` prices in the
        rest): the edges from each site to its ``k`` cheapest neighbours, and every depot
        variable."""
        s, c = self.sites, self.instance.cost
        k = min(k, len(s) - 1)
        if k < 1:
            return np.concatenate([self.xd, self.y])
        sub = c[np.ix_(s, s)] + np.diag(np.full(len(s), np.inf))
        near = np.argpartition(sub, k - 1, axis=1)[:, :k]
        edges = self.eidx[np.repeat(s, k), s[near.ravel()]]
        return np.unique(np.concatenate([edges, self.xd, self.y]))

    # -- helpers --------------------------------------------------------------------------------
    def _incident(self, j: int) -> tuple[np.ndarray, np.ndarray]:
        others = self.sites[self.sites != j]
        idx = np.concatenate([self.eidx[j, others], [self.xd[self._pos(j)], self.y[self._pos(j)]]])
        coef = np.concatenate([np.ones(len(others)), [1.0, 2.0]])
        return idx, coef

    def _pos(self, j: int) -> int:
        return int(np.searchsorted(self.sites, j))

    def boundary(self, S: Sequence[int], rhs: float, name: str = "subtour") -> Row:
        """The row ``x(δ(S)) >= rhs`` for a site set ``S``."""
        S = np.asarray(sorted(S), dtype=int)
        inside = np.zeros(self.instance.n_nodes, dtype=bool)
        inside[S] = True
        out = self.sites[~inside[self.sites]]
        cross = self.eidx[np.ix_(S, out)].ravel()
        idx = np.concatenate([cross, self.eidx[self.depot, S], self.yidx[S]])
        coef = np.concatenate([np.ones(len(cross) + len(S)), 2 * np.ones(len(S))])
        return Row(idx, coef, float(rhs), np.inf, name)

    def needs_two_robots(self, S: Sequence[int]) -> bool:
        """Proven: one robot cannot serve ``S`` in one stretch within the budget.

        The route would be a closed walk through the depot and ``S`` whose legs between them may
        pass through other sites, so its length is at least the shortest tour of depot + ``S``
        in the shortest-path metric (budget lengths): that is what is bounded here.
        """
        if not self.bounded:
            return False
        key = frozenset(int(v) for v in S)
        if key not in self._proved:
            nodes = np.array([self.depot, *sorted(key)])
            d = self.sp[np.ix_(nodes, nodes)]
            limit = self.limit
            if len(key) <= cuts.HELD_KARP_MAX:
                value = cuts.held_karp(d)
            else:
                value = cuts.one_tree_bound(d, iterations=100)
                if value <= limit and self.tsp_bound is not None:
                    value = max(value, float(self.tsp_bound(nodes, limit)))
            self._proved[key] = value > limit
        return self._proved[key]

    def _split(self, x: np.ndarray) -> tuple[list[list[int]], list[list[int]]]:
        """Routes (in order) and cycles not through the depot of an integral ``x``."""
        d, n = self.depot, self.instance.n_nodes
        on = np.rint(x).astype(int)
        adj: list[list[int]] = [[] for _ in range(n)]
        for v in np.flatnonzero(on[self.x] > 0):
            a, b = int(self.ea[v]), int(self.eb[v])
            adj[a].append(b)
            adj[b].append(a)
        starts = [int(j) for j in self.sites[on[self.xd] > 0]]
        routes: list[list[int]] = [[int(j)] for j in self.sites[on[self.y] > 0]]
        seen = np.zeros(n, dtype=bool)
        seen[d] = True
        for r in routes:
            seen[r[0]] = True
        for j in starts:
            if seen[j]:
                continue
            route, prev, cur = [j], d, j
            seen[j] = True
            while True:
                nxt = [v for v in adj[cur] if v != prev and not seen[v]]
                if not nxt:
                    break
                prev, cur = cur, nxt[0]
                route.append(cur)
                seen[cur] = True
            routes.append(route)
        cycles: list[list[int]] = []
        for j in self.sites:
            if seen[j]:
                continue
            cyc, stack = [], [int(j)]
            seen[j] = True
            while stack:
                v = stack.pop()
                cyc.append(v)
                for u in adj[v]:
                    if not seen[u]:
                        seen[u] = True
                        stack.append(u)
            cycles.append(cyc)
        return routes, cycles

    def _path_row(self, nodes: Sequence[int], name: str) -> Row:
        """``x(P) <= |P| - 1`` over the edges of the node sequence ``nodes``."""
        nodes = np.asarray(nodes, dtype=int)
        idx = self.eidx[nodes[:-1], nodes[1:]]
        return Row(idx, np.ones(len(idx)), -np.inf, float(len(idx) - 1), name)

    def _route_cut(self, route: list[int]) -> Row:
        S = route
        if self.needs_two_robots(S):
            return self.boundary(S, 4.0, name="budget")
        length, d, limit = self.instance.length, self.depot, self.limit
        best: list[int] | None = None
        for seq in (route, route[::-1]):
            acc, prev = 0.0, d
            for t, v in enumerate(seq):
                acc += length[prev, v]
                prev = v
                if acc + self.sp[v, d] > limit:
                    cand = [d, *seq[: t + 1]]
                    if best is None or len(cand) < len(best):
                        best = cand
                    break
        if best is None:
            best = [d, *route, d]
        return self._path_row(best, name="infeasible_path")

    # -- the Formulation protocol ---------------------------------------------------------------
    def lazy_cuts(self, x: np.ndarray) -> list[Row]:
        routes, cycles = self._split(x)
        out = []
        for cyc in cycles:
            rhs = 4.0 if self.needs_two_robots(cyc) else 2.0
            out.append(self.boundary(cyc, rhs))
        if self.bounded:
            inst = self.instance
            for r in routes:
                if not inst.fits(inst.route_length(r), 0):
                    out.append(self._route_cut(r))
        return out

    def fractional_cuts(self, x: np.ndarray, limit: int = 50, min_cut: bool = True) -> list[Row]:
        """Subtour (and, for small sets, budget) cuts violated by a fractional ``x``.

        ``min_cut=False`` skips the maximum flows (components of the support graph only).
        """
        n, d = self.instance.n_nodes, self.depot
        w = np.concatenate([x[self.x], x[self.xd] + 2 * x[self.y]])
        i = np.concatenate([self.ea, np.full(len(self.sites), d)])
        j = np.concatenate([self.eb, self.sites])
        keep = w > 1e-6
        i, j, w = i[keep], j[keep], w[keep]
        label = cuts.components(n, i, j)
        sets = [np.flatnonzero(label == lab) for lab in np.unique(label) if lab != label[d]]
        if not sets and min_cut:
            sets = cuts.depot_min_cuts(n, i, j, w, d, self.sites, 2.0 - 1e-4, limit=limit)
        out = []
        for S in sets:
            row = self.boundary(S, 2.0)
            if self.bounded and len(S) <= cuts.HELD_KARP_MAX and self.needs_two_robots(S):
                row = self.boundary(S, 4.0, name="budget")
            if row.violation(x) > 1e-4:
                out.append(row)
        if self.bounded:
            out += self._fractional_budget_cuts(x, i, j, w, limit)
        out += self.blossom_cuts(x, limit)
        return out[:limit]

    def blossom_cuts(self, x: np.ndarray, limit: int = 50) -> list[Row]:
        """Blossom (2-matching) inequalities violated by a fractional ``x``.

        A handle ``H`` (sites, perhaps with the depot) and an odd set ``T`` of teeth, edges
        leaving ``H``: half the sum of the degree rows of ``H`` (site ``= 2``, depot
        ``<= 2m``) and half the bounds ``x[e] <= 1`` of the teeth (``xd[j] + y[j] <= 1`` for an
        edge to the depot), every coefficient rounded down. Without the depot in ``H`` this is
        ``x(E(H)) + y(H) + x(T) <= |H| + (|T| - 1) / 2``. A Chvátal-Gomory cut of the degree
        rows, so it holds with and without budgets. Handles are the components of the
        fractional edges (the odd-component heuristic of Padberg and Hong, 1980); the teeth of
        a handle are its heaviest leaving edges, as many (odd) as make the cut most violated.
        """
        n, d = self.instance.n_nodes, self.depot
        xe, xd, y = x[self.x], x[self.xd], x[self.y]
        frac_e = (xe > 1e-6) & (xe < 1 - 1e-6)
        frac_d = ((xd > 1e-6) & (xd < 1 - 1e-6)) | ((y > 1e-6) & (y < 1 - 1e-6))
        i = np.concatenate([self.ea[frac_e], np.full(int(frac_d.sum()), d)])
        j = np.concatenate([self.eb[frac_e], self.sites[frac_d]])
        label = cuts.components(n, i, j)
        labels, size = np.unique(label, return_counts=True)
        found = []
        for lab in labels[size >= 2]:
            row = self._blossom_row(label == lab, x)
            if row is not None:
                found.append((row.violation(x), row))
        found.sort(key=lambda vr: -vr[0])
        return [r for _, r in found[:limit]]

    def _blossom_row(self, inside: np.ndarray, x: np.ndarray) -> Row | None:
        """The most violated blossom of handle ``inside`` (a node mask), or ``None``."""
        d = self.depot
        xe, xd = x[self.x], x[self.xd]
        acc = np.zeros(self.model.n_vars)
        ins = inside[self.sites].astype(float)
        # the sum of the degree rows of H
        acc[self.x] = inside[self.ea].astype(float) + inside[self.eb]
        acc[self.xd] = ins + inside[d]
        acc[self.y] = 2 * (ins + inside[d])
        rhs = 2.0 * ins.sum() + (2.0 * self.m if inside[d] else 0.0)
        # the edges leaving H, to other sites and to the depot
        cross = np.flatnonzero(inside[self.ea] ^ inside[self.eb])
        leave_d = np.flatnonzero(inside[self.sites] != inside[d])
        val = np.concatenate([xe[cross], xd[leave_d]])
        if not len(val):
            return None
        order = np.argsort(-val, kind="stable")
        k = np.arange(1, len(val) + 1)
        # each tooth adds its value and costs half a unit of the right-hand side
        score = np.where(k % 2 == 1, np.cumsum(val[order]) - (k - 1) / 2, -np.inf)
        teeth = order[: int(np.argmax(score)) + 1]
        site_teeth = cross[teeth[teeth < len(cross)]]
        depot_teeth = leave_d[teeth[teeth >= len(cross)] - len(cross)]
        acc[self.x[site_teeth]] += 1.0
        acc[self.xd[depot_teeth]] += 1.0
        acc[self.y[depot_teeth]] += 1.0
        rhs += len(teeth)
        coef = np.floor(acc / 2 + 1e-9)
        index = np.flatnonzero(coef)
        row = Row(index, coef[index], -np.inf, float(np.floor(rhs / 2 + 1e-9)), "blossom")
        return row if row.violation(x) > 1e-4 else None

    def _fractional_budget_cuts(self, x, i, j, w, limit) -> list[Row]:
        """``x(δ(S)) >= 4`` for components of the strong edges (weight > 0.5) among sites."""
        n, d = self.instance.n_nodes, self.depot
        strong = (w > 0.5) & (i != d) & (j != d)
        label = cuts.components(n, i[strong], j[strong])
        out = []
        for lab in np.unique(label[self.sites]):
            S = np.flatnonzero(label == lab)
            S = S[S != d]
            if len(S) < 2 or len(S) > cuts.HELD_KARP_MAX:
                continue
            row = self.boundary(S, 4.0, name="budget")
            if row.violation(x) > 1e-4 and self.needs_two_robots(S):
                out.append(row)
            if len(out) >= limit:
                break
        return out

    def routes(self, x: np.ndarray) -> list[list[int]]:
        routes, cycles = self._split(x)
        if cycles:
            raise ValueError("solution has subtours")
        return routes + [[] for _ in range(self.m - len(routes))]

    def encode(self, routes: Sequence[Sequence[int]]) -> np.ndarray | None:
        x = np.zeros(self.model.n_vars)
        d = self.depot
        for r in routes:
            r = [int(v) for v in r]
            if len(r) == 1:
                x[self.yidx[r[0]]] = 1
            elif r:
                tour = [d, *r, d]
                x[self.eidx[tour[:-1], tour[1:]]] = 1
        return x
