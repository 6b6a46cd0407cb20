"""Brute-force optimum of tiny instances: every assignment of sites to robots, every order.

Independent of the models: every order of every site subset is enumerated (numpy over the
permutations), then every assignment of sites to robots. Budgets use ``instance.length`` (cost
plus service times), the objective ``instance.cost``. A route fits robot ``k`` when its length
is at most ``instance.budget_limits[k]``, the library's one budget rule (``Instance.fits``).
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
    limits = instance.budget_limits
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
            if not length <= limits[k]:
                total = math.inf
                break
            total += cost
        if total < best:
            best, best_masks = total, masks
    if best_masks is None:
        return math.inf, None
    return best, [list(table[mask][2]) for mask in best_masks]


def random_instance(seed: int) -> Instance:
    """<= 8 sites, m = 1..3, Euclidean or explicit, budgets loose / binding, idle on / off."""
    rng = np.random.default_rng(seed)
    n_sites = int(rng.integers(3, 9))
    m = int(rng.integers(1, 4))
    allow_idle = bool(seed % 2)
    coords = None
    if seed % 3 == 2:  # explicit random symmetric matrix (not metric in general)
        a = rng.integers(1, 100, size=(n_sites + 1, n_sites + 1)).astype(float)
        cost = np.triu(a, 1) + np.triu(a, 1).T
    else:
        coords = rng.uniform(0, 100, size=(n_sites + 1, 2))
        cost = np.hypot(*(coords[:, None] - coords[None]).transpose(2, 0, 1))
        if seed % 5 == 0:
            cost = np.floor(cost + 0.5)
    depot_trip = 2 * cost[0, 1:].max()
    mode = seed % 4
    if mode == 0:
        budget = None
    else:  # binding: between the farthest out-and-back trip and a fraction of one tour
        tour, _ = brute_force(Instance(cost=cost, n_robots=1))
        budget = max(depot_trip * (1.0 + 0.05 * mode), tour * (0.35 + 0.15 * mode) / m * 1.5)
    return Instance(
        cost=cost,
        coords=coords,
        n_robots=m,
        budgets=budget,
        allow_idle=allow_idle,
        name=f"rand{seed}",
    )
