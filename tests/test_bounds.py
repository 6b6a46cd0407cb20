"""The cheap lower bound: below every optimum, close on TSPs, fast on large instances."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from bruteforce import brute_force, random_instance

from mrta_opt.bounds import lower_bound
from mrta_opt.instance import Instance


@pytest.mark.parametrize("seed", range(0, 56, 3))
def test_below_the_brute_force_optimum(seed):
    inst = random_instance(seed)
    best, _ = brute_force(inst)
    bound = lower_bound(inst, time_limit=5)
    assert bound >= 0
    if math.isfinite(best):
        assert bound <= best + 1e-6


def test_asymmetric_and_per_robot_budgets_stay_valid():
    rng = np.random.default_rng(4)
    for _ in range(5):
        cost = rng.integers(1, 60, size=(7, 7)).astype(float)
        inst = Instance(cost=cost, n_robots=2, budgets=[150.0, 300.0], allow_idle=True)
        best, _ = brute_force(inst)
        if math.isfinite(best):
            assert lower_bound(inst) <= best + 1e-6


def test_tight_on_a_circle_tsp():
    angles = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    xy = 50 * np.c_[np.cos(angles), np.sin(angles)]
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    perimeter = 30 * cost[0, 1]
    assert lower_bound(Instance(cost=cost)) == pytest.approx(perimeter, rel=1e-6)


def test_large_instance_within_time():
    rng = np.random.default_rng(0)
    xy = rng.uniform(0, 100, (301, 2))
    cost = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    inst = Instance(cost=cost, n_robots=4)
    t = time.perf_counter()
    bound = lower_bound(inst, time_limit=5)
    assert time.perf_counter() - t < 5 * 1.1 + 3
    # Beardwood-Halton-Hammersley: a 300-point tour in the unit-100 square is about 0.7124 sqrt(nA)
    assert 0.8 * 0.7124 * math.sqrt(300 * 100 * 100) < bound
