"""Compiled (numba) kernels of :mod:`mrta_opt.search.tsp`: chained Lin-Kernighan on one closed
tour with symmetric costs.

The tour is an array ``t`` of local node numbers ``0..n-1`` (node ``a`` is matrix index
``nodes[a]``; ``C[nodes[a], nodes[b]]`` its cost to ``b``) and its inverse ``pos``. A
Lin-Kernighan move is a sequence of *flips* (Applegate et al., "Chained Lin-Kernighan for large
traveling salesman problems", 2003): with ``t2`` the successor of ``t1``, each step picks
``t3`` among ``t2``'s candidates whose edge keeps the running gain ``G - c(t2, t3)`` positive,
removes the edge ``(t4, t3)`` with ``t4`` the predecessor of ``t3``, and reverses the path
``t2 .. t4``; the tour is then a Hamiltonian cycle again, with ``(t1, t4)`` as the closing edge
and ``t4`` as the next step's ``t2``. ``t3`` is the candidate that maximises ``g + c(t4, t3)``
(the lookahead rule of Lin and Kernighan); the first ``len(breadth)`` steps try their
``breadth[l]`` best choices in turn (backtracking), the deeper ones the best only. An edge
added in the move is never removed in it, nor a removed one added back. The move keeps its
prefix with the best closing gain (if positive) and undoes the rest.
Reversals take the shorter side of the cycle, so a flip costs at most ``n / 2`` swaps.
From a node where no such move gains, :func:`lk_descent` tries LK's alternate first step
(:func:`_alt_choices`), a 3-opt move that flips with a positive gain at each step cannot make,
and goes on with flips.

Chained LK: from a local optimum (don't-look bits: a node is examined again only when an
edge at it changed), a kick is a double bridge (``x A B y -> x B A y``) whose three removed
edges start at nodes near one another in space, each reached from the first by a random walk
on the candidate graph, wherever they lie along the tour (the *random-walk kick* of Applegate
et al., the default of Concorde's ``linkern``); LK repairs the tour from the kick's
endpoints, and the result is kept if it costs at most a small threshold more than the tour
before the kick (``accept`` times the mean edge: a walk that leaves a local optimum's basin
with a slightly costlier tour), else the tour before the kick is restored; the best tour found
is kept apart.
``np.random`` is numba's own generator, seeded by the caller.

Candidates (:func:`alpha_nearest`, dense, for tours of up to a few thousand nodes, and
:func:`sparse_alpha_nearest` on a graph of near neighbours for longer ones): LKH's
alpha-nearness (Helsgaun, "An effective implementation of the Lin-Kernighan traveling salesman
heuristic", 2000). Subgradient ascent on the 1-tree bound gives node penalties ``pi``; an
edge's alpha is how much the minimum 1-tree under ``pi`` grows when it must hold that edge.
Nodes list the edges of smallest alpha, which the optimal tour uses far more often than the
nearest neighbours.

Every helper of :func:`lk_descent` is inlined into it (``inline="always"``): numba increments
and decrements the reference count of each array passed in a call, with atomic operations, and
with ``_lk_move``, ``_flip`` and ``_reverse`` as calls that was about a third of a kick's time.
Inlined, a kick on the 993-site route of 1,000 x 8 costs 1.2-1.5x less, with the same tours.

The kernels called from Python (:func:`chained_lk`, the candidate lists, :func:`is_symmetric`)
release the GIL (``nogil=True``): the CLI's progress thread prints its heartbeat while they run
(an ascent on a 10,000-site route takes seconds).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def is_symmetric(C, nodes):
    """Whether ``C`` is symmetric on ``nodes`` (exactly)."""
    n = nodes.shape[0]
    for a in range(n):
        for b in range(a + 1, n):
            if C[nodes[a], nodes[b]] != C[nodes[b], nodes[a]]:
                return False
    return True


@njit(cache=True, inline="always")
def _step(t, pos, n, a, d):
    """The node after ``a`` in direction ``d`` (``+1`` or ``-1``)."""
    p = pos[a] + d
    if p == n:
        p = 0
    elif p < 0:
        p = n - 1
    return t[p]


@njit(cache=True, inline="always")
def _reverse(t, pos, n, i, j):
    """Reverse the cyclic interval of positions ``i..j`` (upwards, inclusive), or the rest of
    the cycle when that is shorter: the same cycle either way. Its own inverse."""
    ln = j - i
    if ln < 0:
        ln += n
    ln += 1
    if 2 * ln > n:
        i, j = j + 1, i - 1
        if i >= n:
            i -= n
        if j < 0:
            j += n
        ln = n - ln
    for _ in range(ln // 2):
        a = t[i]
        b = t[j]
        t[i] = b
        pos[b] = i
        t[j] = a
        pos[a] = j
        i += 1
        if i == n:
            i = 0
        j -= 1
        if j < 0:
            j = n - 1


@njit(cache=True, inline="always")
def _c(C, nodes, a, b):
    """The cost from tour node ``a`` to ``b``; infinite between two copies of one matrix node
    (the depot's copies on a giant tour: an edge between two would be an empty route)."""
    i, j = nodes[a], nodes[b]
    if i == j and a != b:
        return np.inf
    return C[i, j]


@njit(cache=True, inline="always")
def _tabu(ed, nf, t2, c3, c4):
    """Whether the step adding ``t2-c3`` and removing ``c4-c3`` re-adds an edge the move
    removed or removes one it added (``ed[2i]``: removed, ``ed[2i+1]``: added, after ``nf``
    flips)."""
    for e in range(2 * nf + 1):
        a, b = ed[e, 0], ed[e, 1]
        if e % 2 == 0:
            if (a == t2 and b == c3) or (a == c3 and b == t2):
                return True
        elif (a == c4 and b == c3) or (a == c3 and b == c4):
            return True
    return False


@njit(cache=True, inline="always")
def _flip(t, pos, n, t2, t4, d, flips, nf):
    """Reverse the path ``t2 .. t4`` (direction ``d``); record the interval for undo."""
    if d == 1:
        i, j = pos[t2], pos[t4]
    else:
        i, j = pos[t4], pos[t2]
    _reverse(t, pos, n, i, j)
    flips[nf, 0] = i
    flips[nf, 1] = j


@njit(cache=True, inline="always")
def _choices(t1, t2, d, G, t, pos, n, C, nodes, cand, ed, nf, eps, a3, av, lv):
    """The next step's choices from ``t2`` (direction ``d``, running gain ``G``, after ``nf``
    flips), best lookahead value first, into ``a3[lv]``, ``av[lv]``; returns how many."""
    nxt = _step(t, pos, n, t2, d)
    na = 0
    for c in range(cand.shape[1]):
        c3 = cand[t2, c]
        if c3 < 0:
            break
        g = G - _c(C, nodes, t2, c3)
        if g <= eps:
            break  # as in LKH: exact for nearest lists (the rest cost more), a pruning for alpha
        if c3 == t1 or c3 == nxt:
            continue
        c4 = _step(t, pos, n, c3, -d)
        if nf > 0 and _tabu(ed, nf, t2, c3, c4):
            continue
        v = g + _c(C, nodes, c4, c3)
        i = na
        na += 1
        while i > 0 and av[lv, i - 1] < v:
            av[lv, i] = av[lv, i - 1]
            a3[lv, i] = a3[lv, i - 1]
            i -= 1
        av[lv, i] = v
        a3[lv, i] = c3
    return na


@njit(cache=True, inline="always")
def _apply(t1, t2, d, t3, t, pos, n, flips, touched, ed, nf, f0):
    """The step adding ``t2-t3``: flip ``t2 .. t4``; returns ``t4`` and the new direction.
    ``f0``: the steps of the move before its first flip (2 after :func:`_alt_apply`)."""
    t4 = _step(t, pos, n, t3, -d)
    _flip(t, pos, n, t2, t4, d, flips, nf)
    ne = nf + f0 + 1
    ed[2 * ne - 1, 0] = t2  # added
    ed[2 * ne - 1, 1] = t3
    ed[2 * ne, 0] = t4  # removed
    ed[2 * ne, 1] = t3
    touched[2 * ne] = t3
    touched[2 * ne + 1] = t4
    return t4, (1 if _step(t, pos, n, t1, 1) == t4 else -1)


@njit(cache=True)
def _scratch(levels, k):
    """Scratch of :func:`_lk_move`: each backtracking step's choices (the last row: the deeper
    steps'), how many and which is next, its ``t2``, direction and best closing."""
    return (
        np.empty((levels + 1, k), dtype=np.int64), np.empty((levels + 1, k)),
        np.zeros(levels, dtype=np.int64), np.zeros(levels, dtype=np.int64),
        np.empty(levels, dtype=np.int64), np.empty(levels, dtype=np.int64),
        np.empty(levels), np.zeros(levels, dtype=np.int64),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _lk_move(
    t1, d0, t, pos, n, C, nodes, cand, flips, touched, ed, ws, breadth, max_depth, eps, G0, f0, b0
):
    """One LK move from ``t1`` with ``t2`` its neighbour in direction ``d0``. Returns
    ``(gain, touched count)``: the tour is improved by ``gain > 0`` and ``touched[:count]`` are
    the nodes whose edges changed, or the tour is as before and the gain is 0.

    ``breadth[l]`` alternatives are tried at step ``l`` for the first ``len(breadth)`` steps
    (backtracking), one (the best) at the deeper ones. ``ws``: scratch (:func:`_scratch`).
    ``G0``: the running gain at ``t2`` (``c(t1, t2)``, or more after ``f0`` steps of
    :func:`_alt_apply`, whose edges ``ed`` and ``touched`` already hold); only a closing gain
    above ``b0`` counts."""
    levels = breadth.shape[0]
    a3, av, na, ai, t2s, ds, bs, bf = ws
    bs[0] = b0  # bs[l], bf[l]: the best closing gain before step l, and after how many flips
    bf[0] = 0
    ai[0] = 0
    t2 = _step(t, pos, n, t1, d0)
    if f0 == 0:
        ed[0, 0] = t1  # ed[2i]: the removed edges, ed[2i + 1]: the added ones
        ed[0, 1] = t2
        touched[0] = t1
        touched[1] = t2
    t2s[0], ds[0] = t2, d0
    na[0] = _choices(t1, t2, d0, G0, t, pos, n, C, nodes, cand, ed, f0, eps, a3, av, 0)
    lv = 0  # flips applied = the step being chosen
    while True:
        if ai[lv] >= min(na[lv], breadth[lv]):  # this step's alternatives are exhausted
            if bf[lv] > 0:  # a shorter prefix gains: keep it
                for f in range(lv - 1, bf[lv] - 1, -1):
                    _reverse(t, pos, n, flips[f, 0], flips[f, 1])
                return bs[lv], 2 * (bf[lv] + f0) + 2
            if lv == 0:
                return 0.0, 0
            lv -= 1
            _reverse(t, pos, n, flips[lv, 0], flips[lv, 1])
            continue
        t3 = a3[lv, ai[lv]]
        G = av[lv, ai[lv]]
        ai[lv] += 1
        t4, d = _apply(t1, t2s[lv], ds[lv], t3, t, pos, n, flips, touched, ed, lv, f0)
        nf = lv + 1
        best, best_f = bs[lv], bf[lv]  # the best closing of the steps before
        gain = G - _c(C, nodes, t4, t1)
        if gain > best:
            best, best_f = gain, nf
        if nf < levels and nf < max_depth:  # a backtracking step: list its alternatives
            t2s[nf], ds[nf], bs[nf], bf[nf] = t4, d, best, best_f
            na[nf] = _choices(t1, t4, d, G, t, pos, n, C, nodes, cand, ed, nf + f0, eps, a3, av, nf)
            ai[nf] = 0
            if na[nf] > 0:
                lv = nf
                continue
        else:  # the deeper steps: the best choice each, to max_depth
            t2 = t4
            while nf < max_depth:
                m = _choices(
                    t1, t2, d, G, t, pos, n, C, nodes, cand, ed, nf + f0, eps, a3, av, levels
                )
                if m == 0:
                    break
                t3, G = a3[levels, 0], av[levels, 0]
                t2, d = _apply(t1, t2, d, t3, t, pos, n, flips, touched, ed, nf, f0)
                nf += 1
                gain = G - _c(C, nodes, t2, t1)
                if gain > best:
                    best, best_f = gain, nf
        # keep the best prefix; or, with nothing gained on this branch, go back to step lv's
        # tour for its next alternative
        for f in range(nf - 1, (best_f if best_f > 0 else lv) - 1, -1):
            _reverse(t, pos, n, flips[f, 0], flips[f, 1])
        if best_f > 0:
            return best, 2 * (best_f + f0) + 2


@njit(cache=True, inline="always")
def _on_path(pos, n, a, b, c, d):
    """Whether ``b`` lies on the path from ``a`` to ``c`` in direction ``d`` (ends included)."""
    if d == 1:
        return (pos[b] - pos[a]) % n <= (pos[c] - pos[a]) % n
    return (pos[a] - pos[b]) % n <= (pos[a] - pos[c]) % n


@njit(cache=True, inline="always")
def _toward(t, pos, n, a, b):
    """The direction in which ``b`` follows its neighbour ``a``."""
    return 1 if _step(t, pos, n, a, 1) == b else -1


@njit(cache=True)
def _alt_scratch(k):
    """Scratch of :func:`_alt_choices`: its ``(t3, t4)`` and ``(t5, t6)`` choices with their values,
    the moves (``t2 .. t6`` and direction) with their running gains, and the reversals of one."""
    return (
        np.empty((k, 2), dtype=np.int64), np.empty(k), np.empty((k, 2), dtype=np.int64),
        np.empty(k), np.empty((2 * k * k, 6), dtype=np.int64), np.empty(2 * k * k),
        np.zeros((3, 2), dtype=np.int64),
    )  # fmt: skip


@njit(cache=True, inline="always")
def _keep(keys, vals, count, k, v, x, y):
    """Keep ``(x, y)`` with value ``v`` among the ``k`` best (largest first) of the ``count``
    held in ``keys``, ``vals``; returns the new count."""
    i = min(count, k - 1)
    if count < k:
        count += 1
    elif v <= vals[i]:
        return count
    while i > 0 and vals[i - 1] < v:
        vals[i] = vals[i - 1]
        keys[i, 0] = keys[i - 1, 0]
        keys[i, 1] = keys[i - 1, 1]
        i -= 1
    vals[i] = v
    keys[i, 0] = x
    keys[i, 1] = y
    return count


@njit(cache=True)
def _alt_choices(t1, t, pos, n, C, nodes, cand, alt, aw, eps):
    """The moves of LK's alternate first step from ``t1`` (Lin and Kernighan 1973; Concorde's
    ``weird_second_step``), in the order :func:`lk_descent` tries them; returns how many.

    In direction ``d0`` with ``t2`` after ``t1``: ``t4`` is the *successor* of ``t3``, so that
    removing ``t1-t2`` and ``t3-t4`` and adding ``t2-t3`` closes the path ``t2 .. t3`` into a
    cycle; adding ``t4-t5``, with ``t5`` on that cycle, and removing ``t5-t6``, either neighbour
    of ``t5`` on it, make one tour again, with ``t6-t1`` as the closing edge (:func:`_alt_apply`).
    That is a sequential 3-opt move which no sequence of flips with a positive gain at each step
    makes (with ``t6`` after ``t5``, the segments ``t2 .. t5`` and ``t6 .. t3`` change places
    unreversed). Per direction, ``alt[0]`` choices of ``t3`` and for each ``alt[1]`` of
    ``(t5, t6)``, best lookahead first, each step at a positive running gain."""
    a3, v3, a5, v5, mv, mg, _ = aw
    m = 0
    for d0 in (1, -1):
        t2 = _step(t, pos, n, t1, d0)
        G0 = _c(C, nodes, t1, t2)
        nxt = _step(t, pos, n, t2, d0)
        n3 = 0
        for c in range(cand.shape[1]):
            c3 = cand[t2, c]
            if c3 < 0:
                break
            g = G0 - _c(C, nodes, t2, c3)
            if g <= eps:
                break
            c4 = _step(t, pos, n, c3, d0)
            if c3 == t1 or c3 == nxt or c4 == t1:
                continue
            n3 = _keep(a3, v3, n3, alt[0], g + _c(C, nodes, c3, c4), c3, c4)
        for i3 in range(n3):
            t3, t4 = a3[i3, 0], a3[i3, 1]
            n5 = 0
            for c in range(cand.shape[1]):
                c5 = cand[t4, c]
                if c5 < 0:
                    break
                g = v3[i3] - _c(C, nodes, t4, c5)
                if g <= eps:
                    break
                if c5 == t3 or not _on_path(pos, n, t2, c5, t3, d0):
                    continue
                for side in (1, -1):  # t6 after t5 (the segments swap) or before (both reverse)
                    if side == -1 and c5 == t2:
                        continue
                    c6 = _step(t, pos, n, c5, side * d0)
                    n5 = _keep(a5, v5, n5, alt[1], g + _c(C, nodes, c5, c6), c5, c6)
            for i5 in range(n5):
                mv[m, 0], mv[m, 1], mv[m, 2], mv[m, 3] = d0, t2, t3, t4
                mv[m, 4], mv[m, 5] = a5[i5, 0], a5[i5, 1]
                mg[m] = v5[i5]
                m += 1
    return m


@njit(cache=True)
def _alt_apply(t1, mv, t, pos, n, touched, ed, af):
    """Make the move ``mv`` of :func:`_alt_choices`, recording its edges (``ed``, ``touched``,
    as two steps of :func:`_lk_move`) and its reversals (``af``); returns how many reversals."""
    d0, t2, t3, t4, t5, t6 = mv[0], mv[1], mv[2], mv[3], mv[4], mv[5]
    if _step(t, pos, n, t5, d0) == t6:  # t1 [t2..t5] [t6..t3] t4 -> t1 [t6..t3] [t2..t5] t4
        _flip(t, pos, n, t2, t3, d0, af, 0)
        _flip(t, pos, n, t3, t6, _toward(t, pos, n, t1, t3), af, 1)
        _flip(t, pos, n, t5, t2, _toward(t, pos, n, t3, t5), af, 2)
        nr = 3
    else:  # t1 [t2..t6] [t5..t3] t4 -> t1 [t6..t2] [t3..t5] t4
        _flip(t, pos, n, t2, t6, d0, af, 0)
        _flip(t, pos, n, t5, t3, _toward(t, pos, n, t2, t5), af, 1)
        nr = 2
    ed[0, 0], ed[0, 1] = t1, t2  # removed, added, removed, added, removed
    ed[1, 0], ed[1, 1] = t2, t3
    ed[2, 0], ed[2, 1] = t3, t4
    ed[3, 0], ed[3, 1] = t4, t5
    ed[4, 0], ed[4, 1] = t5, t6
    touched[0], touched[1], touched[2] = t1, t2, t3
    touched[3], touched[4], touched[5] = t4, t5, t6
    return nr


@njit(cache=True)
def lk_descent(
    t, pos, C, nodes, cand, active, queue, qs, flips, touched, ed, ws, breadth, max_depth, eps,
    aw, alt, cbreadth,
):  # fmt: skip
    """LK moves until no queued node (don't-look bits ``active``, FIFO ``queue`` with head and
    count ``qs``) starts one; returns the total gain. From a node where neither direction's
    move gains, the moves of :func:`_alt_choices` are tried in turn (unless ``alt[0]`` is 0),
    each going on as :func:`_lk_move` with ``cbreadth`` from its closing edge ``t6-t1``.

    All of a node's tries go through one call of :func:`_lk_move`: it is inlined, and a second
    call would double the kernel's compile time."""
    n = t.shape[0]
    total = 0.0
    mv, mg, af = aw[4], aw[5], aw[6]
    while qs[1] > 0:
        t1 = queue[qs[0]]
        qs[0] = (qs[0] + 1) % n
        qs[1] -= 1
        active[t1] = False
        j, m = -2, 0  # j < 0: LK's move in direction +1, then -1; j >= 0: alternate move j
        nr, closing = 0, 0.0
        while j < m:
            if j < 0:
                d0 = 1 if j == -2 else -1
                G0, f0, b0, bd = _c(C, nodes, t1, _step(t, pos, n, t1, d0)), 0, eps, breadth
            else:
                nr = _alt_apply(t1, mv[j], t, pos, n, touched, ed, af)
                t6 = mv[j, 5]
                closing = mg[j] - _c(C, nodes, t6, t1)
                d0 = _toward(t, pos, n, t1, t6)
                G0, f0, b0, bd = mg[j], 2, max(eps, closing), cbreadth
            gain, nt = _lk_move(
                t1, d0, t, pos, n, C, nodes, cand, flips, touched, ed, ws, bd, max_depth - f0,
                eps, G0, f0, b0,
            )  # fmt: skip
            if j >= 0 and gain <= 0.0 and closing > eps:
                gain, nt = closing, 6
            if gain > 0.0:
                total += gain
                for i in range(nt):
                    v = touched[i]
                    if not active[v]:
                        active[v] = True
                        queue[(qs[0] + qs[1]) % n] = v
                        qs[1] += 1
                break
            if j >= 0:
                for f in range(nr - 1, -1, -1):
                    _reverse(t, pos, n, af[f, 0], af[f, 1])
            j += 1
            if j == 0 and alt[0] > 0:
                m = _alt_choices(t1, t, pos, n, C, nodes, cand, alt, aw, eps)
    return total


@njit(cache=True)
def tour_cost(t, C, nodes):
    n = t.shape[0]
    s = 0.0
    for p in range(n):
        s += C[nodes[t[p]], nodes[t[(p + 1) % n]]]
    return s


@njit(cache=True)
def _push(v, active, queue, qs, n):
    if not active[v]:
        active[v] = True
        queue[(qs[0] + qs[1]) % n] = v
        qs[1] += 1


@njit(cache=True)
def _walk_kick(t, pos, n, cand, walk):
    """A double bridge at three nodes near one another in space (each ``walk`` random steps
    on the candidate graph from a random node), whatever their distance along the tour:
    ``(p0, l1, l2)`` as in :func:`chained_lk` (of the three equivalent ways to write it, the one
    that moves the fewest nodes), or ``p0 = -1`` when two of the nodes coincide."""
    v = np.random.randint(n)  # noqa: NPY002
    ps = np.empty(3, dtype=np.int64)
    ps[0] = pos[v]
    for k in range(1, 3):
        u = v
        for _ in range(walk):
            c = cand[u, np.random.randint(cand.shape[1])]  # noqa: NPY002
            if c >= 0:
                u = c
        ps[k] = pos[u]
    ps.sort()
    if ps[0] == ps[1] or ps[1] == ps[2]:
        return -1, 0, 0
    a, b = ps[1] - ps[0], ps[2] - ps[1]
    r = n - a - b  # the three blocks A, B and the rest R (ending at x): B A R = A R B = R B A
    if r >= a and r >= b:
        return ps[0], a, b
    if a >= b:  # move the two shorter blocks: B and R
        return ps[1], b, r
    return ps[2], r, a


@njit(cache=True, nogil=True)
def chained_lk(
    t, pos, C, nodes, cand, n_kicks, seed, walk, breadth, max_depth, eps, work, alt, cbreadth,
    accept, best,
):  # fmt: skip
    """``n_kicks`` kicks of chained LK on the tour ``t`` (a local optimum or not: a first LK
    descent from every node runs when ``work[0]`` holds no cost yet, ``NaN``); ``work`` keeps the
    current cost and the best cost between calls, ``best`` the best tour (as ``t``). A kick's
    tour is kept if it costs at most ``accept`` times the mean edge more than the tour before
    it (0: no costlier), else that tour is restored. Returns the best cost."""
    np.random.seed(seed)  # noqa: NPY002 (numba's generator)
    n = t.shape[0]
    active = np.zeros(n, dtype=np.bool_)
    queue = np.zeros(n, dtype=np.int64)
    qs = np.zeros(2, dtype=np.int64)
    flips = np.zeros((max_depth + 1, 2), dtype=np.int64)
    ed = np.zeros((2 * max_depth + 2, 2), dtype=np.int64)
    ws = _scratch(breadth.shape[0], cand.shape[1])
    touched = np.zeros(2 * max_depth + 2, dtype=np.int64)
    aw = _alt_scratch(max(1, alt.max()))
    if np.isnan(work[0]):
        for p in range(n):
            _push(t[p], active, queue, qs, n)
        lk_descent(
            t, pos, C, nodes, cand, active, queue, qs, flips, touched, ed, ws, breadth, max_depth,
            eps, aw, alt, cbreadth,
        )  # fmt: skip
        work[0] = tour_cost(t, C, nodes)
        work[1] = work[0]
        best[:] = t
    cur = work[0]
    if n < 8:
        return work[1]
    slack = accept * cur / n
    bt = t.copy()
    bp = pos.copy()
    tmp = np.empty(n, dtype=np.int64)
    for _ in range(n_kicks):
        # double bridge x A B y -> x B A y, at three nodes near one another (x, a1, b1)
        p0, l1, l2 = _walk_kick(t, pos, n, cand, walk)
        if p0 < 0:
            continue
        x = t[p0]
        a0 = t[(p0 + 1) % n]
        a1 = t[(p0 + l1) % n]
        b0 = t[(p0 + l1 + 1) % n]
        b1 = t[(p0 + l1 + l2) % n]
        y = t[(p0 + l1 + l2 + 1) % n]
        if nodes[x] == nodes[b0] or nodes[b1] == nodes[a0] or nodes[a1] == nodes[y]:
            continue  # the kick would join two copies of one node
        delta = (
            _c(C, nodes, x, b0)
            + _c(C, nodes, b1, a0)
            + _c(C, nodes, a1, y)
            - _c(C, nodes, x, a0)
            - _c(C, nodes, a1, b0)
            - _c(C, nodes, b1, y)
        )
        for i in range(l2):
            tmp[i] = t[(p0 + l1 + 1 + i) % n]
        for i in range(l1):
            tmp[l2 + i] = t[(p0 + 1 + i) % n]
        for i in range(l1 + l2):
            q = (p0 + 1 + i) % n
            t[q] = tmp[i]
            pos[tmp[i]] = q
        for v in (x, a0, a1, b0, b1, y):
            _push(v, active, queue, qs, n)
        gain = lk_descent(
            t, pos, C, nodes, cand, active, queue, qs, flips, touched, ed, ws, breadth, max_depth,
            eps, aw, alt, cbreadth,
        )  # fmt: skip
        new = cur + delta - gain
        if new <= cur + slack:  # keep it (and bring the backup up to date)
            cur = new
            bt[:] = t
            bp[:] = pos
            if new <= work[1]:
                work[1] = new
                best[:] = t
        else:
            t[:] = bt
            pos[:] = bp
    work[0] = cur
    return work[1]


# -- alpha-nearness candidates (Helsgaun, 2000) ---------------------------------------------------


@njit(cache=True)
def local_costs(C, nodes):
    """``D[a, b] = _c(C, nodes, a, b)``: the tour nodes' costs as one dense matrix, which the
    ascent's O(n²) sweeps read row by row."""
    n = nodes.shape[0]
    D = np.empty((n, n))
    for a in range(n):
        for b in range(n):
            D[a, b] = _c(C, nodes, a, b)
    return D


@njit(cache=True)
def _tree_arrays(n):
    """A 1-tree's arrays for :func:`_one_tree`: ``parent``, ``order``, ``pw``, ``deg``."""
    return (
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(n),
        np.empty(n, dtype=np.int64),
    )


@njit(cache=True)
def _one_tree(D, pi, parent, order, pw, deg):
    """A minimum 1-tree under the penalties ``pi`` (edge ``a b`` weighs
    ``c(a, b) + pi[a] + pi[b]``): a spanning tree of nodes ``1..n-1`` by Prim in O(n²), and the
    two lightest edges at node 0. ``order``: the tree's nodes, each after its ``parent``
    (``parent[order[0]] = -1``), ``pw[v]`` the weight of the edge to its parent; ``deg`` the
    1-tree's degrees. ``D``: :func:`local_costs`. Returns the Lagrangian value and the weight of
    node 0's second edge."""
    n = D.shape[0]
    key = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.bool_)
    key[1] = 0.0
    parent[1] = -1
    total = 0.0
    for it in range(n - 1):
        v = -1
        best = np.inf
        for u in range(1, n):
            if not done[u] and (v < 0 or key[u] < best):
                best = key[u]
                v = u
        done[v] = True
        order[it] = v
        pw[v] = best if it else 0.0
        total += pw[v]
        row = D[v]
        pv = pi[v]
        for u in range(1, n):
            if not done[u]:
                w = row[u] + pv + pi[u]
                if w < key[u]:
                    key[u] = w
                    parent[u] = v
    deg[:] = 0
    for it in range(1, n - 1):
        v = order[it]
        deg[v] += 1
        deg[parent[v]] += 1
    b1, b2, w1, w2 = -1, -1, np.inf, np.inf
    for u in range(1, n):
        w = D[0, u] + pi[0] + pi[u]
        if w < w1:
            b2, w2, b1, w1 = b1, w1, u, w
        elif w < w2:
            b2, w2 = u, w
    deg[0] = 2
    deg[b1] += 1
    deg[b2] += 1
    return total + w1 + w2 - 2.0 * pi.sum(), w2


@njit(cache=True, inline="always")
def _subgradient(w, deg, pi, best_pi, prev, state, upper):
    """One step of :func:`ascent` from a 1-tree of value ``w`` and degrees ``deg``; ``state``
    holds the best value, ``lam`` and the steps since the best. False when there is nothing
    left to gain (the 1-tree is a tour, or its value reached ``upper``)."""
    if w > state[0] + 1e-12 * max(1.0, abs(w)):
        state[0] = w
        best_pi[:] = pi
        state[2] = 0.0
    else:
        state[2] += 1.0
        if state[2] >= 10.0:  # a smaller step, from the best penalties
            state[1] /= 2.0
            state[2] = 0.0
            pi[:] = best_pi
            prev[:] = 0.0
    norm = 0.0
    for v in range(pi.shape[0]):
        g = deg[v] - 2.0
        prev[v] = 0.7 * g + 0.3 * prev[v]
        norm += g * g
    if norm == 0.0 or upper <= w:
        return False
    step = state[1] * (upper - w) / norm
    for v in range(pi.shape[0]):
        pi[v] += step * prev[v]
    return True


@njit(cache=True)
def ascent(D, iterations, upper):
    """Penalties ``pi`` for the 1-tree bound: ``iterations`` steps of subgradient ascent, Polyak
    steps ``lam (upper - w) / |g|²`` towards ``upper`` (a tour's cost) along ``0.7 g + 0.3 g_prev``
    (``g``: degree less 2), ``lam`` from 2, halved after 10 steps without a better bound (and
    the search back at the best ``pi``); the best ``pi`` found. ``D``: :func:`local_costs`.
    O(n²) a step."""
    n = D.shape[0]
    parent, order, pw, deg = _tree_arrays(n)
    pi, best_pi, prev, state = np.zeros(n), np.zeros(n), np.zeros(n), np.array([-np.inf, 2.0, 0.0])
    for _ in range(iterations):
        w, _w2 = _one_tree(D, pi, parent, order, pw, deg)
        if not _subgradient(w, deg, pi, best_pi, prev, state, upper):
            break
    return best_pi


@njit(cache=True)
def alpha_lists(D, k, pi):
    """``(n, k)``: each tour node's ``k`` alpha-nearest other nodes, by alpha then cost.
    ``alpha(a, b)``: how much the minimum 1-tree under ``pi`` grows when it must hold the edge
    ``a b``, its penalised cost less the heaviest edge on the tree's path from ``a`` to ``b``
    (at node 0, less node 0's second edge; never below 0). O(n²) time and O(n) memory beyond
    ``D`` (the topological sweep of LKH). ``D``: :func:`local_costs`, where an edge between two
    copies of one matrix node is infinite and never listed."""
    n = D.shape[0]
    parent, order, pw, deg = _tree_arrays(n)
    _w, w2 = _one_tree(D, pi, parent, order, pw, deg)
    return _alpha(D, np.arange(n), np.empty((n, 0), dtype=np.int64), k, pi, parent, order, pw, w2)


@njit(cache=True)
def _alpha(C, nodes, pool, k, pi, parent, order, pw, w2):
    """:func:`alpha_lists` from a 1-tree given as ``parent``, ``order``, ``pw`` and ``w2`` (as
    :func:`_one_tree` leaves them): among all other nodes where ``pool`` has no columns, else
    among each node's ``pool`` row (``-1``-padded)."""
    n = nodes.shape[0]
    every = pool.shape[1] == 0
    width = n if every else pool.shape[1]
    out = np.full((n, k), -1, dtype=np.int64)
    oa = np.full(k, np.inf)
    oc = np.full(k, np.inf)
    beta = np.empty(n)
    mark = np.full(n, -1, dtype=np.int64)
    for i in range(n):
        if i > 0:  # beta[j]: the heaviest edge on the tree path i .. j
            beta[i] = -np.inf
            mark[i] = i
            v = i
            while parent[v] != -1:
                p = parent[v]
                beta[p] = max(beta[v], pw[v])
                mark[p] = i
                v = p
            for it in range(1, n - 1):
                j = order[it]
                if mark[j] != i:
                    beta[j] = max(beta[parent[j]], pw[j])
        oa[:] = np.inf
        oc[:] = np.inf
        for x in range(width):
            j = x if every else pool[i, x]
            if j < 0 or j == i:
                continue
            c = _c(C, nodes, i, j)
            if c == np.inf:
                continue
            if i == 0 or j == 0:
                a = max(0.0, c + pi[i] + pi[j] - w2)
            else:
                a = c + pi[i] + pi[j] - beta[j]
            q = k - 1
            if a > oa[q] or (a == oa[q] and c >= oc[q]):
                continue
            while q > 0 and (oa[q - 1] > a or (oa[q - 1] == a and oc[q - 1] > c)):
                oa[q] = oa[q - 1]
                oc[q] = oc[q - 1]
                out[i, q] = out[i, q - 1]
                q -= 1
            oa[q] = a
            oc[q] = c
            out[i, q] = j
    return out


@njit(cache=True, nogil=True)
def alpha_nearest(C, nodes, k, iterations, upper):
    """LKH's candidates: :func:`alpha_lists` under the penalties of :func:`ascent`."""
    D = local_costs(C, nodes)
    return alpha_lists(D, k, ascent(D, iterations, upper))


# -- the same on a sparse graph, for long tours ---------------------------------------------------


@njit(cache=True)
def _edges(C, nodes, pool):
    """The undirected edges of the graph ``pool`` (each node's row of neighbours, ``-1``-padded),
    once each: endpoints ``a < b`` and costs; none between two copies of one matrix node."""
    n, w = pool.shape
    code = np.empty(n * w, dtype=np.int64)
    m = 0
    for a in range(n):
        for x in range(w):
            b = pool[a, x]
            if b >= 0 and b != a and _c(C, nodes, a, b) < np.inf:
                code[m] = min(a, b) * n + max(a, b)
                m += 1
    code = np.unique(code[:m])
    ea = code // n
    eb = code % n
    ec = np.empty(code.shape[0])
    for e in range(code.shape[0]):
        ec[e] = _c(C, nodes, ea[e], eb[e])
    return ea, eb, ec


@njit(cache=True)
def _sparse_one_tree(n, ea, eb, ec, pi, parent, order, pw, deg):
    """:func:`_one_tree` on the edges ``ea, eb, ec`` alone (Kruskal, O(E log E)): the same
    outputs, or ``(nan, nan)`` when the graph does not span nodes ``1..n-1`` or gives node 0
    fewer than two edges."""
    w = ec + pi[ea] + pi[eb]
    up = np.arange(n)  # union-find, by path halving
    ta = np.empty(n, dtype=np.int64)
    tb = np.empty(n, dtype=np.int64)
    tw = np.empty(n)
    t = 0
    b1, b2, w1, w2 = -1, -1, np.inf, np.inf
    for e in np.argsort(w):
        a, b = ea[e], eb[e]
        if a == 0:  # node 0's two lightest edges, in order of weight
            if b1 < 0:
                b1, w1 = b, w[e]
            elif b2 < 0:
                b2, w2 = b, w[e]
            continue
        ra, rb = a, b
        while up[ra] != ra:
            up[ra] = up[up[ra]]
            ra = up[ra]
        while up[rb] != rb:
            up[rb] = up[up[rb]]
            rb = up[rb]
        if ra != rb and t < n - 2:
            up[ra] = rb
            ta[t], tb[t], tw[t] = a, b, w[e]
            t += 1
    if t < n - 2 or b2 < 0:
        return np.nan, np.nan
    # the tree rooted at node 1, breadth first: order, parent, pw
    ptr = np.zeros(n + 1, dtype=np.int64)
    for x in range(t):
        ptr[ta[x] + 1] += 1
        ptr[tb[x] + 1] += 1
    for v in range(n):
        ptr[v + 1] += ptr[v]
    fill = ptr[:-1].copy()
    nb = np.empty(2 * t, dtype=np.int64)
    nw = np.empty(2 * t)
    for x in range(t):
        nb[fill[ta[x]]], nw[fill[ta[x]]] = tb[x], tw[x]
        fill[ta[x]] += 1
        nb[fill[tb[x]]], nw[fill[tb[x]]] = ta[x], tw[x]
        fill[tb[x]] += 1
    parent[1] = -1
    pw[1] = 0.0
    order[0] = 1
    head, tail = 0, 1
    total = 0.0
    while head < tail:
        v = order[head]
        head += 1
        for x in range(ptr[v], ptr[v + 1]):
            u = nb[x]
            if u != parent[v]:
                parent[u] = v
                pw[u] = nw[x]
                total += nw[x]
                order[tail] = u
                tail += 1
    deg[:] = 0
    for x in range(t):
        deg[ta[x]] += 1
        deg[tb[x]] += 1
    deg[0] = 2
    deg[b1] += 1
    deg[b2] += 1
    return total + w1 + w2 - 2.0 * pi.sum(), w2


@njit(cache=True, nogil=True)
def sparse_alpha_nearest(C, nodes, pool, k, iterations, upper):
    """:func:`alpha_nearest` for long tours, in O(n·w) memory: the ascent on the graph of
    ``pool`` (each node's ``w`` nearest, say) by Kruskal, the alphas of that graph's minimum
    1-tree, each node's ``k`` least among its ``pool`` row. The same steps as :func:`ascent`.
    ``None`` when the graph does not span the tour."""
    n = nodes.shape[0]
    ea, eb, ec = _edges(C, nodes, pool)
    parent, order, pw, deg = _tree_arrays(n)
    pi, best_pi, prev, state = np.zeros(n), np.zeros(n), np.zeros(n), np.array([-np.inf, 2.0, 0.0])
    for _ in range(iterations):
        w, _w2 = _sparse_one_tree(n, ea, eb, ec, pi, parent, order, pw, deg)
        if np.isnan(w):
            return None
        if not _subgradient(w, deg, pi, best_pi, prev, state, upper):
            break
    w, w2 = _sparse_one_tree(n, ea, eb, ec, best_pi, parent, order, pw, deg)
    if np.isnan(w):
        return None
    return _alpha(C, nodes, pool, k, best_pi, parent, order, pw, w2)
