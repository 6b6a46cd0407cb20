"""Brute-force optimum of tiny instances: every assignment of sites to robots, every order.

Independent of the models: every order of every site subset is enumerated (numpy over the
permutations), then every assignment of sites to robots. Budgets use ``instance.length`` (cost
plus service times), the objective ``instance.cost``. A route fits budget ``B`` when its length
is at most ``B + 1e-9 max(1, B)``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from mrta_opt.instance import Instance


def best_orders(instance: Instance) -> dict[int, tuple[float, float, tuple[int, ...]]]:
    """For each subset (bit mask over ``instance.sites``) the cheapest route through it:
    ``(cost, length, order)``. With service times a route's length is its cost plus a constant
    of the subset, so the cheapest order is also the shortest."""
    sites = [int(s) for s in instance.sites]
    d, c, ln = instance.depot, instance.cost, instance.length
    out: dict[int, tuple[float, float, tuple[int, ...]]] = {0: (0.0, 0.0, ())}
    for size in range(1, len(sites) + 1):
        perms = np.array(list(itertools.permutations(range(size))), dtype=int)
        for group in itertools.combinations(range(len(sites)), size):
            nodes = np.array([sites[g] for g in group])[perms]  # (size!, size)
            tours = np.hstack([np.full((len(nodes), 1), d), nodes, np.full((len(nodes), 1), d)])
            cost = c[tours[:, :-1], tours[:, 1:]].sum(axis=1)
            length = ln[tours[:, :-1], tours[:, 1:]].sum(axis=1)
            best = int(np.lexsort((length, cost))[0])
            mask = sum(1 << g for g in group)
            out[mask] = (float(cost[best]), float(length[best]), tuple(int(v) for v in nodes[best]))
    return out


def brute_force(instance: Instance) -> tuple[float, list[list[int]] | None]:
    """Optimal total cost and one optimal solution (matrix-index routes), or ``(inf, None)``."""
    m, n = instance.n_robots, instance.n_sites
    budgets = instance.budgets
    tol = 1e-9 * np.maximum(1.0, np.where(np.isfinite(budgets), budgets, 1.0))
    table = best_orders(instance)
    best, best_masks = math.inf, None
    for assign in itertools.product(range(m), repeat=n):
        masks = [0] * m
        for s, k in enumerate(assign):
            masks[k] |= 1 << s
        if not instance.allow_idle and not all(masks):
            continue
        total = 0.0
        for k, mask in enumerate(masks):
            cost, length, _ = table[mask]
            if length > budgets[k] + tol[k]:
                total = math.inf
                break
            total += cost
        if total < best:
            best, best_masks = total, masks
    if best_masks is None:
        return math.inf, None
    return best, [list(table[mask][2]) for mask in best_masks]
