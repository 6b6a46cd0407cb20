"""Compiled (numba) kernels of the local search in :mod:`mrta_opt.search.local_search`.

The kernels take their arrays in tuples, built once by
:class:`~mrta_opt.search.local_search.LocalSearch`:

``dat = (cost, length, rc, budget, nbr, allow, sc)``, the instance (read-only)
    ``cost[c]``, ``length[c]``: the ``(n, n)`` cost and length (cost plus service) matrices of
    cost class ``c``; robot ``k`` travels in class ``rc[k]`` (one class, ``cost[None]``, when
    robots travel alike). ``budget[k]``: robot ``k``'s budget limit. ``nbr[u]``: ``u``'s nearest
    sites. ``allow[s, v]``: robots of sensor class ``s`` may serve site ``v``; robot ``k`` is of
    sensor class ``sc[k]``.
``st = (R, L, ro, po, P)``, the routes
    ``R[k, 0..L[k]+1]``: robot ``k``'s closed route by matrix index, the depot at both ends;
    ``L[k]`` its number of sites. ``ro[v]``, ``po[v]``: route and position of site ``v``
    (``ro[v] = -1`` while a ruin step has removed it). ``P[c, 0..3, k, p]``: prefix sums along
    route ``k`` up to position ``p`` *in every cost class* ``c``: cost forward, cost backward
    (arc ``R[p+1] -> R[p]``), length forward, length backward. Backward prefixes price a
    reversed stretch exactly (asymmetric costs), and the classes price a stretch that moves to
    another robot in that robot's costs.
``bk = (dirty, Rs, Ls, Ps)``
    copy-on-write backup of the routes changed since the last :func:`commit`, for undo.
``scr = (B, BP, segs, mv, top)``, scratch
    ``B``, ``BP``: up to two new routes built from segments ``segs`` of the old ones
    (:func:`_build`); ``mv``: the best move found; ``top``: the three costliest routes.
``cfg = (allow_idle, eps, sym)``
    ``sym``: robots travel alike (one cost class) on a symmetric matrix, so that a 2-opt or
    2-opt* move is bounded below by its new edge ``u-v`` minus the two edges it removes at
    ``u`` and ``v`` (:func:`_best_move` skips the moves whose bound cannot win).
``NA``, ``NAs``
    Task types: ``NA[s, k, p]``, how many of ``R[k, 1..p]`` robots of sensor class ``s`` may
    not serve (and its backup); ``None`` when every robot may serve every site.
``tv``
    The makespan objective: the costs of the routes ``top``; ``None`` for min-sum.

``NA`` and ``tv`` are ``None`` or arrays: numba compiles each combination on its own and drops
the code of the features an instance lacks (``if tv is None``), so min-sum on identical robots
runs the code it ran before those features existed.

The objective: for min-sum a move's key is its change of the total cost (Eq. 1); for the
makespan a move is ranked by ``(longest route after it, change of the total)``
lexicographically (the makespan, ties broken by the total), the longest of the routes it leaves
alone read from ``top``/``tv`` in O(1). A move is applied only if its key improves on the
current solution's, so a descent never worsens the objective. Moves pass the best key found so
far as ``(bm, bc)`` (longest, total change) and return it.

The kernels a search calls for long (:func:`perturb_search`, :func:`descend`, the neighbour
lists) release the GIL (``nogil=True``), so that the CLI's progress thread prints meanwhile.

The small helpers and the moves are inlined into their callers (``inline="always"``): numba
passes every array as a dozen scalars, and the moves take many. A cold first call compiles a
combination in some seconds (``cache=True`` stores it on disk).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: move kinds, as stored in ``mv[0]``
INTRA_2OPT, RELOCATE, SWAP, TAILS, TAILS_REV = 1, 2, 3, 4, 5


@njit(cache=True)
def _count(k, R, L, NA, allow):
    """``NA[s, k, p]``: sites of ``R[k, 1..p]`` that sensor class ``s`` may not serve."""
    n = L[k]
    for s in range(NA.shape[0]):
        NA[s, k, 0] = 0
        for p in range(1, n + 1):
            NA[s, k, p] = NA[s, k, p - 1] + (0 if allow[s, R[k, p]] else 1)
        NA[s, k, n + 1] = NA[s, k, n]


@njit(cache=True)
def refresh(k, st, dat, NA):
    """Recompute route ``k``'s prefix sums and the route/position of its sites."""
    R, L, ro, po, P = st
    cost, length = dat[0], dat[1]
    n = L[k]
    for c in range(P.shape[0]):
        P[c, 0, k, 0] = 0.0
        P[c, 1, k, 0] = 0.0
        P[c, 2, k, 0] = 0.0
        P[c, 3, k, 0] = 0.0
        for p in range(n + 1):
            a = R[k, p]
            b = R[k, p + 1]
            P[c, 0, k, p + 1] = P[c, 0, k, p] + cost[c, a, b]
            P[c, 1, k, p + 1] = P[c, 1, k, p] + cost[c, b, a]
            P[c, 2, k, p + 1] = P[c, 2, k, p] + length[c, a, b]
            P[c, 3, k, p + 1] = P[c, 3, k, p] + length[c, b, a]
    if NA is not None:
        _count(k, R, L, NA, dat[5])
    for p in range(1, n + 1):
        ro[R[k, p]] = k
        po[R[k, p]] = p


@njit(cache=True, inline="always")
def _backup(k, st, bk, NA, NAs):
    R, L, P = st[0], st[1], st[4]
    dirty, Rs, Ls, Ps = bk
    if not dirty[k]:
        dirty[k] = True
        Ls[k] = L[k]
        for p in range(L[k] + 2):
            Rs[k, p] = R[k, p]
        for c in range(P.shape[0]):
            for f in range(4):
                for p in range(L[k] + 2):
                    Ps[c, f, k, p] = P[c, f, k, p]
        if NA is not None and NAs is not None:
            for s in range(NA.shape[0]):
                for p in range(L[k] + 2):
                    NAs[s, k, p] = NA[s, k, p]


@njit(cache=True, inline="always")
def _seg(segs, h, s, r, a, b, rev):
    segs[h, s, 0] = r
    segs[h, s, 1] = a
    segs[h, s, 2] = b
    segs[h, s, 3] = rev


@njit(cache=True, inline="always")
def _build(h, nseg, depot, st, dat, scr):
    """Scratch route ``h`` (``B[h]``, ``BP[h]``) as the depot, the ``nseg`` segments
    ``segs[h, s] = (route, a, b, reversed)`` (positions ``a..b`` of a route; route ``-1``: the
    single site ``a``), and the depot, priced in every cost class. Prefix sums inside a segment
    come from its route's own, so only the junction arcs read the cost matrix (which is the
    slow part on a large matrix). Returns the number of sites."""
    R, P = st[0], st[4]
    cost, length = dat[0], dat[1]
    B, BP, segs = scr[0], scr[1], scr[2]
    pos = 0
    for c in range(P.shape[0]):
        pos = 0
        B[h, 0] = depot
        for f in range(4):
            BP[h, c, f, 0] = 0.0
        prev = depot
        for s in range(nseg):
            r, a, b, rev = segs[h, s, 0], segs[h, s, 1], segs[h, s, 2], segs[h, s, 3]
            if r >= 0 and b < a:
                continue
            if r < 0:
                first = a
            elif rev:
                first = R[r, b]
            else:
                first = R[r, a]
            pos += 1
            B[h, pos] = first
            BP[h, c, 0, pos] = BP[h, c, 0, pos - 1] + cost[c, prev, first]
            BP[h, c, 1, pos] = BP[h, c, 1, pos - 1] + cost[c, first, prev]
            BP[h, c, 2, pos] = BP[h, c, 2, pos - 1] + length[c, prev, first]
            BP[h, c, 3, pos] = BP[h, c, 3, pos - 1] + length[c, first, prev]
            if r < 0:
                prev = first
                continue
            c0, c1 = BP[h, c, 0, pos], BP[h, c, 1, pos]
            c2, c3 = BP[h, c, 2, pos], BP[h, c, 3, pos]
            if rev == 0:
                for p in range(a + 1, b + 1):
                    pos += 1
                    B[h, pos] = R[r, p]
                    BP[h, c, 0, pos] = c0 + (P[c, 0, r, p] - P[c, 0, r, a])
                    BP[h, c, 1, pos] = c1 + (P[c, 1, r, p] - P[c, 1, r, a])
                    BP[h, c, 2, pos] = c2 + (P[c, 2, r, p] - P[c, 2, r, a])
                    BP[h, c, 3, pos] = c3 + (P[c, 3, r, p] - P[c, 3, r, a])
                prev = R[r, b]
            else:  # arc R[p+1] -> R[p] costs P[1][p+1] - P[1][p]; backward, P[0][p+1] - P[0][p]
                for p in range(b - 1, a - 1, -1):
                    pos += 1
                    B[h, pos] = R[r, p]
                    BP[h, c, 0, pos] = c0 + (P[c, 1, r, b] - P[c, 1, r, p])
                    BP[h, c, 1, pos] = c1 + (P[c, 0, r, b] - P[c, 0, r, p])
                    BP[h, c, 2, pos] = c2 + (P[c, 3, r, b] - P[c, 3, r, p])
                    BP[h, c, 3, pos] = c3 + (P[c, 2, r, b] - P[c, 2, r, p])
                prev = R[r, a]
        pos += 1
        B[h, pos] = depot
        BP[h, c, 0, pos] = BP[h, c, 0, pos - 1] + cost[c, prev, depot]
        BP[h, c, 1, pos] = BP[h, c, 1, pos - 1] + cost[c, depot, prev]
        BP[h, c, 2, pos] = BP[h, c, 2, pos - 1] + length[c, prev, depot]
        BP[h, c, 3, pos] = BP[h, c, 3, pos - 1] + length[c, depot, prev]
    return pos - 1


@njit(cache=True, inline="always")
def _write(h, k, nb, st, dat, bk, scr, NA, NAs):
    """Make scratch route ``h`` robot ``k``'s route (backing the old one up first)."""
    _backup(k, st, bk, NA, NAs)
    R, L, ro, po, P = st
    B, BP = scr[0], scr[1]
    for p in range(nb + 2):
        R[k, p] = B[h, p]
    for c in range(P.shape[0]):
        for f in range(4):
            for p in range(nb + 2):
                P[c, f, k, p] = BP[h, c, f, p]
    L[k] = nb
    if NA is not None:
        _count(k, R, L, NA, dat[5])
    for p in range(1, nb + 1):
        ro[R[k, p]] = k
        po[R[k, p]] = p


@njit(cache=True)
def commit(dirty):
    """Forget the backup: the current routes become the state an undo returns to."""
    dirty[:] = False


@njit(cache=True)
def undo(st, bk, NA, NAs):
    """Return every route changed since the last :func:`commit` to its backup."""
    R, L, ro, po, P = st
    dirty, Rs, Ls, Ps = bk
    for k in range(L.shape[0]):
        if dirty[k]:
            L[k] = Ls[k]
            for p in range(L[k] + 2):
                R[k, p] = Rs[k, p]
            for c in range(P.shape[0]):
                for f in range(4):
                    for p in range(L[k] + 2):
                        P[c, f, k, p] = Ps[c, f, k, p]
            if NA is not None and NAs is not None:
                for s in range(NA.shape[0]):
                    for p in range(L[k] + 2):
                        NA[s, k, p] = NAs[s, k, p]
            for p in range(1, L[k] + 1):
                ro[R[k, p]] = k
                po[R[k, p]] = p
            dirty[k] = False


@njit(cache=True, inline="always")
def _fits(new_len, k, budget, P, L, rc):
    # within budget, or no longer than now (so a start over budget is never made worse)
    # ``budget`` holds the budget limits (Instance.budget_limits): the tolerance is in them
    return new_len <= budget[k] or new_len <= P[rc[k], 2, k, L[k] + 1]


@njit(cache=True, inline="always")
def _own(k, P, L, rc):
    """Route ``k``'s cost in its robot's own costs."""
    return P[rc[k], 0, k, L[k] + 1]


@njit(cache=True)
def top3(st, rc, top, tv):
    """The three costliest routes (``top``, ``-1``-padded) and their costs (``tv``)."""
    L, P = st[1], st[4]
    for t in range(3):
        top[t] = -1
        tv[t] = 0.0
    for k in range(L.shape[0]):
        v = P[rc[k], 0, k, L[k] + 1]
        t = 3
        while t > 0 and (top[t - 1] < 0 or v > tv[t - 1]):
            t -= 1
        if t < 3:
            for j in range(2, t, -1):
                top[j] = top[j - 1]
                tv[j] = tv[j - 1]
            top[t] = k
            tv[t] = v


@njit(cache=True, inline="always")
def _others(r1, r2, top, tv):
    """The costliest route other than ``r1`` and ``r2`` (``0.0`` if none)."""
    for t in range(3):
        if top[t] >= 0 and top[t] != r1 and top[t] != r2:
            return tv[t]
    return 0.0


@njit(cache=True, inline="always")
def _improves(tv, dc, nm, bm, bc, tol):
    """Whether a move (total change ``dc``, longest route after it ``nm``) beats the key
    ``(bm, bc)``: ``dc < bc`` for min-sum (``tv`` None); lexicographically smaller ``(nm, dc)``
    for the makespan."""
    if tv is None:
        return dc < bc
    if nm < bm - tol:
        return True
    return nm <= bm and dc < bc


@njit(cache=True, inline="always")
def _two_opt(k, i, j, bm, bc, R, L, P, cost, length, rc, budget, eps, mv, top, tv):
    """Reverse ``R[k, i+1..j]``: arcs ``R[i] -> R[j]`` and ``R[i+1] -> R[j+1]``."""
    g = rc[k]
    a, b, c, d = R[k, i], R[k, i + 1], R[k, j], R[k, j + 1]
    dc = (
        cost[g, a, c]
        + cost[g, b, d]
        - (P[g, 0, k, i + 1] - P[g, 0, k, i])  # existing arcs from the prefix sums: no matrix read
        - (P[g, 0, k, j + 1] - P[g, 0, k, j])
        + (P[g, 1, k, j] - P[g, 1, k, i + 1])
        - (P[g, 0, k, j] - P[g, 0, k, i + 1])
    )
    nm = 0.0
    if tv is not None:
        nm = max(P[g, 0, k, L[k] + 1] + dc, _others(k, k, top, tv))
    if _improves(tv, dc, nm, bm, bc, eps):
        dl = (
            length[g, a, c]
            + length[g, b, d]
            - (P[g, 2, k, i + 1] - P[g, 2, k, i])
            - (P[g, 2, k, j + 1] - P[g, 2, k, j])
            + (P[g, 3, k, j] - P[g, 3, k, i + 1])
            - (P[g, 2, k, j] - P[g, 2, k, i + 1])
        )
        if _fits(P[g, 2, k, L[k] + 1] + dl, k, budget, P, L, rc):
            mv[0] = INTRA_2OPT
            mv[1] = k
            mv[2] = i
            mv[3] = j
            return nm, dc
    return bm, bc


# fmt: off
@njit(cache=True, inline="always")
def _tails(r1, p1, r2, p2, bm, bc, R, L, P, NA, cost, length, rc, budget, sc, allow_idle, eps,
           mv, top, tv):
    """Tails exchange: ``r1 = R1[..p1] + R2[p2..]``, ``r2 = R2[..p2-1] + R1[p1+1..]`` (arcs
    ``R1[p1] -> R2[p2]`` and ``R2[p2-1] -> R1[p1+1]``); ``0 <= p1 <= L1``, ``1 <= p2 <= L2+1``.
    Each tail is priced in the costs of the robot that takes it."""
    e1, e2 = L[r1] + 1, L[r2] + 1
    n1 = p1 + (L[r2] - p2 + 1)
    n2 = (p2 - 1) + (L[r1] - p1)
    if not allow_idle and (n1 < 1 or n2 < 1):
        return bm, bc
    g1, g2 = rc[r1], rc[r2]
    u, v, q, s = R[r1, p1], R[r2, p2], R[r2, p2 - 1], R[r1, p1 + 1]
    c1 = P[g1, 0, r1, p1] + cost[g1, u, v] + P[g1, 0, r2, e2] - P[g1, 0, r2, p2]
    c2 = P[g2, 0, r2, p2 - 1] + cost[g2, q, s] + P[g2, 0, r1, e1] - P[g2, 0, r1, p1 + 1]
    dc = c1 + c2 - P[g1, 0, r1, e1] - P[g2, 0, r2, e2]
    nm = 0.0
    if tv is not None:
        nm = max(max(c1, c2), _others(r1, r2, top, tv))
    if _improves(tv, dc, nm, bm, bc, eps):
        if NA is not None and (NA[sc[r1], r2, e2] - NA[sc[r1], r2, p2 - 1] > 0
                               or NA[sc[r2], r1, e1] - NA[sc[r2], r1, p1] > 0):
            return bm, bc
        l1 = P[g1, 2, r1, p1] + length[g1, u, v] + P[g1, 2, r2, e2] - P[g1, 2, r2, p2]
        l2 = P[g2, 2, r2, p2 - 1] + length[g2, q, s] + P[g2, 2, r1, e1] - P[g2, 2, r1, p1 + 1]
        if _fits(l1, r1, budget, P, L, rc) and _fits(l2, r2, budget, P, L, rc):
            mv[0] = TAILS
            mv[1] = r1
            mv[2] = p1
            mv[3] = r2
            mv[4] = p2
            return nm, dc
    return bm, bc


@njit(cache=True, inline="always")
def _tails_rev(r1, p1, r2, p2, bm, bc, R, L, P, NA, cost, length, rc, budget, sc, allow_idle,
               eps, mv, top, tv):
    """``r1 = R1[..p1] + reversed R2[..p2]``, ``r2 = reversed R1[p1+1..] + R2[p2+1..]`` (arcs
    ``R1[p1] -> R2[p2]`` and ``R1[p1+1] -> R2[p2+1]``); ``0 <= p1 <= L1``, ``0 <= p2 <= L2``."""
    if p1 < 0 or p2 < 0:
        return bm, bc
    e1, e2 = L[r1] + 1, L[r2] + 1
    n1 = p1 + p2
    n2 = (L[r1] - p1) + (L[r2] - p2)
    if not allow_idle and (n1 < 1 or n2 < 1):
        return bm, bc
    g1, g2 = rc[r1], rc[r2]
    u, v, s, y = R[r1, p1], R[r2, p2], R[r1, p1 + 1], R[r2, p2 + 1]
    c1 = P[g1, 0, r1, p1] + cost[g1, u, v] + P[g1, 1, r2, p2]
    c2 = P[g2, 1, r1, e1] - P[g2, 1, r1, p1 + 1] + cost[g2, s, y] + P[g2, 0, r2, e2] - P[g2, 0, r2, p2 + 1]  # noqa: E501
    dc = c1 + c2 - P[g1, 0, r1, e1] - P[g2, 0, r2, e2]
    nm = 0.0
    if tv is not None:
        nm = max(max(c1, c2), _others(r1, r2, top, tv))
    if _improves(tv, dc, nm, bm, bc, eps):
        if NA is not None and (NA[sc[r1], r2, p2] > 0
                               or NA[sc[r2], r1, e1] - NA[sc[r2], r1, p1] > 0):
            return bm, bc
        l1 = P[g1, 2, r1, p1] + length[g1, u, v] + P[g1, 3, r2, p2]
        l2 = P[g2, 3, r1, e1] - P[g2, 3, r1, p1 + 1] + length[g2, s, y] + P[g2, 2, r2, e2] - P[g2, 2, r2, p2 + 1]  # noqa: E501
        if _fits(l1, r1, budget, P, L, rc) and _fits(l2, r2, budget, P, L, rc):
            mv[0] = TAILS_REV
            mv[1] = r1
            mv[2] = p1
            mv[3] = r2
            mv[4] = p2
            return nm, dc
    return bm, bc


@njit(cache=True)
def _best_move(u, bm, bc, R, L, ro, po, P, NA, cost, length, rc, budget, nbr, allow, sc,
               allow_idle, eps, sym, mv, top, tv):
    """Best improving move that creates an arc next to ``u`` and one of its neighbours.

    Starts from the key ``(bm, bc)`` a move must beat; writes the best move into ``mv``
    (``mv[0]`` stays as it was if none beats it) and returns its key. For min-sum with ``sym``
    the 2-opt and 2-opt* moves whose lower bound (below) is no better than ``bc`` by ``eps`` are
    not priced: they could not beat it, so the move found is the same (a paper-size round of
    ruin-and-recreate took 107 us against 156 us, docs/PERFORMANCE.md).
    """
    ru = ro[u]
    pu = po[u]
    Lu = L[ru]
    end_u = Lu + 1
    gu = rc[ru]
    # with one symmetric (non-negative) cost matrix, a 2-opt or 2-opt* move that adds u-v and
    # one more edge and removes the edge at u on one side (before: bu, after: au) and the one at
    # v on one side changes the total by at least c(u, v) minus those two: a move whose bound
    # cannot beat bc is not evaluated (the same moves are found, faster)
    prune = tv is None and sym
    bu = au = bv = av = cuv = 0.0
    if prune:
        bu = P[0, 0, ru, pu] - P[0, 0, ru, pu - 1]
        au = P[0, 0, ru, pu + 1] - P[0, 0, ru, pu]
    for t in range(nbr.shape[1]):
        v = nbr[u, t]
        if v < 0 or ro[v] < 0:
            continue
        rv = ro[v]
        pv = po[v]
        Lv = L[rv]
        end_v = Lv + 1
        gv = rc[rv]
        if prune:
            bv = P[0, 0, rv, pv] - P[0, 0, rv, pv - 1]
            av = P[0, 0, rv, pv + 1] - P[0, 0, rv, pv]
            cuv = cost[0, u, v] - eps
        if ru == rv:
            # intra-route 2-opt creating the edge u-v: reverse R[pu+1..pv] (arc u -> v) or
            # R[pv..pu-1] (arc v -> u)
            if pv >= pu + 2:
                if not prune or cuv - au - av < bc:
                    bm, bc = _two_opt(ru, pu, pv, bm, bc, R, L, P, cost, length, rc, budget, eps,
                                      mv, top, tv)
            elif pu >= pv + 2:
                if not prune or cuv - bu - bv < bc:
                    bm, bc = _two_opt(ru, pv - 1, pu - 1, bm, bc, R, L, P, cost, length, rc,
                                      budget, eps, mv, top, tv)
        else:
            # swap u with the site before or after v, so that u becomes v's neighbour
            for side in range(2):
                pw = pv - 1 if side == 0 else pv + 1
                if pw < 1 or pw > Lv:
                    continue
                w = R[rv, pw]
                a, b = R[ru, pu - 1], R[ru, pu + 1]
                x, y = R[rv, pw - 1], R[rv, pw + 1]
                d1 = cost[gu, a, w] + cost[gu, w, b] - (P[gu, 0, ru, pu + 1] - P[gu, 0, ru, pu - 1])
                d2 = cost[gv, x, u] + cost[gv, u, y] - (P[gv, 0, rv, pw + 1] - P[gv, 0, rv, pw - 1])
                nm = 0.0
                if tv is not None:
                    nm = max(max(_own(ru, P, L, rc) + d1, _own(rv, P, L, rc) + d2),
                             _others(ru, rv, top, tv))
                if _improves(tv, d1 + d2, nm, bm, bc, eps):
                    if NA is not None and not (allow[sc[rv], u] and allow[sc[ru], w]):
                        continue
                    l1 = P[gu, 2, ru, end_u] + length[gu, a, w] + length[gu, w, b]
                    l1 -= P[gu, 2, ru, pu + 1] - P[gu, 2, ru, pu - 1]
                    l2 = P[gv, 2, rv, end_v] + length[gv, x, u] + length[gv, u, y]
                    l2 -= P[gv, 2, rv, pw + 1] - P[gv, 2, rv, pw - 1]
                    if _fits(l1, ru, budget, P, L, rc) and _fits(l2, rv, budget, P, L, rc):
                        bm, bc = nm, d1 + d2
                        mv[0] = SWAP
                        mv[1] = u
                        mv[2] = w
            # 2-opt*: tails exchange creating arc u -> v or v -> u; with reversal, the edge
            # u-v joining heads (and the two tails) or joining tails (and the two heads)
            if not prune or cuv - au - bv < bc:  # removes u -> after u, before v -> v
                bm, bc = _tails(ru, pu, rv, pv, bm, bc, R, L, P, NA, cost, length, rc, budget,
                                sc, allow_idle, eps, mv, top, tv)
            if not prune or cuv - bu - av < bc:
                bm, bc = _tails(rv, pv, ru, pu, bm, bc, R, L, P, NA, cost, length, rc, budget,
                                sc, allow_idle, eps, mv, top, tv)
            if not prune or cuv - au - av < bc:
                bm, bc = _tails_rev(ru, pu, rv, pv, bm, bc, R, L, P, NA, cost, length, rc,
                                    budget, sc, allow_idle, eps, mv, top, tv)
            if not prune or cuv - bu - bv < bc:
                bm, bc = _tails_rev(ru, pu - 1, rv, pv - 1, bm, bc, R, L, P, NA, cost, length,
                                    rc, budget, sc, allow_idle, eps, mv, top, tv)
        # relocate / or-opt: the segment of 1-3 sites starting at u goes next to v
        for seg in range(1, 4):
            pe = pu + seg - 1
            if pe > Lu:
                break
            if ru == rv and pu <= pv <= pe:
                break
            if ru != rv and Lu - seg < 1 and not allow_idle:
                break
            if NA is not None and ru != rv and NA[sc[rv], ru, pe] - NA[sc[rv], ru, pu - 1] > 0:
                break  # a site of the segment that v's robot may not serve
            a, b = R[ru, pu - 1], R[ru, pe + 1]
            s0, se = u, R[ru, pe]
            # the segment's inner arcs in the receiving robot's costs
            inner_f = P[gv, 0, ru, pe] - P[gv, 0, ru, pu]
            inner_r = P[gv, 1, ru, pe] - P[gv, 1, ru, pu]
            rem_c = cost[gu, a, b] - (P[gu, 0, ru, pe + 1] - P[gu, 0, ru, pu - 1])
            rem_l = length[gu, a, b] - (P[gu, 2, ru, pe + 1] - P[gu, 2, ru, pu - 1])
            for side in range(2):
                q = pv - 1 if side == 0 else pv  # insert between R[rv, q] and R[rv, q + 1]
                if ru == rv and pu - 1 <= q <= pe:
                    continue
                x, y = R[rv, q], R[rv, q + 1]
                cxy = P[gv, 0, rv, q + 1] - P[gv, 0, rv, q]
                lxy = P[gv, 2, rv, q + 1] - P[gv, 2, rv, q]
                for rev in range(2):
                    if rev == 0:
                        ins_c = cost[gv, x, s0] + inner_f + cost[gv, se, y] - cxy
                    else:
                        ins_c = cost[gv, x, se] + inner_r + cost[gv, s0, y] - cxy
                    dc = rem_c + ins_c
                    nm = 0.0
                    if tv is not None:
                        if ru == rv:
                            nm = max(_own(ru, P, L, rc) + dc, _others(ru, ru, top, tv))
                        else:
                            nm = max(max(_own(ru, P, L, rc) + rem_c, _own(rv, P, L, rc) + ins_c),
                                     _others(ru, rv, top, tv))
                    if not _improves(tv, dc, nm, bm, bc, eps):
                        continue
                    if rev == 0:
                        ins_l = length[gv, x, s0] + (P[gv, 2, ru, pe] - P[gv, 2, ru, pu]) + length[gv, se, y] - lxy  # noqa: E501
                    else:
                        ins_l = length[gv, x, se] + (P[gv, 3, ru, pe] - P[gv, 3, ru, pu]) + length[gv, s0, y] - lxy  # noqa: E501
                    if ru == rv:
                        ok = _fits(P[gu, 2, ru, end_u] + rem_l + ins_l, ru, budget, P, L, rc)
                    else:
                        ok = _fits(P[gu, 2, ru, end_u] + rem_l, ru, budget, P, L, rc) and _fits(
                            P[gv, 2, rv, end_v] + ins_l, rv, budget, P, L, rc
                        )
                    if ok:
                        bm, bc = nm, dc
                        mv[0] = RELOCATE
                        mv[1] = ru
                        mv[2] = pu
                        mv[3] = seg
                        mv[4] = rv
                        mv[5] = q
                        mv[6] = rev
    if tv is not None:  # makespan: a robot left idle may take the segment (no neighbour there)
        for e in range(L.shape[0]):
            if L[e] == 0 and e != ru:
                bm, bc = _to_empty(u, e, bm, bc, R, L, ro, po, P, NA, cost, length, rc, budget,
                                   sc, allow_idle, eps, mv, top, tv)
    return bm, bc


@njit(cache=True, inline="always")
def _to_empty(u, e, bm, bc, R, L, ro, po, P, NA, cost, length, rc, budget, sc, allow_idle, eps,
              mv, top, tv):
    """Relocate the segment of 1-3 sites starting at ``u`` into the empty route ``e`` (the
    makespan only: neighbour lists never point into an empty route)."""
    ru, pu = ro[u], po[u]
    Lu = L[ru]
    gu, ge = rc[ru], rc[e]
    depot = R[e, 0]
    for seg in range(1, 4):
        pe = pu + seg - 1
        if pe > Lu or (Lu - seg < 1 and not allow_idle):
            break
        if NA is not None and NA[sc[e], ru, pe] - NA[sc[e], ru, pu - 1] > 0:
            break
        a, b = R[ru, pu - 1], R[ru, pe + 1]
        se = R[ru, pe]
        rem_c = cost[gu, a, b] - (P[gu, 0, ru, pe + 1] - P[gu, 0, ru, pu - 1])
        rem_l = length[gu, a, b] - (P[gu, 2, ru, pe + 1] - P[gu, 2, ru, pu - 1])
        for rev in range(2):
            first, last = (u, se) if rev == 0 else (se, u)
            f = 0 if rev == 0 else 1
            new_c = cost[ge, depot, first] + (P[ge, f, ru, pe] - P[ge, f, ru, pu]) + cost[ge, last, depot]  # noqa: E501
            new_l = length[ge, depot, first] + (P[ge, 2 + f, ru, pe] - P[ge, 2 + f, ru, pu]) + length[ge, last, depot]  # noqa: E501
            dc = rem_c + new_c
            nm = max(max(_own(ru, P, L, rc) + rem_c, new_c), _others(ru, e, top, tv))
            if not _improves(tv, dc, nm, bm, bc, eps):
                continue
            if _fits(P[gu, 2, ru, Lu + 1] + rem_l, ru, budget, P, L, rc) and _fits(
                new_l, e, budget, P, L, rc
            ):
                bm, bc = nm, dc
                mv[0] = RELOCATE
                mv[1] = ru
                mv[2] = pu
                mv[3] = seg
                mv[4] = e
                mv[5] = 0
                mv[6] = rev
    return bm, bc
# fmt: on


@njit(cache=True, inline="always")
def _push(v, active, queue, qs):
    """Flag site ``v`` for a look and queue it (FIFO ring of size n + 1; each site once)."""
    if not active[v]:
        active[v] = True
        queue[qs[1]] = v
        qs[1] = (qs[1] + 1) % queue.shape[0]


@njit(cache=True, inline="always")
def _pop(active, queue, qs):
    v = queue[qs[0]]
    qs[0] = (qs[0] + 1) % queue.shape[0]
    active[v] = False
    return v


@njit(cache=True)
def drain(active, queue, qs):
    while qs[0] != qs[1]:
        _pop(active, queue, qs)


@njit(cache=True, inline="always")
def _activate_around(k, p, R, L, active, queue, qs):
    for d in range(-1, 2):
        q = p + d
        if 1 <= q <= L[k]:
            _push(R[k, q], active, queue, qs)


@njit(cache=True)
def _apply(st, dat, bk, scr, qu, NA, NAs):
    R, L, ro, po = st[0], st[1], st[2], st[3]
    segs, mv = scr[2], scr[3]
    active, queue, qs = qu
    kind = mv[0]
    two = True
    n0 = n1 = 0
    r1 = r2 = 0
    if kind == INTRA_2OPT:
        k, i, j = mv[1], mv[2], mv[3]
        _activate_around(k, i, R, L, active, queue, qs)
        _activate_around(k, j + 1, R, L, active, queue, qs)
        _seg(segs, 0, 0, k, 1, i, 0)
        _seg(segs, 0, 1, k, i + 1, j, 1)
        _seg(segs, 0, 2, k, j + 1, L[k], 0)
        n0, r1, two = 3, k, False
    elif kind == SWAP:
        u, w = mv[1], mv[2]
        r1, pu, r2, pw = ro[u], po[u], ro[w], po[w]
        _activate_around(r1, pu, R, L, active, queue, qs)
        _activate_around(r2, pw, R, L, active, queue, qs)
        _seg(segs, 0, 0, r1, 1, pu - 1, 0)
        _seg(segs, 0, 1, -1, w, w, 0)
        _seg(segs, 0, 2, r1, pu + 1, L[r1], 0)
        _seg(segs, 1, 0, r2, 1, pw - 1, 0)
        _seg(segs, 1, 1, -1, u, u, 0)
        _seg(segs, 1, 2, r2, pw + 1, L[r2], 0)
        n0, n1 = 3, 3
    elif kind == TAILS or kind == TAILS_REV:
        r1, p1, r2, p2 = mv[1], mv[2], mv[3], mv[4]
        _activate_around(r1, p1, R, L, active, queue, qs)
        _activate_around(r1, p1 + 1, R, L, active, queue, qs)
        _activate_around(r2, p2, R, L, active, queue, qs)
        _activate_around(r2, p2 + 1, R, L, active, queue, qs)
        _seg(segs, 0, 0, r1, 1, p1, 0)
        if kind == TAILS:
            _seg(segs, 0, 1, r2, p2, L[r2], 0)
            _seg(segs, 1, 0, r2, 1, p2 - 1, 0)
            _seg(segs, 1, 1, r1, p1 + 1, L[r1], 0)
        else:
            _seg(segs, 0, 1, r2, 1, p2, 1)
            _seg(segs, 1, 0, r1, p1 + 1, L[r1], 1)
            _seg(segs, 1, 1, r2, p2 + 1, L[r2], 0)
        n0, n1 = 2, 2
    else:  # RELOCATE
        r1, p, seg, r2, q, rev = mv[1], mv[2], mv[3], mv[4], mv[5], mv[6]
        pe = p + seg - 1
        _activate_around(r1, p - 1, R, L, active, queue, qs)
        _activate_around(r1, pe + 1, R, L, active, queue, qs)
        _activate_around(r2, q, R, L, active, queue, qs)
        _activate_around(r2, q + 1, R, L, active, queue, qs)
        _push(R[r1, p], active, queue, qs)
        _push(R[r1, pe], active, queue, qs)
        if r1 == r2:
            if q < p:
                _seg(segs, 0, 0, r1, 1, q, 0)
                _seg(segs, 0, 1, r1, p, pe, rev)
                _seg(segs, 0, 2, r1, q + 1, p - 1, 0)
                _seg(segs, 0, 3, r1, pe + 1, L[r1], 0)
            else:
                _seg(segs, 0, 0, r1, 1, p - 1, 0)
                _seg(segs, 0, 1, r1, pe + 1, q, 0)
                _seg(segs, 0, 2, r1, p, pe, rev)
                _seg(segs, 0, 3, r1, q + 1, L[r1], 0)
            n0, two = 4, False
        else:
            _seg(segs, 0, 0, r1, 1, p - 1, 0)
            _seg(segs, 0, 1, r1, pe + 1, L[r1], 0)
            _seg(segs, 1, 0, r2, 1, q, 0)
            _seg(segs, 1, 1, r1, p, pe, rev)
            _seg(segs, 1, 2, r2, q + 1, L[r2], 0)
            n0, n1 = 2, 3
    depot = R[r1, 0]
    nb0 = _build(0, n0, depot, st, dat, scr)
    if two:  # build both before writing either: each reads the other's old route
        nb1 = _build(1, n1, depot, st, dat, scr)
        _write(0, r1, nb0, st, dat, bk, scr, NA, NAs)
        _write(1, r2, nb1, st, dat, bk, scr, NA, NAs)
    else:
        _write(0, r1, nb0, st, dat, bk, scr, NA, NAs)


# fmt: off
@njit(cache=True, nogil=True)
def descend(st, dat, cfg, qu, bk, scr, NA, NAs, tv, max_moves):
    """Apply each queued site's best improving move until the queue is empty; returns the count.

    Only queued sites are examined; every applied move queues the sites next to the arcs it
    changed (don't-look bits), so a descent after a small change costs little. For the
    makespan (``tv`` not None), whether a move on the longest route improves depends on the
    other routes, so when the queue runs dry after some move, the longest route's sites are
    queued once more.
    """
    R, L, ro, po, P = st
    cost, length, rc, budget, nbr, allow, sc = dat
    allow_idle, eps, sym = cfg
    mv, top = scr[3], scr[4]
    active, queue, qs = qu
    moves = 0
    since = 1  # moves since the longest route's sites were last queued
    if tv is not None:
        top3(st, rc, top, tv)
    while moves < max_moves:
        if qs[0] == qs[1]:
            if tv is not None and since > 0 and top[0] >= 0:
                since = 0
                k = top[0]
                for p in range(1, L[k] + 1):
                    _push(R[k, p], active, queue, qs)
                continue
            break
        u = _pop(active, queue, qs)
        if ro[u] < 0:
            continue
        mv[0] = 0
        if tv is None:
            bm, bc = 0.0, 0.0
        else:
            bm, bc = tv[0], -eps
        bm, bc = _best_move(u, bm, bc, R, L, ro, po, P, NA, cost, length, rc, budget, nbr, allow,
                            sc, allow_idle, eps, sym, mv, top, tv)
        if mv[0] != 0 and (tv is not None or bc < -eps):
            _apply(st, dat, bk, scr, qu, NA, NAs)
            if tv is not None:
                top3(st, rc, top, tv)
            _push(u, active, queue, qs)
            moves += 1
            since += 1
    return moves


@njit(cache=True, inline="always")
def _insertion(w, k, q, best, bnm, bk, bq, M, R, L, P, NA, cost, length, rc, budget, allow, sc,
               eps, tv):
    """Inserting ``w`` between positions ``q`` and ``q + 1`` of route ``k``, if it beats
    ``(best, bnm)``: for min-sum the cheaper; for the makespan the one whose route stays
    shorter than the longest ``M`` (or lengthens it least), then the cheaper. Only a robot that
    may serve ``w`` takes it."""
    if NA is not None and not allow[sc[k], w]:
        return best, bnm, bk, bq
    g = rc[k]
    x, y = R[k, q], R[k, q + 1]
    dc = cost[g, x, w] + cost[g, w, y] - cost[g, x, y]
    nm = 0.0
    if tv is None:
        better = dc < best
    else:
        nm = max(M, P[g, 0, k, L[k] + 1] + dc)
        better = nm < bnm - eps or (nm <= bnm and dc < best)
    if better:
        dl = length[g, x, w] + length[g, w, y] - length[g, x, y]
        if _fits(P[g, 2, k, L[k] + 1] + dl, k, budget, P, L, rc):
            return dc, nm, k, q
    return best, bnm, bk, bq
# fmt: on


@njit(cache=True)
def _longest(st, rc):
    L, P = st[1], st[4]
    M = 0.0
    for k in range(L.shape[0]):
        M = max(M, P[rc[k], 0, k, L[k] + 1])
    return M


# fmt: off
@njit(cache=True)
def ruin_recreate(st, dat, cfg, qu, bk, scr, NA, NAs, tv, n_remove, out, removed, sites):
    """Remove a random site and its nearest routed neighbours (at most ``n_remove`` sites), then
    reinsert them one by one (in random order, or farthest from the first removed first) at
    their best budget-feasible position next to a neighbour (else next to a neighbour's
    neighbour, else anywhere): the cheapest for min-sum; for the makespan the one that keeps the
    longest route shortest, then the cheapest. For the makespan the first site is drawn from the
    longest route half of the time. Only robots that may serve a site get it. Returns False if
    a site found no feasible position, or if a route ends over its budget and longer than it
    was: with costs off the triangle inequality, removing a site can lengthen a route (the caller
    undoes the step)."""
    R, L, ro, po, P = st
    cost, length, rc, budget, nbr, allow, sc = dat
    allow_idle, eps = cfg[0], cfg[1]
    segs, top = scr[2], scr[4]
    active, queue, qs = qu
    m = L.shape[0]
    before = np.empty(m)  # each route's length: with costs off the triangle inequality a
    for k in range(m):  # route may get longer when sites leave it
        before[k] = P[rc[k], 2, k, L[k] + 1]
    u0 = sites[np.random.randint(sites.shape[0])]  # noqa: NPY002 (numba's generator)
    if tv is not None and np.random.random() < 0.5:  # noqa: NPY002
        top3(st, rc, top, tv)
        k = top[0]
        if k >= 0 and L[k] > 0:
            u0 = R[k, 1 + np.random.randint(L[k])]  # noqa: NPY002
    count = 0
    left = np.empty(m, dtype=np.int64)
    for k in range(m):
        left[k] = L[k]
    for t in range(-1, nbr.shape[1]):
        if count >= n_remove:
            break
        w = u0 if t < 0 else nbr[u0, t]
        if w < 0 or removed[w]:
            continue
        k = ro[w]  # a route may be emptied: _fill_empty gives it a site again
        left[k] -= 1
        removed[w] = True
        out[count] = w
        count += 1
    for k in range(m):
        if left[k] == L[k]:
            continue
        nseg, start = 0, 1
        for p in range(1, L[k] + 2):
            if p == L[k] + 1 or removed[R[k, p]]:
                if p > start:
                    _seg(segs, 0, nseg, k, start, p - 1, 0)
                    nseg += 1
                start = p + 1
                if p <= L[k]:
                    _activate_around(k, p - 1, R, L, active, queue, qs)
                    _activate_around(k, p + 1, R, L, active, queue, qs)
        nb = _build(0, nseg, R[k, 0], st, dat, scr)
        _write(0, k, nb, st, dat, bk, scr, NA, NAs)
    for t in range(count):
        ro[out[t]] = -1
    if np.random.random() < 0.5:  # noqa: NPY002 (numba's generator)
        for t in range(count - 1, 0, -1):  # random order of reinsertion
            j = np.random.randint(t + 1)  # noqa: NPY002
            out[t], out[j] = out[j], out[t]
    else:  # farthest from the centre first: they still have routed neighbours
        for t in range(count // 2):
            out[t], out[count - 1 - t] = out[count - 1 - t], out[t]
    M = 0.0
    if tv is not None:
        M = _longest(st, rc)
    for t in range(count):
        w = out[t]
        best, bnm, bk_, bq = np.inf, np.inf, -1, -1
        for s in range(nbr.shape[1]):
            v = nbr[w, s]
            if v >= 0 and ro[v] >= 0:
                for q in range(po[v] - 1, po[v] + 1):
                    best, bnm, bk_, bq = _insertion(w, ro[v], q, best, bnm, bk_, bq, M, R, L, P,
                                                    NA, cost, length, rc, budget, allow, sc, eps,
                                                    tv)
        if tv is not None:  # makespan: an idle robot may take it (no neighbour there)
            for k in range(m):
                if L[k] == 0:
                    best, bnm, bk_, bq = _insertion(w, k, 0, best, bnm, bk_, bq, M, R, L, P, NA,
                                                    cost, length, rc, budget, allow, sc, eps, tv)
        if bk_ < 0:  # no neighbour routed or fitting: the neighbours' neighbours
            for s in range(nbr.shape[1]):
                z = nbr[w, s]
                if z < 0:
                    continue
                for s2 in range(nbr.shape[1]):
                    v = nbr[z, s2]
                    if v >= 0 and ro[v] >= 0:
                        for q in range(po[v] - 1, po[v] + 1):
                            best, bnm, bk_, bq = _insertion(w, ro[v], q, best, bnm, bk_, bq, M, R,
                                                            L, P, NA, cost, length, rc, budget,
                                                            allow, sc, eps, tv)
        if bk_ < 0:  # still none: every position of every route
            for k in range(m):
                for q in range(L[k] + 1):
                    best, bnm, bk_, bq = _insertion(w, k, q, best, bnm, bk_, bq, M, R, L, P, NA,
                                                    cost, length, rc, budget, allow, sc, eps, tv)
        if bk_ < 0:
            for s2 in range(t, count):  # the caller undoes the routes; unflag the rest
                removed[out[s2]] = False
            return False
        _seg(segs, 0, 0, bk_, 1, bq, 0)
        _seg(segs, 0, 1, -1, w, w, 0)
        _seg(segs, 0, 2, bk_, bq + 1, L[bk_], 0)
        nb = _build(0, 3, R[bk_, 0], st, dat, scr)
        _write(0, bk_, nb, st, dat, bk, scr, NA, NAs)
        removed[w] = False
        _activate_around(bk_, po[w], R, L, active, queue, qs)
        if tv is not None:
            M = max(M, _own(bk_, P, L, rc))
    if not allow_idle and not _fill_empty(st, dat, bk, scr, qu, NA, NAs):
        return False
    for k in range(m):  # over its budget and longer than before: the caller undoes the step
        now = P[rc[k], 2, k, L[k] + 1]
        if now > budget[k] and now > before[k]:
            return False
    return True


@njit(cache=True)
def _fill_empty(st, dat, bk, scr, qu, NA, NAs):
    """Give every empty route one site again (when robots may not idle): the site of another
    route (of two or more sites) that this robot may serve whose move costs least (the round
    trip in this robot's costs minus what its removal saves), within both budgets. A ruin that
    empties a route thus swaps which sites travel alone (a robot serving a single site near the
    depot, as min-sum optima with every robot used often have), a change no move of the descent
    makes. Returns False if some empty route finds no site (the caller undoes the step)."""
    R, L, ro, po, P = st
    cost, length, rc, budget, nbr, allow, sc = dat
    segs = scr[2]
    active, queue, qs = qu
    m = L.shape[0]
    for k in range(m):
        if L[k] > 0:
            continue
        g, x, y = rc[k], R[k, 0], R[k, 1]
        best, bw = np.inf, -1
        for r in range(m):
            if r == k or L[r] < 2:
                continue
            h = rc[r]
            for p in range(1, L[r] + 1):
                w = R[r, p]
                if NA is not None and not allow[sc[k], w]:
                    continue
                a, b = R[r, p - 1], R[r, p + 1]
                saved = cost[h, a, w] + cost[h, w, b] - cost[h, a, b]
                dc = cost[g, x, w] + cost[g, w, y] - saved
                if dc >= best:
                    continue
                cut = length[h, a, w] + length[h, w, b] - length[h, a, b]
                alone = length[g, x, w] + length[g, w, y]
                if _fits(alone, k, budget, P, L, rc) and _fits(
                    P[h, 2, r, L[r] + 1] - cut, r, budget, P, L, rc
                ):
                    best, bw = dc, w
        if bw < 0:
            return False
        r, p = ro[bw], po[bw]
        _seg(segs, 0, 0, r, 1, p - 1, 0)
        _seg(segs, 0, 1, r, p + 1, L[r], 0)
        nb = _build(0, 2, R[r, 0], st, dat, scr)
        _write(0, r, nb, st, dat, bk, scr, NA, NAs)
        _activate_around(r, p - 1, R, L, active, queue, qs)
        _activate_around(r, p, R, L, active, queue, qs)
        _seg(segs, 0, 0, -1, bw, bw, 0)
        nb = _build(0, 1, R[k, 0], st, dat, scr)
        _write(0, k, nb, st, dat, bk, scr, NA, NAs)
        _activate_around(k, 1, R, L, active, queue, qs)
    return True
# fmt: on


@njit(cache=True)
def total_cost(st, rc):
    """The sum of the route costs, each in its robot's own costs."""
    L, P = st[1], st[4]
    s = 0.0
    for k in range(L.shape[0]):
        s += P[rc[k], 0, k, L[k] + 1]
    return s


# fmt: off
@njit(cache=True, nogil=True)
def perturb_search(st, dat, cfg, qu, bk, scr, NA, NAs, tv, n_iter, seed, n_remove, temp_from,
                   temp_to, weight, out, removed, sites, Rb, Lb, bkey, trace):
    """``n_iter`` rounds of ruin-and-recreate + descent, accepted as in simulated annealing
    (temperature falling linearly from ``temp_from`` to ``temp_to``), else undone; the best
    solution is copied into ``Rb``/``Lb`` and its key into ``bkey`` (``(value, total)``).
    Returns the best value; ``trace[i]`` is the best value after round ``i``.

    Min-sum compares totals. The makespan compares ``(longest, total)`` lexicographically; a
    worse round is accepted with the probability of a change ``d longest + weight * d total``.
    ``np.random`` here is numba's own generator, seeded with ``seed``."""
    np.random.seed(seed)  # noqa: NPY002 (numba's generator)
    R, L = st[0], st[1]
    rc = dat[2]
    eps = cfg[1]
    m = L.shape[0]
    dirty = bk[0]
    active, queue, qs = qu
    current = total_cost(st, rc)
    cur_v = current
    if tv is not None:
        cur_v = _longest(st, rc)
    best_v, best_cost = bkey[0], bkey[1]
    for it in range(n_iter):
        commit(dirty)
        ok = ruin_recreate(st, dat, cfg, qu, bk, scr, NA, NAs, tv, n_remove, out, removed, sites)
        accept = False
        if ok:
            # np.int64: a literal argument would compile descend once more, for Literal[int]
            descend(st, dat, cfg, qu, bk, scr, NA, NAs, tv, np.int64(1 << 40))
            new = total_cost(st, rc)
            temp = temp_from + (temp_to - temp_from) * it / max(1, n_iter - 1)
            if tv is None:
                accept = new < current - eps
                if not accept and temp > 0:
                    accept = np.random.random() < np.exp(-(new - current) / temp)  # noqa: NPY002
                if accept:
                    current = new
                    if new < best_cost - eps:
                        best_cost = new
                        best_v = new
                        for k in range(m):
                            Lb[k] = L[k]
                            for p in range(L[k] + 2):
                                Rb[k, p] = R[k, p]
            else:
                new_v = _longest(st, rc)
                accept = new_v < cur_v - eps or (new_v <= cur_v + eps and new < current - eps)
                if not accept and temp > 0:
                    delta = (new_v - cur_v) + weight * (new - current)
                    accept = np.random.random() < np.exp(-delta / temp)  # noqa: NPY002
                if accept:
                    current = new
                    cur_v = new_v
                    if new_v < best_v - eps or (new_v <= best_v and new < best_cost - eps):
                        best_cost = new
                        best_v = new_v
                        for k in range(m):
                            Lb[k] = L[k]
                            for p in range(L[k] + 2):
                                Rb[k, p] = R[k, p]
        if not accept:
            undo(st, bk, NA, NAs)
        drain(active, queue, qs)
        trace[it] = best_v
    commit(dirty)
    bkey[0] = best_v
    bkey[1] = best_cost
    return best_v
# fmt: on


@njit(cache=True, nogil=True)
def nearest_of(cost, rows, cand, k):
    """``(len(rows), k)``: for each node ``rows[i]``, the positions in ``cand`` of its ``k``
    nearest candidates by ``cost[rows[i], cand[j]]`` (itself excluded), nearest first,
    ``-1``-padded."""
    out = np.full((rows.shape[0], k), -1, dtype=np.int64)
    dist = np.empty(k)
    for i in range(rows.shape[0]):
        u = rows[i]
        cnt = 0
        for c in range(cand.shape[0]):
            v = cand[c]
            if v == u:
                continue
            d = cost[u, v]
            if cnt < k:
                j = cnt
                cnt += 1
            elif d < dist[k - 1]:
                j = k - 1
            else:
                continue
            while j > 0 and dist[j - 1] > d:
                dist[j] = dist[j - 1]
                out[i, j] = out[i, j - 1]
                j -= 1
            dist[j] = d
            out[i, j] = c
    return out


@njit(cache=True, nogil=True)
def nearest(cost, cand, k):
    """``k`` nearest candidates (by ``cost[u, v]``) of every node ``u``, ``-1``-padded."""
    out = nearest_of(cost, np.arange(cost.shape[0]), cand, k)
    for u in range(out.shape[0]):
        for j in range(k):
            if out[u, j] >= 0:
                out[u, j] = cand[out[u, j]]
    return out
