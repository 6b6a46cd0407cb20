"""Time limits cut long loops short and the solvers still answer honestly (issue 7).

Only cheap properties here: a clock that has already run out (a tiny limit, or a ``stop`` that
is always true) must give a valid solution, or none, with the status and message saying the
clock stopped it. Wall times are measured by ``benchmarks/bench_time_limits.py``; the one timed
check below is generous and marked slow (the machine is shared).
"""

from __future__ import annotations

import importlib
import importlib.util
import time

import numpy as np
import pytest
from helpers import uniform

from mrta_opt import solvers
from mrta_opt.result import Status
from mrta_opt.search import two_opt
from mrta_opt.search.local_search import LocalSearch
from mrta_opt.search.uncross import uncross
from mrta_opt.solution import validate
from mrta_opt.solvers import ortools_routing, pyvrp_solver

HAS_PYVRP = importlib.util.find_spec("pyvrp") is not None
#: the module (``mrta_opt.search.local_search`` is also the name of a function in the package)
LOCAL_SEARCH = importlib.import_module("mrta_opt.search.local_search")
TINY = 1e-3  # seconds: over before the first 2-opt move


@pytest.fixture(scope="module")
def big():
    """1,000 uniform sites, 8 robots, no budget: the 2-opt of cluster-2opt takes ~0.1 s."""
    return uniform(1000, seed=0, n_robots=8)


def test_cluster_2opt_stops_its_2opt_at_the_time_limit(big):
    res = solvers.make("cluster-2opt").solve(big, seed=0, time_limit=TINY)
    assert res.status == Status.TIME_LIMIT
    assert res.solution is not None
    validate(big, res.solution)
    assert "time limit" in res.message
    full = solvers.make("cluster-2opt").solve(big, seed=0)
    assert full.status == Status.FEASIBLE
    assert full.solution.total_cost < res.solution.total_cost  # 2-opt had work left to do


@pytest.mark.parametrize("name", ["cluster-ls", "ga"])
def test_searches_return_a_valid_solution_when_the_clock_is_out(big, name):
    res = solvers.make(name).solve(big, seed=0, time_limit=TINY)
    assert res.status == Status.TIME_LIMIT
    assert res.solution is not None
    validate(big, res.solution)


def test_greedy_under_a_spent_clock_answers_honestly(big):
    res = solvers.make("greedy").solve(big, seed=0, time_limit=TINY)
    if res.status == Status.TIME_LIMIT:
        assert res.solution is None and "time limit" in res.message
    else:
        assert res.status == Status.FEASIBLE
        validate(big, res.solution)


def test_two_opt_stop_returns_the_tour_so_far():
    inst = uniform(40, seed=3)
    rng = np.random.default_rng(0)
    tour = np.r_[0, rng.permutation(inst.sites), 0]
    assert np.array_equal(two_opt(tour, inst.cost, stop=lambda: True), tour)
    assert np.array_equal(two_opt(tour, inst.cost, stop=lambda: False), two_opt(tour, inst.cost))


def test_chunked_descent_is_the_same_descent(monkeypatch):
    monkeypatch.setattr(LOCAL_SEARCH, "MOVES_PER_CHECK", 50)
    inst = uniform(300, seed=2, n_robots=3)
    sites = np.random.default_rng(2).permutation(inst.sites).tolist()
    routes = [sites[:100], sites[100:200], sites[200:]]  # random routes: many moves to make
    plain = LocalSearch(inst, routes)
    moves = plain.descend()
    assert moves > 50
    chunked = LocalSearch(inst, routes)
    assert chunked.descend(stop=lambda: False) == moves  # the queue carries over the chunks
    assert chunked.routes == plain.routes
    stopped = LocalSearch(inst, routes)
    assert stopped.descend(stop=lambda: True) == 50  # one chunk, then the clock
    assert plain.total_cost < stopped.total_cost < LocalSearch(inst, routes).total_cost


def test_uncross_stop_returns_the_routes_unchanged():
    inst = uniform(30, seed=1, n_robots=3)
    rng = np.random.default_rng(1)
    sites = rng.permutation(inst.sites).tolist()
    routes = [sites[:10], sites[10:20], sites[20:]]  # random routes: they cross
    out, left = uncross(inst, routes, stop=lambda: True)
    assert out == routes and left > 0


@pytest.mark.parametrize(
    ("module", "constant", "name"),
    [
        (ortools_routing, "_BUILD_S_PER_ENTRY", "ortools-routing"),
        pytest.param(
            pyvrp_solver,
            "_SETUP_S_PER_ENTRY",
            "pyvrp",
            marks=pytest.mark.skipif(not HAS_PYVRP, reason="pyvrp is not installed"),
        ),
    ],
)
def test_peer_that_cannot_build_its_model_in_time_says_so(monkeypatch, module, constant, name):
    monkeypatch.setattr(module, constant, 1.0)  # a model "too big" for any limit
    inst = uniform(20, seed=0, n_robots=2)
    res = solvers.make(name).solve(inst, seed=0, time_limit=1.0)
    assert res.status == Status.TIME_LIMIT and res.solution is None
    assert "not started" in res.message
    assert res.runtime_s < 0.5


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["cluster-2opt", "greedy", "cluster-ls", "ga", "ortools-routing", "pyvrp"]
)  # the heuristics and peers; exact solvers refuse 1,000 sites
def test_every_solver_roughly_keeps_a_limit_at_1000_sites(big, name):
    if name == "pyvrp" and not HAS_PYVRP:
        pytest.skip("pyvrp is not installed")
    solver = solvers.make(name)
    solver.solve(uniform(12, seed=1, n_robots=3), seed=0)  # load code and kernels
    t = time.perf_counter()
    res = solver.solve(big, seed=0, time_limit=2.0)
    assert time.perf_counter() - t < 2.0 + 5.0  # generous: the machine is shared
    if res.solution is not None:
        validate(big, res.solution)
