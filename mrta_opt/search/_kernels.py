"""Compiled (numba) kernels of the local search in :mod:`mrta_opt.search.local_search`.

The state is a set of flat arrays, shared by every kernel:

``R[k, 0..L[k]+1]``
    robot ``k``'s closed route by matrix index, the depot at both ends (``R[k, 0]``,
    ``R[k, L[k] + 1]``); ``L[k]`` is its number of sites.
``ro[v]``, ``po[v]``
    route and position of site ``v`` (``ro[v] = -1`` while a site is removed by a ruin step).
``P[0..3, k, p]``
    prefix sums along route ``k`` up to position ``p``: cost forward, cost backward (arc
    ``R[p+1] -> R[p]``), length forward, length backward. Backward prefixes price a reversed
    stretch exactly, so asymmetric costs are handled by every move.
``dirty[k]``, ``Rs``, ``Ls``, ``Ps``
    copy-on-write backup of the routes (and their prefix sums) changed since the last
    :func:`commit`, for undo.
``B``, ``BP``, ``segs``
    scratch for building up to two new routes from segments of the old ones (:func:`_build`).

Kept few and small so that a cold first call compiles in seconds (``cache=True`` stores them).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: move kinds, as stored in ``mv[0]``
INTRA_2OPT, RELOCATE, SWAP, TAILS, TAILS_REV = 1, 2, 3, 4, 5


@njit(cache=True)
def refresh(k, R, L, ro, po, P, cost, length):
    """Recompute route ``k``'s prefix sums and the route/position of its sites."""
    n = L[k]
    P[0, k, 0] = 0.0
    P[1, k, 0] = 0.0
    P[2, k, 0] = 0.0
    P[3, k, 0] = 0.0
    for p in range(n + 1):
        a = R[k, p]
        b = R[k, p + 1]
        P[0, k, p + 1] = P[0, k, p] + cost[a, b]
        P[1, k, p + 1] = P[1, k, p] + cost[b, a]
        P[2, k, p + 1] = P[2, k, p] + length[a, b]
        P[3, k, p + 1] = P[3, k, p] + length[b, a]
    for p in range(1, n + 1):
        ro[R[k, p]] = k
        po[R[k, p]] = p


@njit(cache=True)
def _backup(k, R, L, P, dirty, Rs, Ls, Ps):
    if not dirty[k]:
        dirty[k] = True
        Ls[k] = L[k]
        for p in range(L[k] + 2):
            Rs[k, p] = R[k, p]
        for f in range(4):
            for p in range(L[k] + 2):
                Ps[f, k, p] = P[f, k, p]


@njit(cache=True)
def _seg(segs, h, s, r, a, b, rev):
    segs[h, s, 0] = r
    segs[h, s, 1] = a
    segs[h, s, 2] = b
    segs[h, s, 3] = rev


@njit(cache=True)
def _build(h, segs, nseg, depot, R, P, cost, length, B, BP):
    """Scratch route ``h`` (``B[h]``, ``BP[h]``) as the depot, the ``nseg`` segments
    ``segs[h, s] = (route, a, b, reversed)`` (positions ``a..b`` of a route; route ``-1``: the
    single site ``a``), and the depot. Prefix sums inside a segment come from its route's own, so
    only the junction arcs read the cost matrix (which is the slow part on a large matrix).
    Returns the number of sites."""
    pos = 0
    B[h, 0] = depot
    for f in range(4):
        BP[h, f, 0] = 0.0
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
        BP[h, 0, pos] = BP[h, 0, pos - 1] + cost[prev, first]
        BP[h, 1, pos] = BP[h, 1, pos - 1] + cost[first, prev]
        BP[h, 2, pos] = BP[h, 2, pos - 1] + length[prev, first]
        BP[h, 3, pos] = BP[h, 3, pos - 1] + length[first, prev]
        if r < 0:
            prev = first
            continue
        c0, c1, c2, c3 = BP[h, 0, pos], BP[h, 1, pos], BP[h, 2, pos], BP[h, 3, pos]
        if rev == 0:
            for p in range(a + 1, b + 1):
                pos += 1
                B[h, pos] = R[r, p]
                BP[h, 0, pos] = c0 + (P[0, r, p] - P[0, r, a])
                BP[h, 1, pos] = c1 + (P[1, r, p] - P[1, r, a])
                BP[h, 2, pos] = c2 + (P[2, r, p] - P[2, r, a])
                BP[h, 3, pos] = c3 + (P[3, r, p] - P[3, r, a])
            prev = R[r, b]
        else:  # arc R[p+1] -> R[p] costs P[1][p+1] - P[1][p]; backward, P[0][p+1] - P[0][p]
            for p in range(b - 1, a - 1, -1):
                pos += 1
                B[h, pos] = R[r, p]
                BP[h, 0, pos] = c0 + (P[1, r, b] - P[1, r, p])
                BP[h, 1, pos] = c1 + (P[0, r, b] - P[0, r, p])
                BP[h, 2, pos] = c2 + (P[3, r, b] - P[3, r, p])
                BP[h, 3, pos] = c3 + (P[2, r, b] - P[2, r, p])
            prev = R[r, a]
    pos += 1
    B[h, pos] = depot
    BP[h, 0, pos] = BP[h, 0, pos - 1] + cost[prev, depot]
    BP[h, 1, pos] = BP[h, 1, pos - 1] + cost[depot, prev]
    BP[h, 2, pos] = BP[h, 2, pos - 1] + length[prev, depot]
    BP[h, 3, pos] = BP[h, 3, pos - 1] + length[depot, prev]
    return pos - 1


@njit(cache=True)
def _write(h, k, nb, B, BP, R, L, ro, po, P, dirty, Rs, Ls, Ps):
    """Make scratch route ``h`` robot ``k``'s route (backing the old one up first)."""
    _backup(k, R, L, P, dirty, Rs, Ls, Ps)
    for p in range(nb + 2):
        R[k, p] = B[h, p]
    for f in range(4):
        for p in range(nb + 2):
            P[f, k, p] = BP[h, f, p]
    L[k] = nb
    for p in range(1, nb + 1):
        ro[R[k, p]] = k
        po[R[k, p]] = p


@njit(cache=True)
def commit(dirty):
    """Forget the backup: the current routes become the state an undo returns to."""
    dirty[:] = False


@njit(cache=True)
def undo(R, L, ro, po, P, dirty, Rs, Ls, Ps):
    """Return every route changed since the last :func:`commit` to its backup."""
    for k in range(L.shape[0]):
        if dirty[k]:
            L[k] = Ls[k]
            for p in range(L[k] + 2):
                R[k, p] = Rs[k, p]
            for f in range(4):
                for p in range(L[k] + 2):
                    P[f, k, p] = Ps[f, k, p]
            for p in range(1, L[k] + 1):
                ro[R[k, p]] = k
                po[R[k, p]] = p
            dirty[k] = False


@njit(cache=True)
def _fits(new_len, k, budget, P, L):
    # within budget, or no longer than now (so a start over budget is never made worse)
    # ``budget`` holds the budget limits (Instance.budget_limits): the tolerance is in them
    return new_len <= budget[k] or new_len <= P[2, k, L[k] + 1]


@njit(cache=True)
def _two_opt(k, i, j, best, R, L, P, cost, length, budget, mv):
    """Reverse ``R[k, i+1..j]``: arcs ``R[i] -> R[j]`` and ``R[i+1] -> R[j+1]``."""
    a, b, c, d = R[k, i], R[k, i + 1], R[k, j], R[k, j + 1]
    dc = (
        cost[a, c]
        + cost[b, d]
        - (P[0, k, i + 1] - P[0, k, i])  # existing arcs from the prefix sums: no matrix read
        - (P[0, k, j + 1] - P[0, k, j])
        + (P[1, k, j] - P[1, k, i + 1])
        - (P[0, k, j] - P[0, k, i + 1])
    )
    if dc < best:
        dl = (
            length[a, c]
            + length[b, d]
            - (P[2, k, i + 1] - P[2, k, i])
            - (P[2, k, j + 1] - P[2, k, j])
            + (P[3, k, j] - P[3, k, i + 1])
            - (P[2, k, j] - P[2, k, i + 1])
        )
        if _fits(P[2, k, L[k] + 1] + dl, k, budget, P, L):
            mv[0] = INTRA_2OPT
            mv[1] = k
            mv[2] = i
            mv[3] = j
            return dc
    return best


@njit(cache=True)
def _tails(r1, p1, r2, p2, best, R, L, P, cost, length, budget, allow_idle, mv):
    """Tails exchange: ``r1 = R1[..p1] + R2[p2..]``, ``r2 = R2[..p2-1] + R1[p1+1..]`` (arcs
    ``R1[p1] -> R2[p2]`` and ``R2[p2-1] -> R1[p1+1]``); ``0 <= p1 <= L1``, ``1 <= p2 <= L2+1``."""
    e1, e2 = L[r1] + 1, L[r2] + 1
    n1 = p1 + (L[r2] - p2 + 1)
    n2 = (p2 - 1) + (L[r1] - p1)
    if not allow_idle and (n1 < 1 or n2 < 1):
        return best
    u, v, q, s = R[r1, p1], R[r2, p2], R[r2, p2 - 1], R[r1, p1 + 1]
    c1 = P[0, r1, p1] + cost[u, v] + P[0, r2, e2] - P[0, r2, p2]
    c2 = P[0, r2, p2 - 1] + cost[q, s] + P[0, r1, e1] - P[0, r1, p1 + 1]
    dc = c1 + c2 - P[0, r1, e1] - P[0, r2, e2]
    if dc < best:
        l1 = P[2, r1, p1] + length[u, v] + P[2, r2, e2] - P[2, r2, p2]
        l2 = P[2, r2, p2 - 1] + length[q, s] + P[2, r1, e1] - P[2, r1, p1 + 1]
        if _fits(l1, r1, budget, P, L) and _fits(l2, r2, budget, P, L):
            mv[0] = TAILS
            mv[1] = r1
            mv[2] = p1
            mv[3] = r2
            mv[4] = p2
            return dc
    return best


@njit(cache=True)
def _tails_rev(r1, p1, r2, p2, best, R, L, P, cost, length, budget, allow_idle, mv):
    """``r1 = R1[..p1] + reversed R2[..p2]``, ``r2 = reversed R1[p1+1..] + R2[p2+1..]`` (arcs
    ``R1[p1] -> R2[p2]`` and ``R1[p1+1] -> R2[p2+1]``); ``0 <= p1 <= L1``, ``0 <= p2 <= L2``."""
    if p1 < 0 or p2 < 0:
        return best
    e1, e2 = L[r1] + 1, L[r2] + 1
    n1 = p1 + p2
    n2 = (L[r1] - p1) + (L[r2] - p2)
    if not allow_idle and (n1 < 1 or n2 < 1):
        return best
    u, v, s, y = R[r1, p1], R[r2, p2], R[r1, p1 + 1], R[r2, p2 + 1]
    c1 = P[0, r1, p1] + cost[u, v] + P[1, r2, p2]
    c2 = P[1, r1, e1] - P[1, r1, p1 + 1] + cost[s, y] + P[0, r2, e2] - P[0, r2, p2 + 1]
    dc = c1 + c2 - P[0, r1, e1] - P[0, r2, e2]
    if dc < best:
        l1 = P[2, r1, p1] + length[u, v] + P[3, r2, p2]
        l2 = P[3, r1, e1] - P[3, r1, p1 + 1] + length[s, y] + P[2, r2, e2] - P[2, r2, p2 + 1]
        if _fits(l1, r1, budget, P, L) and _fits(l2, r2, budget, P, L):
            mv[0] = TAILS_REV
            mv[1] = r1
            mv[2] = p1
            mv[3] = r2
            mv[4] = p2
            return dc
    return best


@njit(cache=True)
def _best_move(u, R, L, ro, po, P, cost, length, budget, nbr, allow_idle, mv):
    """Best improving move that creates an arc next to ``u`` and one of its neighbours.

    Returns its cost change (``0.0`` if none improves) and writes the move into ``mv``.
    """
    best = 0.0
    ru = ro[u]
    pu = po[u]
    Lu = L[ru]
    end_u = Lu + 1
    for t in range(nbr.shape[1]):
        v = nbr[u, t]
        if v < 0 or ro[v] < 0:
            continue
        rv = ro[v]
        pv = po[v]
        Lv = L[rv]
        end_v = Lv + 1
        if ru == rv:
            # intra-route 2-opt creating the edge u-v: reverse R[pu+1..pv] (arc u -> v) or
            # R[pv..pu-1] (arc v -> u)
            if pv >= pu + 2:
                best = _two_opt(ru, pu, pv, best, R, L, P, cost, length, budget, mv)
            elif pu >= pv + 2:
                best = _two_opt(ru, pv - 1, pu - 1, best, R, L, P, cost, length, budget, mv)
        else:
            # swap u with the site before or after v, so that u becomes v's neighbour
            for side in range(2):
                pw = pv - 1 if side == 0 else pv + 1
                if pw < 1 or pw > Lv:
                    continue
                w = R[rv, pw]
                a, b = R[ru, pu - 1], R[ru, pu + 1]
                x, y = R[rv, pw - 1], R[rv, pw + 1]
                d1 = cost[a, w] + cost[w, b] - (P[0, ru, pu + 1] - P[0, ru, pu - 1])
                d2 = cost[x, u] + cost[u, y] - (P[0, rv, pw + 1] - P[0, rv, pw - 1])
                if d1 + d2 < best:
                    l1 = P[2, ru, end_u] + length[a, w] + length[w, b]
                    l1 -= P[2, ru, pu + 1] - P[2, ru, pu - 1]
                    l2 = P[2, rv, end_v] + length[x, u] + length[u, y]
                    l2 -= P[2, rv, pw + 1] - P[2, rv, pw - 1]
                    if _fits(l1, ru, budget, P, L) and _fits(l2, rv, budget, P, L):
                        best = d1 + d2
                        mv[0] = SWAP
                        mv[1] = u
                        mv[2] = w
            # 2-opt*: tails exchange creating arc u -> v or v -> u; with reversal, the edge
            # u-v joining heads (and the two tails) or joining tails (and the two heads)
            best = _tails(ru, pu, rv, pv, best, R, L, P, cost, length, budget, allow_idle, mv)
            best = _tails(rv, pv, ru, pu, best, R, L, P, cost, length, budget, allow_idle, mv)
            best = _tails_rev(ru, pu, rv, pv, best, R, L, P, cost, length, budget, allow_idle, mv)
            best = _tails_rev(
                ru, pu - 1, rv, pv - 1, best, R, L, P, cost, length, budget, allow_idle, mv
            )
        # relocate / or-opt: the segment of 1-3 sites starting at u goes next to v
        for seg in range(1, 4):
            pe = pu + seg - 1
            if pe > Lu:
                break
            if ru == rv and pu <= pv <= pe:
                break
            if ru != rv and Lu - seg < 1 and not allow_idle:
                break
            a, b = R[ru, pu - 1], R[ru, pe + 1]
            s0, se = u, R[ru, pe]
            inner_f = P[0, ru, pe] - P[0, ru, pu]
            inner_r = P[1, ru, pe] - P[1, ru, pu]
            rem_c = cost[a, b] - (P[0, ru, pe + 1] - P[0, ru, pu - 1])
            rem_l = length[a, b] - (P[2, ru, pe + 1] - P[2, ru, pu - 1])
            for side in range(2):
                q = pv - 1 if side == 0 else pv  # insert between R[rv, q] and R[rv, q + 1]
                if ru == rv and pu - 1 <= q <= pe:
                    continue
                x, y = R[rv, q], R[rv, q + 1]
                cxy = P[0, rv, q + 1] - P[0, rv, q]
                lxy = P[2, rv, q + 1] - P[2, rv, q]
                for rev in range(2):
                    if rev == 0:
                        ins_c = cost[x, s0] + inner_f + cost[se, y] - cxy
                    else:
                        ins_c = cost[x, se] + inner_r + cost[s0, y] - cxy
                    dc = rem_c + ins_c
                    if dc >= best:
                        continue
                    if rev == 0:
                        ins_l = length[x, s0] + (P[2, ru, pe] - P[2, ru, pu]) + length[se, y] - lxy
                    else:
                        ins_l = length[x, se] + (P[3, ru, pe] - P[3, ru, pu]) + length[s0, y] - lxy
                    if ru == rv:
                        ok = _fits(P[2, ru, end_u] + rem_l + ins_l, ru, budget, P, L)
                    else:
                        ok = _fits(P[2, ru, end_u] + rem_l, ru, budget, P, L) and _fits(
                            P[2, rv, end_v] + ins_l, rv, budget, P, L
                        )
                    if ok:
                        best = dc
                        mv[0] = RELOCATE
                        mv[1] = ru
                        mv[2] = pu
                        mv[3] = seg
                        mv[4] = rv
                        mv[5] = q
                        mv[6] = rev
    return best


@njit(cache=True)
def _push(v, active, queue, qs):
    """Flag site ``v`` for a look and queue it (FIFO ring of size n + 1; each site once)."""
    if not active[v]:
        active[v] = True
        queue[qs[1]] = v
        qs[1] = (qs[1] + 1) % queue.shape[0]


@njit(cache=True)
def _pop(active, queue, qs):
    v = queue[qs[0]]
    qs[0] = (qs[0] + 1) % queue.shape[0]
    active[v] = False
    return v


@njit(cache=True)
def drain(active, queue, qs):
    while qs[0] != qs[1]:
        _pop(active, queue, qs)


@njit(cache=True)
def _activate_around(k, p, R, L, active, queue, qs):
    for d in range(-1, 2):
        q = p + d
        if 1 <= q <= L[k]:
            _push(R[k, q], active, queue, qs)


# fmt: off
@njit(cache=True)
def _apply(mv, R, L, ro, po, P, cost, length, dirty, Rs, Ls, Ps, B, BP, segs, active, queue,
           qs):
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
    nb0 = _build(0, segs, n0, depot, R, P, cost, length, B, BP)
    if two:  # build both before writing either: each reads the other's old route
        nb1 = _build(1, segs, n1, depot, R, P, cost, length, B, BP)
        _write(0, r1, nb0, B, BP, R, L, ro, po, P, dirty, Rs, Ls, Ps)
        _write(1, r2, nb1, B, BP, R, L, ro, po, P, dirty, Rs, Ls, Ps)
    else:
        _write(0, r1, nb0, B, BP, R, L, ro, po, P, dirty, Rs, Ls, Ps)


@njit(cache=True)
def descend(R, L, ro, po, P, cost, length, budget, nbr, allow_idle, active, queue, qs,
            max_moves, dirty, Rs, Ls, Ps, B, BP, segs, mv, eps):
    """Apply each queued site's best improving move until the queue is empty; returns the count.

    Only queued sites are examined; every applied move queues the sites next to the arcs it
    changed (don't-look bits), so a descent after a small change costs little.
    """
    moves = 0
    while qs[0] != qs[1] and moves < max_moves:
        u = _pop(active, queue, qs)
        if ro[u] < 0:
            continue
        mv[0] = 0
        delta = _best_move(u, R, L, ro, po, P, cost, length, budget, nbr, allow_idle, mv)
        if delta < -eps and mv[0] != 0:
            _apply(mv, R, L, ro, po, P, cost, length, dirty, Rs, Ls, Ps, B, BP, segs, active,
                   queue, qs)
            _push(u, active, queue, qs)
            moves += 1
    return moves


@njit(cache=True)
def _insertion(w, k, q, best, bk, bq, R, L, P, cost, length, budget):
    x, y = R[k, q], R[k, q + 1]
    dc = cost[x, w] + cost[w, y] - cost[x, y]
    if dc < best:
        dl = length[x, w] + length[w, y] - length[x, y]
        if _fits(P[2, k, L[k] + 1] + dl, k, budget, P, L):
            return dc, k, q
    return best, bk, bq


@njit(cache=True)
def ruin_recreate(R, L, ro, po, P, cost, length, budget, nbr, allow_idle, active, queue, qs,
                  n_remove, dirty, Rs, Ls, Ps, B, BP, segs, out, removed, sites):
    """Remove a random site and its nearest routed neighbours (at most ``n_remove`` sites), then
    reinsert them one by one (in random order, or farthest from the first removed first) at
    their cheapest budget-feasible position next to a neighbour (else next to a neighbour's
    neighbour, else anywhere). Returns False if a site found no feasible position (the caller
    undoes the step)."""
    m = L.shape[0]
    u0 = sites[np.random.randint(sites.shape[0])]  # noqa: NPY002 (numba's generator)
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
        k = ro[w]
        if left[k] <= 1 and not allow_idle:
            continue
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
        nb = _build(0, segs, nseg, R[k, 0], R, P, cost, length, B, BP)
        _write(0, k, nb, B, BP, R, L, ro, po, P, dirty, Rs, Ls, Ps)
    for t in range(count):
        ro[out[t]] = -1
    if np.random.random() < 0.5:  # noqa: NPY002 (numba's generator)
        for t in range(count - 1, 0, -1):  # random order of reinsertion
            j = np.random.randint(t + 1)  # noqa: NPY002
            out[t], out[j] = out[j], out[t]
    else:  # farthest from the centre first: they still have routed neighbours
        for t in range(count // 2):
            out[t], out[count - 1 - t] = out[count - 1 - t], out[t]
    for t in range(count):
        w = out[t]
        best, bk, bq = np.inf, -1, -1
        for s in range(nbr.shape[1]):
            v = nbr[w, s]
            if v >= 0 and ro[v] >= 0:
                for q in range(po[v] - 1, po[v] + 1):
                    best, bk, bq = _insertion(w, ro[v], q, best, bk, bq, R, L, P, cost, length,
                                              budget)
        if bk < 0:  # no neighbour routed or fitting: the neighbours' neighbours
            for s in range(nbr.shape[1]):
                z = nbr[w, s]
                if z < 0:
                    continue
                for s2 in range(nbr.shape[1]):
                    v = nbr[z, s2]
                    if v >= 0 and ro[v] >= 0:
                        for q in range(po[v] - 1, po[v] + 1):
                            best, bk, bq = _insertion(w, ro[v], q, best, bk, bq, R, L, P, cost,
                                                      length, budget)
        if bk < 0:  # still none: every position of every route
            for k in range(m):
                for q in range(L[k] + 1):
                    best, bk, bq = _insertion(w, k, q, best, bk, bq, R, L, P, cost, length,
                                              budget)
        if bk < 0:
            for s2 in range(t, count):  # the caller undoes the routes; unflag the rest
                removed[out[s2]] = False
            return False
        _seg(segs, 0, 0, bk, 1, bq, 0)
        _seg(segs, 0, 1, -1, w, w, 0)
        _seg(segs, 0, 2, bk, bq + 1, L[bk], 0)
        nb = _build(0, segs, 3, R[bk, 0], R, P, cost, length, B, BP)
        _write(0, bk, nb, B, BP, R, L, ro, po, P, dirty, Rs, Ls, Ps)
        removed[w] = False
        _activate_around(bk, po[w], R, L, active, queue, qs)
    return True


@njit(cache=True)
def total_cost(R, L, P):
    s = 0.0
    for k in range(L.shape[0]):
        s += P[0, k, L[k] + 1]
    return s


@njit(cache=True)
def perturb_search(R, L, ro, po, P, cost, length, budget, nbr, allow_idle, active, queue, qs,
                   n_iter, seed, n_remove, temp_from, temp_to, dirty, Rs, Ls, Ps, B, BP, segs,
                   out, mv, eps, removed, sites, Rb, Lb, best_cost, trace):
    """``n_iter`` rounds of ruin-and-recreate + descent, accepted as in simulated annealing
    (temperature falling linearly from ``temp_from`` to ``temp_to``), else undone; the best
    solution is copied into ``Rb``/``Lb``. Returns the best cost; ``trace[i]`` is the best after
    round ``i``. ``np.random`` here is numba's own generator, seeded with ``seed``."""
    np.random.seed(seed)  # noqa: NPY002 (numba's generator)
    m = L.shape[0]
    current = total_cost(R, L, P)
    for it in range(n_iter):
        commit(dirty)
        ok = ruin_recreate(R, L, ro, po, P, cost, length, budget, nbr, allow_idle, active, queue,
                           qs, n_remove, dirty, Rs, Ls, Ps, B, BP, segs, out, removed, sites)
        accept = False
        if ok:
            descend(R, L, ro, po, P, cost, length, budget, nbr, allow_idle, active, queue, qs,
                    1 << 40, dirty, Rs, Ls, Ps, B, BP, segs, mv, eps)
            new = total_cost(R, L, P)
            temp = temp_from + (temp_to - temp_from) * it / max(1, n_iter - 1)
            accept = new < current - eps
            if not accept and temp > 0:
                accept = np.random.random() < np.exp(-(new - current) / temp)  # noqa: NPY002
            if accept:
                current = new
                if new < best_cost - eps:
                    best_cost = new
                    for k in range(m):
                        Lb[k] = L[k]
                        for p in range(L[k] + 2):
                            Rb[k, p] = R[k, p]
        if not accept:
            undo(R, L, ro, po, P, dirty, Rs, Ls, Ps)
        drain(active, queue, qs)
        trace[it] = best_cost
    commit(dirty)
    return best_cost
# fmt: on


@njit(cache=True)
def nearest(cost, cand, k):
    """``k`` nearest candidates (by ``cost[u, v]``) of every node ``u``, ``-1``-padded."""
    n = cost.shape[0]
    out = np.full((n, k), -1, dtype=np.int64)
    dist = np.empty(k)
    for u in range(n):
        cnt = 0
        for v in cand:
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
                out[u, j] = out[u, j - 1]
                j -= 1
            dist[j] = d
            out[u, j] = v
    return out
